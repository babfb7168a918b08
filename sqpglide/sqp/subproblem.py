"""The QP subproblem of one SQP iteration (Eq. (2) of Appendix A.1) and its elastic form.

    min_d  1/2 d'B d + grad f(x)'d
    s.t.   c_E(x) + J_E d = 0,   c_I(x) + J_I d >= 0,   lb - x <= d <= ub - x

:func:`qp_hessian` makes B fit for the QP (convexified along the constraints expected active,
or clipped); :func:`solve_subproblem` solves the QP, and the elastic QP when the linearization
is inconsistent; :class:`QPCall` is how every QP of the SQP reaches :func:`sqpglide.qp.solve_qp`
(the backend, its settings, our check's tolerance, the fallbacks).

Sign conventions of a :class:`~sqpglide.qp.QPProblem` answer (qpsolvers'): the equality
multipliers ``y`` of A d = b, the inequality multipliers ``z >= 0`` of G d <= h (here G = -J_I,
h = c_I), ``z_box`` negative at a lower and positive at an upper bound.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import qr, solve_triangular

from ..qp import QPProblem, solve_on_working_set, solve_qp
from ..qp.ldl import Factor, WorkingSet, reduced_positive_definite, solve_on_working_set_kkt
from .hessian import DELTA_MAX, HessianApproximation, identity_like, inertia_shift, positive_definite
from .iterate import Iterate, zero_jacobian_rows
from .lbfgs import ProductForm, lifted_problem
from .merit import l1_violation

#: the elastic weight grows tenfold up to this value when the relaxed step adds violation
ELASTIC_RHO_MAX = 1e8
#: elastic QP rounds (weight increases) per iteration
ELASTIC_ROUNDS = 4


def any_sparse(*mats) -> bool:
    """Whether any of the matrices is a scipy.sparse one."""
    return any(sp.issparse(M) for M in mats)


@dataclass(frozen=True)
class QPCall:
    """How the SQP's QPs are solved: ``backend`` with extra ``settings``, answers checked to
    ``tol`` (scaled residuals), the retries and fallback backends of :func:`sqpglide.qp.solve_qp`
    when ``fallback``; ``rows``: ``"all"`` inequality rows in every QP, or ``"working_set"``
    (:func:`sqpglide.qp.solve_on_working_set`: the rows near their bound, and those the answer
    violates, with the answer checked on all)."""
    backend: str
    settings: dict | None = None
    tol: float = 1e-7
    fallback: bool = True
    rows: str = "all"

    def __call__(self, problem: QPProblem, initvals=None):
        if initvals is not None and np.size(initvals) < problem.n:     # a lifted QP: its extra variables at 0
            initvals = np.concatenate([initvals, np.zeros(problem.n - np.size(initvals))])

        def solve(p):
            return solve_qp(p, self.backend, initvals=initvals, settings=self.settings, tol=self.tol,
                            fallback=self.fallback)
        if self.rows == "working_set":
            return solve_on_working_set(problem, solve, tol=self.tol)
        return solve(problem)

    def single(self, problem: QPProblem, initvals=None):
        """One attempt with the backend itself: no retries, no fallbacks."""
        return QPCall(self.backend, self.settings, self.tol, False, self.rows)(problem, initvals)


@dataclass
class QPHessian:
    """The Hessian of one iteration's QPs: ``P`` for the QP of Eq. (2) and its second-order
    corrections, ``convex`` (the approximation's own positive semidefinite matrix) for the
    elastic QP.  ``kind``: "none" (the approximation is positive definite as it is),
    "augmented" (P = B + rho A'A over the rows A expected active, with the linear term
    rho A'(A d + r) that vanishes where those rows hold, so the QP's solution is that of B
    whenever they are active at it), "projected" (the same with A's rows orthonormalized:
    rho times the projector onto their span), "inertia" (an equality-only QP: P = B + delta I
    with the smallest delta that gives its KKT matrix the inertia (n, m, 0), solved on that
    matrix's LDL' factorization, ``factor``), or "eigen"/"shift" (P = ``convex``).  ``convex_of``
    is that matrix or a callable that makes it (the exact Hessian's shifted matrix, made only
    when a QP needs it)."""
    P: np.ndarray
    convex_of: object
    kind: str = "none"
    rho: float = 0.0
    A: np.ndarray | None = None
    rows: tuple = ()
    #: with orthonormalized rows (``augmentation`` "projector"): the map from the rows' offsets
    #: to those of the orthonormal rows (r -> R'^{-1} r[kept]), else None
    row_map: tuple | None = None
    #: kind "inertia": the LDL' factorization of the working set's KKT matrix, the shift delta,
    #: the working set, and what to use when the answer fails its check
    factor: Factor | None = None
    delta: float = 0.0
    working_set: WorkingSet | None = None
    working_rows: object = None        # the working set's rows, [J_E; -J_I[ineq]; I[low]; I[high]]
    then: object = None

    @property
    def convex(self):
        """The approximation's own positive definite matrix (the elastic QP's)."""
        if callable(self.convex_of):
            self.convex_of = self.convex_of()
        return self.convex_of

    def clipped(self) -> "QPHessian":
        """The same iteration's QP Hessian without the augmentation (``convex``)."""
        return self if self.P is self.convex else QPHessian(self.convex, self.convex, "eigen")

    def next(self) -> "QPHessian":
        """What the iteration's QP is solved with when this one's answer fails: the
        convexified matrix after the working set's KKT system, the clipped one after the
        augmented."""
        return self.then() if self.kind == "inertia" else self.clipped()

    def shift(self, ce, ci, lo, hi):
        """rho A'r for a QP with constraint offsets ce, ci and step bounds lo, hi."""
        if self.A is None:
            return 0.0
        eq, ineq, low, high = self.rows
        r = np.concatenate([ce if eq else np.zeros(0), ci[ineq], -lo[low], -hi[high]])
        if self.row_map is not None:
            kept, Rt = self.row_map
            r = solve_triangular(Rt, r[kept], lower=True)
        return self.rho * (self.A.T @ r)


