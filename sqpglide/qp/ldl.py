"""Sparse symmetric LDL' factorizations with their inertia, and the equality-constrained QP as
one linear system.

A symmetric matrix K factors as P (I + L) D (I + L)' P' (``qdldl``, the factorization OSQP
itself uses, with an approximate-minimum-degree ordering); by Sylvester's law of inertia the
signs of the diagonal D are those of K's eigenvalues.  This gives, without any eigenvalue:

* whether a (sparse) matrix is positive definite (:func:`positive_definite_sparse`);
* the inertia of a KKT matrix [[H, A'], [A, -eps I]]: (n, m, 0) exactly when H is positive
  definite on the null space of A (for A of full row rank), the test of IPOPT's inertia
  correction (Waechter & Biegler 2006, Sec. 3.1);
* the solution of an equality-constrained QP, min 1/2 x'Hx + q'x s.t. Ax = b, whose H need be
  positive definite only on that null space (:func:`solve_equality_qp`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import warnings

import numpy as np
import qdldl
import scipy.sparse as sp
from scipy.linalg import lu_factor, lu_solve

from .aligned import aligned
from .problem import CHECK_TOL, QPProblem, QPSolution, check

#: the (2, 2) block of a KKT matrix: -KKT_EPS I keeps the factorization quasi-definite where
#: rows are dependent; its effect on the solution is removed by iterative refinement
KKT_EPS = 1e-10
#: iterative-refinement rounds on the unregularized system after the factorization
REFINE_ROUNDS = 3


@dataclass
class Factor:
    """A factorization of K: ``inertia`` (positive, negative, zero pivots; None for the dense LU
    of :func:`factor_kkt`, which has none) and ``solve``."""
    solver: object | None
    inertia: tuple[int, int, int] | None

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return np.asarray(self.solver.solve(np.ascontiguousarray(rhs, dtype=float)))


@dataclass
class DenseLU:
    """LAPACK's LU of a dense matrix, with qdldl's ``solve``."""
    lu: tuple

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return lu_solve(self.lu, aligned(np.asarray(rhs, dtype=float)), overwrite_b=True, check_finite=False)


def factor_kkt(P, A) -> Factor:
    """A factorization of [[P, A'], [A, -eps I]] for solves: LDL' with its inertia for a sparse P,
    LAPACK's LU for a dense one (its BLAS is far faster than a sparse LDL' of a dense block)."""
    K = kkt_matrix(P, A)
    if sp.issparse(P):
        return ldl(K)
    # K is symmetric: its aligned C-ordered copy, transposed, is K in Fortran order, factored in
    # place at a fixed alignment (LAPACK's kernels, like the backends', sum in an order that
    # depends on the address: the records would not repeat from process to process)
    Kt = aligned(K.toarray()).T
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # a singular K: its solve is checked anyway
        lu = lu_factor(Kt, overwrite_a=True, check_finite=False)
    return Factor(DenseLU(lu), None)


def ldl(K) -> Factor:
    """The LDL' factorization of the symmetric K (dense or sparse; only its upper triangle is
    read) and its inertia; a factorization that meets an exactly zero pivot has inertia
    (0, 0, n) and no solver."""
    K = sp.triu(sp.csc_matrix(K), format="csc")
    n = K.shape[0]
    try:
        solver = qdldl.Solver(K, upper=True)
    except (ValueError, RuntimeError):
        return Factor(None, (0, 0, n))
    d = np.asarray(solver.factors()[1])
    # the ordering is chosen for fill alone, so a pivot's size says little about singularity:
    # the signs are the inertia (an accurate solve is checked by the caller)
    pos, neg = int(np.sum(d > 0.0)), int(np.sum(d < 0.0))
    return Factor(solver, (pos, neg, n - pos - neg))


def positive_definite_sparse(H) -> bool:
    """H (dense or sparse, symmetric) is numerically positive definite: every pivot of its
    LDL' factorization positive."""
    f = ldl(H)
    return f.inertia[0] == H.shape[0]


def kkt_matrix(H, A, eps: float = KKT_EPS):
    """[[H, A'], [A, -eps I]] (sparse)."""
    m = 0 if A is None else A.shape[0]
    H = sp.csc_matrix(H)
    if m == 0:
        return H
    A = sp.csc_matrix(A)
    return sp.bmat([[H, A.T], [A, -eps * sp.identity(m)]], format="csc")


