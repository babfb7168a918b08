"""Van der Pol's oscillator stopped with the least energy (the optimal control example of dymos).

    x0' = (1 - x1^2) x0 - x1 + u,  x1' = x0,  (x0, x1)(0) = (1, 1),  (x0, x1)(10) = (0, 0),
    -0.75 <= u <= 1,   minimize int_0^10 (x0^2 + x1^2 + u^2) dt.

The lower bound of the control is active at the start.  No analytic optimum is known; the
reference (:func:`van_der_pol_reference`) is computed by a method independent of this package:
direct multiple shooting with RK4 in CasADi, solved by IPOPT, with a piecewise-constant control
whose error falls as h^2; Richardson's extrapolation of two grids removes that term.
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP, BoundaryConstraint

T_F, U_BOUNDS = 10.0, (-0.75, 1.0)
GUESS = {"u_guess": [0.0]}
#: the reference's stated relative accuracy: the extrapolations from (100, 200) and from
#: (200, 400) shooting intervals agree within it
REFERENCE_ACCURACY = 1e-6


def _dynamics(x, u, t):
    x0, x1, uu = x[..., 0], x[..., 1], u[..., 0]
    return np.stack([(1.0 - x1 ** 2) * x0 - x1 + uu, x0, x0 ** 2 + x1 ** 2 + uu ** 2], axis=-1)


def van_der_pol_ocp() -> OCP:
    """The problem of the module docstring; no scales given."""
    return OCP(dynamics=_dynamics, x0=[1.0, 1.0, 0.0], final_time=T_F, u_lower=[U_BOUNDS[0]],
               u_upper=[U_BOUNDS[1]], objective=lambda xf, tf: xf[2], quadrature=(2,),
               boundary=[BoundaryConstraint("rest", lambda x0, xf, tf: xf[:2])],
               state_names=("x0", "x1", "J"), name="van_der_pol", symbolic=_symbolic)


def _casadi_dynamics(x, u):
    import casadi as ca
    return ca.vertcat((1.0 - x[1] ** 2) * x[0] - x[1] + u, x[0], x[0] ** 2 + x[1] ** 2 + u ** 2)


def _symbolic() -> dict:
    import casadi as ca
    return {"dynamics": lambda x, u, t: _casadi_dynamics(x, u[0]), "path": [], "stop": None,
            "objective": lambda xf, tf: xf[2], "boundary": [lambda x0, xf, tf: ca.vertcat(xf[0], xf[1])]}


def shooting_optimum(n_intervals: int, substeps: int = 4) -> float:
    """The optimum of the problem by direct multiple shooting (piecewise-constant control on
    ``n_intervals``, RK4 with ``substeps`` per interval) and IPOPT: CasADi, independent of this
    package's transcriptions and solvers."""
    import casadi as ca
    h = T_F / n_intervals / substeps
    x, u = ca.MX.sym("x", 3), ca.MX.sym("u")
    xk = x
    for _ in range(substeps):
        k1 = _casadi_dynamics(xk, u)
        k2 = _casadi_dynamics(xk + h / 2 * k1, u)
        k3 = _casadi_dynamics(xk + h / 2 * k2, u)
        k4 = _casadi_dynamics(xk + h * k3, u)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("step", [x, u], [xk])
    opti = ca.Opti()
    X, U = opti.variable(3, n_intervals + 1), opti.variable(1, n_intervals)
    opti.subject_to(X[:, 0] == ca.DM([1.0, 1.0, 0.0]))
    for k in range(n_intervals):
        opti.subject_to(X[:, k + 1] == step(X[:, k], U[k]))
    opti.subject_to(opti.bounded(U_BOUNDS[0], U, U_BOUNDS[1]))
    opti.subject_to(X[:2, -1] == 0)
    opti.minimize(X[2, -1])
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-12})
    return float(opti.solve().value(X[2, -1]))


def van_der_pol_reference() -> float:
    """The reference optimum: Richardson's extrapolation J_2h + (J_h - J_2h) 4/3 of
    :func:`shooting_optimum` on 200 and 400 intervals, checked against the one from 100 and 200
    within :data:`REFERENCE_ACCURACY`."""
    j100, j200, j400 = (shooting_optimum(n) for n in (100, 200, 400))
    fine, coarse = j400 + (j400 - j200) / 3.0, j200 + (j200 - j100) / 3.0
    if abs(fine - coarse) > REFERENCE_ACCURACY * abs(fine):
        raise RuntimeError(f"van_der_pol_reference: the extrapolations differ by {abs(fine - coarse):.1e}")
    return float(fine)
