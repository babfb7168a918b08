"""The hyper-sensitive problem (Rao and Mease 2000), the long-horizon benchmark of the GPOPS-II
and ICLOCS mesh-refinement studies.

    x' = -x^3 + u,  x(0) = 1.5,  x(t_f) = 1,  t_f fixed (long),
    minimize 1/2 int_0^t_f (x^2 + u^2) dt.

For a long horizon the optimal trajectory leaves x0 in a boundary layer, rests near x = 0, and
rises to x_f in a second layer; each layer costs what the infinite-horizon problem costs, and
the two do not interact up to terms of order exp(-t_f).  The layers' value functions follow
from the Hamilton-Jacobi-Bellman equation, V'(x)^2 + 2 x^3 V'(x) - x^2 = 0:

    down from x0: V'(x) = -x^3 + x sqrt(x^4 + 1),  up to x_f: W'(x) = x^3 + x sqrt(x^4 + 1),
    V(a) = -a^4 / 4 + S(a^2) / 2,  W(a) = a^4 / 4 + S(a^2) / 2,  S(w) = (w sqrt(w^2 + 1) + asinh w) / 2,

so J -> V(x0) + W(x_f) (:func:`hyper_sensitive_optimum`; 1.33081 for the data above).  Hence
the mesh: fine in the two layers (width of order 1), coarse on the long middle.
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP, BoundaryConstraint

X0, XF, T_F = 1.5, 1.0, 50.0
GUESS = {"u_guess": [0.0]}


def _layer_cost(a: float, sign: float) -> float:
    w = a * a
    return float(sign * a ** 4 / 4.0 + 0.25 * (w * np.sqrt(w * w + 1.0) + np.arcsinh(w)))


def hyper_sensitive_optimum(x0: float = X0, xf: float = XF) -> float:
    """The long-horizon optimal cost V(x0) + W(xf) of the module docstring (exact up to
    O(exp(-t_f)))."""
    return _layer_cost(x0, -1.0) + _layer_cost(xf, 1.0)


def _dynamics(x, u, t):
    return np.stack([-x[..., 0] ** 3 + u[..., 0], 0.5 * (x[..., 0] ** 2 + u[..., 0] ** 2)], axis=-1)


def hyper_sensitive_ocp(t_f: float = T_F) -> OCP:
    """The problem of the module docstring on [0, ``t_f``]; no scales given."""
    return OCP(dynamics=_dynamics, x0=[X0, 0.0], final_time=float(t_f), u_lower=[-50.0], u_upper=[50.0],
               objective=lambda xf, tf: xf[1], quadrature=(1,),
               boundary=[BoundaryConstraint("end", lambda x0, xf, tf: xf[:1] - XF)],
               state_names=("x", "J"), name="hyper_sensitive", symbolic=_symbolic)


def _symbolic() -> dict:
    import casadi as ca
    return {"dynamics": lambda x, u, t: ca.vertcat(-x[0] ** 3 + u[0], 0.5 * (x[0] ** 2 + u[0] ** 2)),
            "path": [], "stop": None, "objective": lambda xf, tf: xf[1],
            "boundary": [lambda x0, xf, tf: xf[0] - XF]}
