"""A static (design) parameter shared by the whole flight, with an end condition.

    x' = p + u,  x(0) = 0,  x(1) = 1,   minimize  1/2 int_0^1 u^2 dt + 1/2 p^2.

For a fixed p the best control is the constant 1 - p, so J(p) = 1/2 (1 - p)^2 + 1/2 p^2: the
optimum is p = u = 1/2, J = 1/4 (:data:`OPTIMUM`).  The running cost is the quadrature state
c; the parameter enters the dynamics and the objective.
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP, BoundaryConstraint

#: the optimum: objective, parameter, control
OPTIMUM = {"objective": 0.25, "p": 0.5, "u": 0.5}
GUESS = {"u_guess": [0.0]}


def design_parameter_ocp() -> OCP:
    """The problem of the module docstring: p in [-2, 2], guess 0; no scales given."""
    def dyn(x, u, t, p):
        return np.stack([p[..., 0] + u[..., 0], 0.5 * u[..., 0] ** 2], axis=-1)
    return OCP(dynamics=dyn, x0=[0.0, 0.0], final_time=1.0, u_lower=[-5.0], u_upper=[5.0],
               objective=lambda xf, tf, p: xf[1] + 0.5 * p[0] ** 2, quadrature=(1,),
               boundary=[BoundaryConstraint("end", lambda x0, xf, tf, p: xf[:1] - 1.0)],
               p0=[0.0], p_lower=[-2.0], p_upper=[2.0], parameter_names=("p",), state_names=("x", "c"),
               name="design_parameter", symbolic=_symbolic)


def _symbolic() -> dict:
    import casadi as ca
    return {"dynamics": lambda x, u, t, p: ca.vertcat(p[0] + u[0], 0.5 * u[0] ** 2), "path": [], "stop": None,
            "objective": lambda xf, tf, p: xf[1] + 0.5 * p[0] ** 2,
            "boundary": [lambda x0, xf, tf, p: xf[0] - 1.0]}
