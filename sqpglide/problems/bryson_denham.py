"""The Bryson-Denham problem: a state path constraint active on an arc (Bryson, Denham and
Dreyfus 1963; Bryson and Ho, Sec. 3.11).

    x' = v,  v' = u,  (x, v)(0) = (0, 1),  (x, v)(1) = (0, -1),  x(t) <= l,
    minimize 1/2 int_0^1 u^2 dt.

For l <= 1/6 the constraint is active on the arc [3 l, 1 - 3 l]: before it u = -(2/(3l))(1 -
t/(3l)), on it u = 0 (x = l, v = 0), after it the mirror image; J = 4 / (9 l)
(:func:`bryson_denham_optimum`), 4 for l = 1/9.  The state constraint is of second order (u
appears in its second derivative), so the control is continuous with kinks at the junctions.
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP, BoundaryConstraint, PathConstraint

L_BOUND = 1.0 / 9.0
GUESS = {"u_guess": [0.0]}


def bryson_denham_optimum(l: float = L_BOUND) -> dict:
    """The analytic optimum for l <= 1/6: the cost and the constrained arc."""
    if not 0.0 < l <= 1.0 / 6.0:
        raise ValueError(f"l: the analytic optimum holds for 0 < l <= 1/6, got {l!r}")
    return {"objective": 4.0 / (9.0 * l), "arc": (3.0 * l, 1.0 - 3.0 * l)}


def _dynamics(x, u, t):
    return np.stack([x[..., 1], u[..., 0], 0.5 * u[..., 0] ** 2], axis=-1)


def bryson_denham_ocp(l: float = L_BOUND) -> OCP:
    """The problem of the module docstring with the bound ``l``; no scales given."""
    return OCP(dynamics=_dynamics, x0=[0.0, 1.0, 0.0], final_time=1.0, u_lower=[-20.0], u_upper=[20.0],
               objective=lambda xf, tf: xf[2], quadrature=(2,),
               path=[PathConstraint("x", lambda x, u, t: x[..., 0], upper=float(l))],
               boundary=[BoundaryConstraint("end", lambda x0, xf, tf: xf[:2] - np.array([0.0, -1.0]))],
               state_names=("x", "v", "J"), name="bryson_denham", symbolic=lambda: _symbolic(l))


def _symbolic(l: float) -> dict:
    import casadi as ca
    return {"dynamics": lambda x, u, t: ca.vertcat(x[1], u[0], 0.5 * u[0] ** 2),
            "path": [lambda x, u, t: x[0]], "stop": None, "objective": lambda xf, tf: xf[2],
            "boundary": [lambda x0, xf, tf: ca.vertcat(xf[0], xf[1] + 1.0)]}
