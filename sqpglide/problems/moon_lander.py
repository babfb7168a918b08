"""The moon lander: a soft landing with the least fuel (Meditch 1964; the example of Liu, Hager
and Rao 2015 and of GPOPS-II).

    h' = v,  v' = -g + u,  0 <= u <= 3,  g = 1.5,
    (h, v)(0) = (10, -2),  (h, v)(t_f) = (0, 0),  t_f free,   minimize int_0^t_f u dt.

The optimal thrust is bang-bang: u = 0 (free fall) until t_1, then u = 3 (a constant
deceleration g) to touch down at rest.  The switch is where the free-fall parabola meets the
braking one, 10 - 2 t - g t^2 / 2 = v(t)^2 / (2 g) with v = -2 - g t, so t_1 = (-4 + sqrt 68) / 3,
and the fuel is J = 3 |v(t_1)| / g = 4 + 3 t_1 = sqrt(68) (:func:`moon_lander_optimum`).  The
running cost is the quadrature state J.
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP, BoundaryConstraint

G, U_MAX, H0, V0 = 1.5, 3.0, 10.0, -2.0
GUESS = {"u_guess": [1.5], "t_guess": 4.0}


def moon_lander_optimum() -> dict:
    """The analytic optimum of the module docstring: fuel, switch time and final time."""
    # h0 + v0 t - g t^2/2 = (v0 - g t)^2 / (2 a), a = u_max - g the braking deceleration
    a = U_MAX - G
    A, B, C = G * (a + G), -2.0 * V0 * (a + G), V0 ** 2 - 2.0 * a * H0
    t1 = (-B + np.sqrt(B * B - 4 * A * C)) / (2 * A)
    v1 = V0 - G * t1
    t_brake = -v1 / a
    return {"objective": float(U_MAX * t_brake), "t_switch": float(t1), "t_f": float(t1 + t_brake)}


def _dynamics(x, u, t):
    return np.stack([x[..., 1], u[..., 0] - G, u[..., 0]], axis=-1)


def moon_lander_ocp(t_bounds=(0.5, 20.0)) -> OCP:
    """The problem of the module docstring; no scales given."""
    return OCP(dynamics=_dynamics, x0=[H0, V0, 0.0], final_time=t_bounds, u_lower=[0.0], u_upper=[U_MAX],
               objective=lambda xf, tf: xf[2], quadrature=(2,),
               boundary=[BoundaryConstraint("touchdown", lambda x0, xf, tf: xf[:2])],
               state_names=("h", "v", "J"), name="moon_lander", symbolic=_symbolic)


def _symbolic() -> dict:
    import casadi as ca
    return {"dynamics": lambda x, u, t: ca.vertcat(x[1], u[0] - G, u[0]), "path": [], "stop": None,
            "objective": lambda xf, tf: xf[2], "boundary": [lambda x0, xf, tf: ca.vertcat(xf[0], xf[1])]}
