"""Goddard's rocket: the maximum altitude of a vertical ascent through a drag-producing
atmosphere (Goddard 1919; the normalized form of the COPS collection, Dolan, More and Munson 2004).

States: altitude h, velocity v, mass m (h0 = m0 = g0 = 1); control: the thrust T in [0, 3.5]:

    h' = v,   v' = (T - D(h, v)) / m - 1 / h^2,   m' = -T / c,
    D = D_c v^2 exp(-h_c (h - 1)),  c = 0.5,  D_c = 0.5 v_c m0 / g0 = 310,  h_c = 500,
    (h, v, m)(0) = (1, 0, 1),  m(t_f) = 0.6,  t_f free,  maximize h(t_f).

The optimal thrust is bang-singular-bang (full thrust, a singular arc where drag and thrust
balance, then coasting with no fuel left).  Published optimum: h(t_f) = 1.01283
(:data:`H_F_PUBLISHED`, COPS and the GPOPS-II/PSOPT examples, to the digits they print).
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP, BoundaryConstraint

T_MAX, C, D_C, H_C, M_F = 3.5, 0.5, 310.0, 500.0, 0.6
#: the published optimal final altitude (5 significant digits)
H_F_PUBLISHED = 1.01283
GUESS = {"u_guess": [T_MAX / 2], "t_guess": 0.2}


def _dynamics(x, u, t):
    h, v, m, T = x[..., 0], x[..., 1], x[..., 2], u[..., 0]
    D = D_C * v ** 2 * np.exp(-H_C * (h - 1.0))
    return np.stack([v, (T - D) / m - 1.0 / h ** 2, -T / C], axis=-1)


def goddard_ocp(t_bounds=(0.05, 1.0)) -> OCP:
    """The problem of the module docstring (objective -h(t_f), for minimization); no scales
    given."""
    return OCP(dynamics=_dynamics, x0=[1.0, 0.0, 1.0], final_time=t_bounds, u_lower=[0.0],
               u_upper=[T_MAX], objective=lambda xf, tf: -xf[0],
               boundary=[BoundaryConstraint("burnout", lambda x0, xf, tf: xf[2:3] - M_F)],
               state_names=("h", "v", "m"), name="goddard", symbolic=_symbolic)


def _symbolic() -> dict:
    import casadi as ca

    def dyn(x, u, t):
        D = D_C * x[1] ** 2 * ca.exp(-H_C * (x[0] - 1.0))
        return ca.vertcat(x[1], (u[0] - D) / x[2] - 1.0 / x[0] ** 2, -u[0] / C)
    return {"dynamics": dyn, "path": [], "stop": None, "objective": lambda xf, tf: -xf[0],
            "boundary": [lambda x0, xf, tf: xf[2] - M_F]}