#: eigenvalue floor of a QP Hessian, relative to the largest eigenvalue of the approximation
CONVEX_FLOOR = 1e-6
#: rho grows tenfold from |lambda_min(B)| / ||A'A|| up to this multiple of ||B|| / ||A'A|| (a larger
#: rho would only trade the indefiniteness for an ill-conditioned QP)
RHO_MAX = 1e6
#: a multiplier above this marks a constraint or bound as active in the last QP
ACTIVE_MULTIPLIER = 1e-10


#: a row whose pivot in the QR of the active rows is below this share of the largest is dependent
RANK_TOL = 1e-10


def orthonormal_rows(A: np.ndarray):
    """Orthonormal rows Q' spanning the rows of A (pivoted QR of A', dependent rows left out) and
    the map of offsets r -> R'^{-1} r[kept]: rho Q Q' is rho times the projector onto the rows'
    span, so B + rho Q Q' has B's reduced Hessian (as B + rho A'A) with a conditioning that does
    not depend on A's."""
    Q, R, piv = qr(A.T, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    k = int(np.sum(d > RANK_TOL * max(float(d.max(initial=0.0)), 1e-300)))
    return Q[:, :k].T, (piv[:k], R[:k, :k].T)


def qp_hessian(hess: HessianApproximation, it: Iterate, active, lo, hi, convexify: str,
               last_delta: float = 0.0) -> QPHessian:
    """Convexify the approximation along the constraints expected active, as far as possible.

    An SR1 or finite-difference approximation of the Hessian of the Lagrangian is indefinite
    in general; only its reduced Hessian (on the null space of the active constraints) need be
    positive definite at a minimum.  Clipping its eigenvalues changes that reduced Hessian
    and costs the SQP its fast local convergence (linear with rate about 0.9 on the CVP NLPs,
    measured).  Instead, B + rho A'A with A the equality rows, the inequality rows and bounds
    ``active`` in the last QP (rho grown until positive definite) has the same reduced
    Hessian (Debreu's lemma).  When no rho up to RHO_MAX works (the reduced Hessian itself is
    indefinite), or nothing is active, the clipped ``hess.matrix()`` (an identity shift was
    measured too: on the CVP NLPs it made the line search fail or crawl).

    With ``convexify`` "inertia" (the exact Hessian's default) the QP is first tried on its KKT
    system over its working set (:func:`working_set_hessian`), which needs no convex matrix at
    all; the convexified matrix is made only when that answer fails the check."""
    if not hess.indefinite:        # BFGS: positive definite by construction
        convex = hess.matrix()
        return QPHessian(convex, convex)
    if convexify == "eigen":
        convex = hess.matrix()
        return QPHessian(convex, convex, hess.convexified_as)
    if convexify == "inertia":
        return working_set_hessian(hess, it, active, lo, hi, last_delta)
    return convexified(hess, it, active)


def convexified(hess: HessianApproximation, it: Iterate, active) -> QPHessian:
    """B itself where positive definite, else B + rho A'A (or its projector form) along the
    rows ``active`` in the last QP, else the clipped or shifted ``hess.matrix()``
    (:func:`qp_hessian`)."""
    if sp.issparse(hess.raw()):
        return augmented_sparse(hess, it, active)
    convex = hess.matrix()
    ineq, low, high = active
    Je = it.Je.toarray() if sp.issparse(it.Je) else it.Je
    Ji = it.Ji.toarray() if sp.issparse(it.Ji) else it.Ji
    eye = np.eye(it.x.size)
    A = np.vstack([Je, Ji[ineq], eye[low], eye[high]])
    if A.shape[0] == 0:             # nothing to convexify along: the clipped elements
        return QPHessian(convex, convex, hess.convexified_as)
    B = hess.raw()
    w = np.linalg.eigvalsh(B)
    scale = max(float(np.max(np.abs(w), initial=0.0)), 1e-300)
    if w[0] >= CONVEX_FLOOR * scale:
        return QPHessian(B, convex)
    rows = (Je.shape[0] > 0, ineq, low, high)
    H = augmented(B, A, None, w[0], scale, convex, rows)
    if H is None and hess.augmentation == "projector":
        # ill-conditioned rows: rho A'A stays indefinite up to RHO_MAX although the reduced
        # Hessian is positive definite; the projector onto their span has no such conditioning
        Q, row_map = orthonormal_rows(A)
        H = augmented(B, Q, row_map, w[0], scale, convex, rows)
    return H if H is not None else QPHessian(convex, convex, hess.convexified_as)


def working_set(it: Iterate, active, lo, hi) -> WorkingSet:
    """The rows held with equality in the QP's KKT system: the inequality rows and bounds
    ``active`` in the last QP (constant rows, a zero Jacobian row, left out; a variable at both
    bounds only once)."""
    ineq, low, high = active
    if it.zero_rows is not None and ineq.size:
        ineq = ineq[~it.zero_rows[ineq]]
    low = low[np.isfinite(lo[low])]
    high = np.setdiff1d(high[np.isfinite(hi[high])], low)
    return WorkingSet(ineq, low, high)


def working_set_hessian(hess: HessianApproximation, it: Iterate, active, lo, hi,
                        last_delta: float) -> QPHessian:
    """P = B + delta I with the smallest delta (Algorithm IC of Waechter & Biegler 2006: 0
    first, then from DELTA_FIRST or a third of ``last_delta``, growing) at which the KKT matrix
    [[P, A_W'], [A_W, -eps I]] of the equality rows and the working set (:func:`working_set`)
    has the inertia (n, m, 0): P is then positive definite on the null space of A_W, and the
    KKT system's solution is the QP's minimum wherever the rest of the QP's rows hold there and
    the multipliers have their signs (the check says; :func:`sqpglide.qp.ldl.solve_on_working_set_kkt`).
    With delta = 0 the step is Newton's on the KKT conditions (quadratic convergence).  Where no
    delta up to DELTA_MAX works, or the answer fails its check, :func:`convexified` (``then``)."""
    B = hess.raw()
    ws = working_set(it, active, lo, hi)
    A_W = ws.rows(it.Je, -it.Ji if sp.issparse(it.Ji) else -np.asarray(it.Ji), it.x.size)
    made: dict = {}

    def corrected(M) -> bool:
        ok, made["factor"] = reduced_positive_definite(M, A_W)
        return ok
    then = lambda: convexified(hess, it, active)
    delta = inertia_shift(B, last_delta, corrected)     # the last factorization tried is P's
    if delta >= DELTA_MAX:
        return then()
    P = B + delta * identity_like(B) if delta else B
    return QPHessian(P, hess.matrix, "inertia", factor=made["factor"], delta=delta, working_set=ws,
                     working_rows=A_W, then=then)


def inf_norm(M) -> float:
    """max_i sum_j |M_ij| of a sparse matrix (a bound on its spectral radius)."""
    sums = np.asarray(abs(M).sum(axis=1)).ravel()
    return float(np.max(sums, initial=0.0))


def augmented_sparse(hess: HessianApproximation, it: Iterate, active) -> QPHessian:
    """The sparse counterpart of :func:`augmented` (a scipy.sparse exact Hessian): B itself when
    its LDL' pivots are positive above the floor; else B + rho A'A over the rows expected active
    (A sparse), rho grown tenfold from scale / ||A'A|| up to RHO_MAX scale / ||A'A||, with scale
    = ||B||_inf (a bound on B's largest eigenvalue) and positive definiteness by LDL' pivots;
    else the shifted ``hess.matrix()``."""
    B = sp.csc_matrix(hess.raw())
    ineq, low, high = active
    n = it.x.size
    eye = sp.identity(n, format="csr")
    Je, Ji = sp.csr_matrix(it.Je), sp.csr_matrix(it.Ji)
    A = sp.vstack([Je, Ji[ineq], eye[low], eye[high]], format="csc")
    scale = max(inf_norm(B), 1e-300)
    floor = CONVEX_FLOOR * scale * sp.identity(n, format="csc")
    if positive_definite(B - floor):
        return QPHessian(B, hess.matrix)
    if A.shape[0] == 0:
        return QPHessian(hess.matrix(), hess.matrix(), hess.convexified_as)
    AtA = (A.T @ A).tocsc()
    norm_AtA = max(inf_norm(AtA), 1e-300)
    rho, rho_max = scale / norm_AtA, RHO_MAX * scale / norm_AtA
    while True:
        P = (B + rho * AtA).tocsc()
        if positive_definite(P - floor):
            return QPHessian(P, hess.matrix, "augmented", float(rho), A, (Je.shape[0] > 0, ineq, low, high))
        if rho >= rho_max:
            return QPHessian(hess.matrix(), hess.matrix(), hess.convexified_as)
        rho = min(10.0 * rho, rho_max)


def augmented(B, A, row_map, w_min: float, scale: float, convex, rows) -> QPHessian | None:
    """B + rho A'A with rho grown tenfold from |lambda_min(B)| / ||A'A|| until positive definite
    (within CONVEX_FLOOR), or None when RHO_MAX is reached (the reduced Hessian is indefinite, or
    the rows too ill-conditioned for this form)."""
    AtA = A.T @ A
    # orthonormal rows: A'A is a projector, of norm 1
    norm_AtA = 1.0 if row_map is not None else max(float(np.linalg.eigvalsh(AtA)[-1]), 1e-300)
    rho, rho_max = (CONVEX_FLOOR * scale - w_min) / norm_AtA, RHO_MAX * scale / norm_AtA
    floor = CONVEX_FLOOR * scale * np.eye(B.shape[0])
    while True:
        P = B + rho * AtA
        if positive_definite(P - floor):         # its eigenvalues at least CONVEX_FLOOR scale
            return QPHessian(P, convex, "augmented" if row_map is None else "projected", float(rho), A, rows,
                             row_map)
        if rho >= rho_max:
            return None
        rho = min(10.0 * rho, rho_max)


#: the QP offset of a constant, satisfied inequality row (a zero Jacobian row with c_i >= 0):
#: 0'd >= -1 holds strictly, so the row's multiplier is zero.  Left at its value (0 for a path
#: constraint on its bound at a fixed initial state), the row is active with any multiplier,
#: an interior-point backend returns an arbitrary one, and through the penalty floor
#: (:data:`sqpglide.sqp.merit.PENALTY_FLOOR`) that value sets the weight of every constraint
#: in the merit: on non-uniform N = 20 it jumped between 4 and 2400 from one iteration to the
#: next, for 140 iterations of crawling (docs/reproduction.md)
CONSTANT_ROW_OFFSET = 1.0


def qp_offsets(Ji, ci, zero_rows=None):
    """The QP's inequality offsets: c_I, with the constant satisfied rows (zero Jacobian row,
    ``zero_rows`` if given, and c_i >= 0) raised to CONSTANT_ROW_OFFSET."""
    if ci.size == 0:
        return ci
    constant = (zero_jacobian_rows(Ji) if zero_rows is None else zero_rows) & (ci >= 0.0)
    return np.where(constant, np.maximum(ci, CONSTANT_ROW_OFFSET), ci) if constant.any() else ci



def active_sets(z, zb, ci=None, x_lo=None, x_hi=None):
    """(inequality rows, lower bounds, upper bounds) active in the last QP (multipliers), or
    before any QP, those that hold with equality at x (``ci``, the distances to the bounds)."""
    if z is None:
        return (np.flatnonzero(ci <= 0.0), np.flatnonzero(x_lo >= 0.0), np.flatnonzero(x_hi <= 0.0))
    return (np.flatnonzero(z > ACTIVE_MULTIPLIER), np.flatnonzero(zb < -ACTIVE_MULTIPLIER),
            np.flatnonzero(zb > ACTIVE_MULTIPLIER))



def qp_problem(H: QPHessian, g, ce, Je, ci, Ji, lo, hi, zero_rows=None) -> QPProblem:
    """The QP of Eq. (2) of Appendix A.1 with H's matrix (a limited-memory product form lifted,
    :func:`sqpglide.sqp.lbfgs.lifted_problem`)."""
    B = H.P
    g = g + H.shift(ce, ci, lo, hi)
    product = isinstance(B, ProductForm)
    if product:
        B = sp.csc_matrix(B.shape)
    elif any_sparse(Je, Ji):
        B = sp.csc_matrix(B)
    ci = qp_offsets(Ji, ci, zero_rows)
    problem = QPProblem(P=B, q=g, G=-Ji if Ji.shape[0] else None, h=ci if Ji.shape[0] else None,
                        A=Je if Je.shape[0] else None, b=-ce if Je.shape[0] else None,
                        lb=lo if np.any(np.isfinite(lo)) else None,
                        ub=hi if np.any(np.isfinite(hi)) else None)
    return lifted_problem(H.P, problem) if product else problem



def elastic_qp(B, g, ce, Je, ci, Ji, lo, hi, rho, relax=None, zero_rows=None) -> QPProblem:
    """Relaxed QP: c_E + J_E d = v - w, c_I + J_I d + s >= 0 (rows in ``relax``), v, w, s >= 0.

    ``relax`` (a boolean mask over the inequalities; default all) limits the
    slacks to the rows that need them, which keeps large QPs small.  Sparse Jacobians give
    a sparse QP, with the same variables and rows.
    """
    n, me, mi = g.size, ce.size, ci.size
    product = B if isinstance(B, ProductForm) else None
    if product is not None:              # lifted after the slacks are in place
        B, Je, Ji = sp.csc_matrix((n, n)), sp.csc_matrix(Je), sp.csc_matrix(Ji)
    relax = np.ones(mi, dtype=bool) if relax is None else np.asarray(relax, dtype=bool)
    ms = int(relax.sum())
    N = n + 2 * me + ms
    if any_sparse(Je, Ji):
        eye, zeros = (lambda k: sp.identity(k, format="csc")), (lambda r, c: sp.csc_matrix((r, c)))
        hstack = lambda blocks: sp.hstack(blocks, format="csc")
        P = sp.block_diag([sp.csc_matrix(B), 1e-8 * eye(N - n)], format="csc")
        S = sp.csc_matrix((-np.ones(ms), (np.flatnonzero(relax), np.arange(ms))), shape=(mi, ms))
    else:
        eye, zeros, hstack = np.eye, (lambda r, c: np.zeros((r, c))), np.hstack
        P = np.zeros((N, N))
        P[:n, :n] = B
        P[n:, n:] = 1e-8 * np.eye(N - n)
        S = np.zeros((mi, ms))
        S[np.flatnonzero(relax), np.arange(ms)] = -1.0
    q = np.concatenate([g, np.full(N - n, rho)])
    A = hstack([Je, -eye(me), eye(me), zeros(me, ms)]) if me else None
    G = hstack([-Ji, zeros(mi, 2 * me), S]) if mi else None
    lb = np.concatenate([lo, np.zeros(N - n)])
    ub = np.concatenate([hi, np.full(N - n, np.inf)])
    problem = QPProblem(P=P, q=q, G=G, h=qp_offsets(Ji, ci, zero_rows) if mi else None, A=A,
                        b=-ce if me else None, lb=lb, ub=ub)
    return lifted_problem(product, problem) if product is not None else problem



def split_solution(sol, n, me, mi):
    d = sol.x[:n]
    y = sol.y[:me] if me else np.zeros(0)
    z = sol.z[:mi] if mi else np.zeros(0)
    zb = sol.z_box[:n] if np.size(sol.z_box) >= n else np.zeros(n)
    return d, y, z, zb



def solver_for(H: QPHessian, qp: QPCall):
    """How a QP with the Hessian H is solved: on its KKT matrix's factorization (kind
    "inertia"), by the backend alone (kind "augmented": a failure costs no fallbacks), or by
    ``qp`` with its retries and fallbacks.  A callable (problem, initvals) -> QPSolution."""
    if H.kind == "inertia":
        return lambda problem, initvals=None: solve_on_working_set_kkt(problem, H.working_set, H.factor,
                                                                       qp.tol, H.working_rows)
    return qp.single if H.kind == "augmented" else qp


@dataclass
class Subproblem:
    """The answer of one iteration's QP (the plain one, or the elastic one)."""
    sol: object
    time: float
    status: str
    backend: str
    iterations: int | None
    elastic: bool
    rho_el: float
    hessian: "QPHessian | None" = None      # the QP Hessian the answer is for


def solve_subproblem(H: QPHessian, it: Iterate, lo, hi, qp: QPCall, d_prev, rho_el,
                     feas_tol: float) -> Subproblem:
    """The QP of Eq. (2) of Appendix A.1; when its check fails, the elastic QP.

    The elastic weight ``rho_el`` is independent of the merit penalty and grows only when
    the relaxed step predicts an increase of the constraint violation.
    """
    qp_time = 0.0
    while H.kind in ("augmented", "inertia"):
        # augmented: its rho can leave the QP ill-conditioned; inertia: the KKT system's answer
        # is checked as a backend's.  One attempt each, then the next matrix (QPHessian.next)
        sol = solver_for(H, qp)(qp_problem(H, it.g, it.ce, it.Je, it.ci, it.Ji, lo, hi, it.zero_rows), d_prev)
        qp_time += sol.time
        if sol.ok:
            return Subproblem(sol, qp_time, sol.status, sol.backend, sol.iterations, False, rho_el, H)
        H = H.next()
    sol = qp(qp_problem(H, it.g, it.ce, it.Je, it.ci, it.Ji, lo, hi, it.zero_rows), d_prev)
    qp_time += sol.time
    if sol.ok:
        return Subproblem(sol, qp_time, sol.status, sol.backend, sol.iterations, False, rho_el, H)
    viol_now = l1_violation(it.ce, it.ci)
    # slacks first only on the inequalities that are violated or nearly so
    near = it.ci < 1.0 if it.ci.size else None
    for _ in range(ELASTIC_ROUNDS):
        relaxed = elastic_qp(H.convex, it.g, it.ce, it.Je, it.ci, it.Ji, lo, hi, rho_el, near, it.zero_rows)
        sol = qp(relaxed)
        qp_time += sol.time
        if not sol.ok and near is not None and not near.all():
            near = None
            sol = qp(elastic_qp(H.convex, it.g, it.ce, it.Je, it.ci, it.Ji, lo, hi, rho_el,
                                zero_rows=it.zero_rows))
            qp_time += sol.time
        if sol.x is None:
            break
        dd = sol.x[:it.g.size]
        lin = l1_violation(it.ce + it.Je @ dd, it.ci + it.Ji @ dd)
        if lin <= viol_now * (1.0 + 1e-9) or lin <= feas_tol or rho_el >= ELASTIC_RHO_MAX:
            break
        rho_el *= 10.0
    return Subproblem(sol, qp_time, "elastic:" + sol.status, sol.backend, sol.iterations, True, rho_el,
                      H.clipped())