def reduced_positive_definite(H, A) -> tuple[bool, Factor]:
    """Whether H is positive definite on the null space of A: the KKT matrix's inertia is
    (n, m, 0) (Waechter & Biegler 2006, Sec. 3.1), and its factorization."""
    n = H.shape[0]
    m = 0 if A is None else A.shape[0]
    f = ldl(kkt_matrix(H, A))
    return f.inertia == (n, m, 0), f


@dataclass(frozen=True)
class WorkingSet:
    """Rows of a QP held with equality: inequality rows ``ineq`` of G x <= h, variables at
    their lower bound ``low`` and at their upper bound ``high`` (index arrays)."""
    ineq: np.ndarray
    low: np.ndarray
    high: np.ndarray

    def rows(self, A, G, n: int):
        """[A; G[ineq]; I[low]; I[high]] (sparse; A or G may be None or empty)."""
        eye = sp.identity(n, format="csr")
        blocks = []
        if A is not None and A.shape[0]:
            blocks.append(sp.csr_matrix(A))
        if G is not None and G.shape[0]:
            blocks.append(sp.csr_matrix(G)[self.ineq])
        return sp.vstack(blocks + [eye[self.low], eye[self.high]], format="csc")

    def offsets(self, problem: QPProblem) -> np.ndarray:
        """The right-hand sides of those rows: b, h[ineq], lb[low], ub[high]."""
        b = problem.b if problem.A is not None and problem.A.shape[0] else np.zeros(0)
        h = problem.h[self.ineq] if problem.G is not None and problem.G.shape[0] else np.zeros(0)
        lb = problem.lb[self.low] if problem.lb is not None else np.zeros(0)
        ub = problem.ub[self.high] if problem.ub is not None else np.zeros(0)
        return np.concatenate([b, h, lb, ub])


def solve_equality_qp(problem: QPProblem, factor: Factor | None = None) -> QPSolution:
    """min 1/2 x'Px + q'x s.t. Ax = b by one LDL' factorization of [[P, A'], [A, -eps I]] and
    iterative refinement on the system without eps: x and the multipliers y (qpsolvers' signs,
    Px + q + A'y = 0).  ``factor``: that factorization when already made (the inertia test's).
    The answer is a stationary point; it is the QP's minimum when the inertia is (n, m, 0)
    (reported as ``found``).  The caller checks it as any backend answer."""
    t0 = time.perf_counter()
    n = problem.n
    A = problem.A if problem.A is not None and problem.A.shape[0] else None
    m = 0 if A is None else A.shape[0]
    K0 = kkt_matrix(problem.P, A, 0.0)
    f = factor or factor_kkt(problem.P, A)
    if f.solver is None:
        return QPSolution(None, np.zeros(m), np.zeros(0), np.zeros(n), False, False, "ldl", {}, 0,
                          time.perf_counter() - t0)
    rhs = np.concatenate([-problem.q, problem.b if m else np.zeros(0)])
    sol = f.solve(rhs)
    for _ in range(REFINE_ROUNDS):
        sol = sol + f.solve(rhs - K0 @ sol)
    x, y = sol[:n], sol[n:]
    found = f.inertia in (None, (n, m, 0)) and bool(np.all(np.isfinite(sol)))
    return QPSolution(x, y, np.zeros(0), np.zeros(n), found, False, "ldl", {}, 1, time.perf_counter() - t0)


