"""Minimum-time double integrator to the origin with a bounded control (bang-bang).

    x' = v,  v' = u,  |u| <= 1,  (x, v)(0) = (x0, 0) with x0 > 0,  (x, v)(t_f) = 0,  min t_f.

Pontryagin: u = -1 until t_f / 2, then +1; t_f = 2 sqrt(x0) (:func:`min_time`).  A free final
time, terminal conditions on the full final state, and a discontinuous optimal control, which
a polynomial control reaches only as the grid around the switch is refined.
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP, BoundaryConstraint

X0 = 1.0
GUESS = {"u_guess": [0.0], "t_guess": 3.0}


def min_time(x0: float = X0) -> float:
    """The least time to the origin from rest at x0 > 0 with |u| <= 1."""
    return float(2.0 * np.sqrt(x0))


def min_time_ocp(x0: float = X0, t_bounds=(0.1, 10.0)) -> OCP:
    """The problem of the module docstring; no scales given."""
    return OCP(dynamics=lambda x, u, t: np.stack([x[..., 1], u[..., 0]], axis=-1), x0=[x0, 0.0],
               final_time=t_bounds, u_lower=[-1.0], u_upper=[1.0], objective=lambda xf, tf: tf,
               boundary=[BoundaryConstraint("origin", lambda x0_, xf, tf: xf)], state_names=("x", "v"),
               name="min_time_double_integrator", symbolic=_symbolic)


def _symbolic() -> dict:
    import casadi as ca
    return {"dynamics": lambda x, u, t: ca.vertcat(x[1], u[0]), "path": [], "stop": None,
            "objective": lambda xf, tf: tf, "boundary": [lambda x0, xf, tf: xf]}
