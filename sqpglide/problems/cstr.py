"""The continuous stirred-tank reactor of the thesis (Sec. 4.1.1.2, after Kirk) as an OCP.

    dx1/dt = -0.5 - 2 x1 + (0.5 + x2) exp(25 x1/(2 + x1)) - (0.25 + x1) u
    dx2/dt =  0.5 - x2 - (0.5 + x2) exp(25 x1/(2 + x1))
    J = int_0^0.8 (x1^2 + x2^2 + 0.1 u^2) dt,   x(0) = (0.05, 0),   0 <= u <= 1.2

The running cost is the augmented state x3 (a quadrature state); objective x3(t_f).
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP

T_FINAL = 0.8
X0 = np.array([0.05, 0.0, 0.0])
U_BOUNDS = (0.0, 1.2)


def cstr_dynamics(x, u, t=None):
    """State equations with the running cost as third state (vectorized)."""
    x1, x2 = x[..., 0], x[..., 1]
    uu = u[..., 0] if np.ndim(u) == np.ndim(x) else u
    r = (0.5 + x2) * np.exp(25.0 * x1 / (2.0 + x1))
    return np.stack([-0.5 - 2.0 * x1 + r - (0.25 + x1) * uu,
                     0.5 - x2 - r,
                     x1 ** 2 + x2 ** 2 + 0.1 * uu ** 2], axis=-1)


def cstr_ocp(t_final: float = T_FINAL, u_bounds=U_BOUNDS) -> OCP:
    return OCP(dynamics=cstr_dynamics, x0=X0.copy(), t_max=t_final, u_lower=[u_bounds[0]],
               u_upper=[u_bounds[1]], objective=lambda xf, tf: xf[2], quadrature=(2,),
               x_scale=np.array([0.05, 0.05, 0.01]), u_scale=np.array([1.0]), objective_scale=0.01,
               state_names=("x1", "x2", "J"), name="cstr", symbolic=_symbolic)


def _symbolic() -> dict:
    """The CasADi twin of :func:`cstr_dynamics` (for the IPOPT cross-check)."""
    import casadi as ca

    def dyn(x, u, t):
        r = (0.5 + x[1]) * ca.exp(25.0 * x[0] / (2.0 + x[0]))
        return ca.vertcat(-0.5 - 2.0 * x[0] + r - (0.25 + x[0]) * u[0], 0.5 - x[1] - r,
                          x[0] ** 2 + x[1] ** 2 + 0.1 * u[0] ** 2)
    return {"dynamics": dyn, "path": [], "stop": None, "objective": lambda xf, tf: xf[2]}