def solve_on_working_set_kkt(problem: QPProblem, ws: WorkingSet, factor: Factor | None = None,
                             tol: float = CHECK_TOL, A_W=None) -> QPSolution:
    """The QP's KKT point on the working set ``ws``: its rows held with equality and the rest
    left out (:func:`solve_equality_qp`; ``factor``: the KKT matrix's factorization when made),
    the multipliers put back in the QP's layout (qpsolvers' signs: z >= 0 on G x <= h, z_box
    negative at a lower bound) and the answer checked on the whole QP
    (:func:`sqpglide.qp.check`): it passes when the left-out rows hold and the multipliers have
    their signs.  ``A_W``: ``ws.rows`` of the problem when already made (with ``factor``).  One
    attempt of the backend "ldl"."""
    n = problem.n
    A_W = ws.rows(problem.A, problem.G, n) if A_W is None else A_W
    eq = QPProblem(P=problem.P, q=problem.q, A=A_W if A_W.shape[0] else None,
                   b=ws.offsets(problem) if A_W.shape[0] else None)
    sol = solve_equality_qp(eq, factor)
    me = 0 if problem.A is None else problem.A.shape[0]
    mi = 0 if problem.G is None else problem.G.shape[0]
    w = sol.y
    sol.y = w[:me]
    sol.z = np.zeros(mi)
    k = me + ws.ineq.size
    sol.z[ws.ineq] = w[me:k]
    sol.z_box = np.zeros(n)
    sol.z_box[ws.low] = w[k:k + ws.low.size]
    sol.z_box[ws.high] = w[k + ws.low.size:]
    ok, res = check(problem, sol, tol) if sol.x is not None else (False, {})
    ok = ok and sol.found
    sol.ok, sol.residuals = ok, res
    error = None if sol.found else "the KKT matrix has the wrong inertia"
    sol.attempts = [{"backend": "ldl", "settings": "kkt", "found": sol.found, "ok": ok, "time": sol.time,
                     "error": error, "residuals": res}]
    return sol


#: an answer whose check missed by at most this factor of the tolerance is polished
NEAR_MISS = 1e3


def near_miss(residuals: dict, tol: float) -> bool:
    """The check's scaled residuals are all within NEAR_MISS tol (and finite)."""
    keys = ("primal_scaled", "dual_scaled", "dual_sign_scaled", "complementarity_scaled")
    vals = [residuals.get(k, np.inf) for k in keys]
    return bool(residuals) and all(np.isfinite(v) and v <= NEAR_MISS * tol for v in vals)


def equality_only(problem: QPProblem) -> bool:
    """No inequality rows and no finite bound: the QP's KKT conditions are one linear system."""
    no_rows = problem.G is None or problem.G.shape[0] == 0
    return no_rows and all(v is None or not np.any(np.isfinite(v)) for v in (problem.lb, problem.ub))


def worth_polishing(problem: QPProblem, residuals: dict, tol: float) -> bool:
    """A failed answer is polished when it missed by a little (:func:`near_miss`) or whatever
    its miss when the QP is :func:`equality_only` (its KKT system is then the exact answer)."""
    return near_miss(residuals, tol) or equality_only(problem)


def guessed_working_set(problem: QPProblem, sol) -> WorkingSet:
    """The rows an approximate answer holds: an inequality row or bound whose multiplier
    exceeds its slack (the classification of interior-point answers)."""
    n = problem.n
    ineq = np.zeros(0, dtype=int)
    if problem.G is not None and problem.G.shape[0] and sol.z is not None and np.size(sol.z):
        slack = problem.h - problem.G @ sol.x
        ineq = np.flatnonzero(sol.z > slack)
    zb = sol.z_box if sol.z_box is not None and np.size(sol.z_box) == n else np.zeros(n)
    low = high = np.zeros(0, dtype=int)
    if problem.lb is not None:
        low = np.flatnonzero(np.isfinite(problem.lb) & (-zb > sol.x - problem.lb))
    if problem.ub is not None:
        high = np.setdiff1d(np.flatnonzero(np.isfinite(problem.ub) & (zb > problem.ub - sol.x)), low)
    return WorkingSet(ineq, low, high)


def polished(problem: QPProblem, sol, tol: float = CHECK_TOL) -> QPSolution:
    """A backend's answer that missed the check by a little, polished: the KKT system on the
    rows it holds (:func:`guessed_working_set`), solved and checked on the whole QP (as OSQP's
    own polishing, with our check).  Its ``ok`` says whether the polished answer passed."""
    return solve_on_working_set_kkt(problem, guessed_working_set(problem, sol), None, tol)


__all__ = ["NEAR_MISS", "near_miss", "equality_only", "worth_polishing", "guessed_working_set", "polished",
           "factor_kkt", "Factor", "WorkingSet",
           "ldl", "positive_definite_sparse", "kkt_matrix", "reduced_positive_definite", "solve_equality_qp",
           "solve_on_working_set_kkt"]
