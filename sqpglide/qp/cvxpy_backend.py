"""The QP stated in cvxpy: ``solve_qp(problem, "cvxpy")`` (or ``"cvxpy:SOLVER"``).

The problem is rebuilt for every solve from the ``scipy.sparse`` constants of the
:class:`~sqpglide.qp.QPProblem` -- no ``cvxpy.Parameter`` -- and canonicalized with cvxpy's
SciPy backend.  That is what makes the cvxpy-linearized collocation subproblem usable at full
size: the DPP-compiled form with Parameters holds dense (variables x parameters) coefficient
tensors, while the rebuilt one adds little to the solver's own time (docs/measurements.md).  The answer goes
through the same residual check as every other backend's.

Duals in qpsolvers' convention (Lagrangian 1/2 x'Px + q'x + y'(Ax - b) + z'(Gx - h) + z_box'x
with z_box < 0 at lower bounds), which is also cvxpy's for ``A x == b`` and ``G x <= h``.
"""
from __future__ import annotations

import time

import numpy as np
import qpsolvers
import scipy.sparse as sp

#: the conic solver cvxpy hands the problem to, and its tight settings (as for qpsolvers)
DEFAULT_SOLVER = "CLARABEL"
SETTINGS = {"CLARABEL": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "tol_ktratio": 1e-8}}


def is_cvxpy(backend: str) -> bool:
    return backend == "cvxpy" or backend.startswith("cvxpy:")


def solver_name(backend: str) -> str:
    return backend.split(":", 1)[1].upper() if ":" in backend else DEFAULT_SOLVER


def solve_cvxpy(problem, backend: str = "cvxpy", settings: dict | None = None) -> qpsolvers.Solution:
    """Solve ``problem`` (a :class:`~sqpglide.qp.QPProblem`) through cvxpy; a qpsolvers
    ``Solution`` so that :func:`sqpglide.qp.solve_qp` checks and ranks it like any other."""
    import cvxpy as cp

    name = solver_name(backend)
    n = problem.n
    x = cp.Variable(n)
    P = sp.csc_matrix(problem.P)
    obj = problem.q @ x
    if P.nnz:
        obj = obj + 0.5 * cp.quad_form(x, P, assume_PSD=True)
    cons, slots = [], {}
    if problem.A is not None and problem.A.shape[0]:
        slots["y"] = len(cons)
        cons.append(sp.csr_matrix(problem.A) @ x == problem.b)
    if problem.G is not None and problem.G.shape[0]:
        slots["z"] = len(cons)
        cons.append(sp.csr_matrix(problem.G) @ x <= problem.h)
    lb = np.full(n, -np.inf) if problem.lb is None else np.asarray(problem.lb, dtype=float)
    ub = np.full(n, np.inf) if problem.ub is None else np.asarray(problem.ub, dtype=float)
    fin_l, fin_u = np.flatnonzero(np.isfinite(lb)), np.flatnonzero(np.isfinite(ub))
    if fin_l.size:
        slots["lb"] = len(cons)
        cons.append(x[fin_l] >= lb[fin_l])
    if fin_u.size:
        slots["ub"] = len(cons)
        cons.append(x[fin_u] <= ub[fin_u])
    prob = cp.Problem(cp.Minimize(obj), cons)
    qp = qpsolvers.Problem(problem.P, problem.q, problem.G, problem.h, problem.A, problem.b, problem.lb,
                           problem.ub)
    out = qpsolvers.Solution(qp)
    t0 = time.perf_counter()
    prob.solve(solver=name, canon_backend="SCIPY", **{**SETTINGS.get(name, {}), **(settings or {})})
    out.solve_time = time.perf_counter() - t0
    out.found = prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    out.extras = {"status": prob.status}
    if x.value is None:
        return out
    out.x = np.asarray(x.value, dtype=float)
    out.y = np.asarray(cons[slots["y"]].dual_value, dtype=float).ravel() if "y" in slots else np.zeros(0)
    out.z = np.asarray(cons[slots["z"]].dual_value, dtype=float).ravel() if "z" in slots else np.zeros(0)
    zb = np.zeros(n)
    if "lb" in slots:
        zb[fin_l] -= np.asarray(cons[slots["lb"]].dual_value, dtype=float).ravel()
    if "ub" in slots:
        zb[fin_u] += np.asarray(cons[slots["ub"]].dual_value, dtype=float).ravel()
    out.z_box = zb
    out.obj = float(prob.value)
    return out
