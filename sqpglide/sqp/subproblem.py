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
from .hessian import HessianApproximation, positive_definite
from .iterate import Iterate, zero_jacobian_rows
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
    rho times the projector onto their span), or "eigen"/"shift" (P = ``convex``)."""
    P: np.ndarray
    convex: np.ndarray
    kind: str = "none"
    rho: float = 0.0
    A: np.ndarray | None = None
    rows: tuple = ()
    #: with orthonormalized rows (``augmentation`` "projector"): the map from the rows' offsets
    #: to those of the orthonormal rows (r -> R'^{-1} r[kept]), else None
    row_map: tuple | None = None

    def clipped(self) -> "QPHessian":
        """The same iteration's QP Hessian without the augmentation (``convex``)."""
        return self if self.P is self.convex else QPHessian(self.convex, self.convex, "eigen")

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


def qp_hessian(hess: HessianApproximation, it: Iterate, active, lo, hi,
               convexify: str) -> QPHessian:
    """Convexify the approximation along the constraints expected active, as far as possible.

    An SR1 or finite-difference approximation of the Hessian of the Lagrangian is indefinite
    in general; only its reduced Hessian (on the null space of the active constraints) need be
    positive definite at a minimum.  Clipping its eigenvalues changes that reduced Hessian
    and costs the SQP its fast local convergence (linear with rate about 0.9 on the CVP NLPs,
    measured).  Instead, B + rho A'A with A the equality rows, the inequality rows and bounds
    ``active`` in the last QP (rho grown until positive definite) has the same reduced
    Hessian (Debreu's lemma).  When no rho up to RHO_MAX works (the reduced Hessian itself is
    indefinite), or nothing is active, the clipped ``hess.matrix()`` (an identity shift was
    measured too: on the CVP NLPs it made the line search fail or crawl)."""
    convex = hess.matrix()
    if not hess.indefinite:        # BFGS: positive definite by construction
        return QPHessian(convex, convex)
    if convexify == "eigen":
        return QPHessian(convex, convex, hess.convexified_as)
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
    B = H.P
    g = g + H.shift(ce, ci, lo, hi)
    if any_sparse(Je, Ji):
        B = sp.csc_matrix(B)
    ci = qp_offsets(Ji, ci, zero_rows)
    return QPProblem(P=B, q=g, G=-Ji if Ji.shape[0] else None, h=ci if Ji.shape[0] else None,
                     A=Je if Je.shape[0] else None, b=-ce if Je.shape[0] else None,
                     lb=lo if np.any(np.isfinite(lo)) else None, ub=hi if np.any(np.isfinite(hi)) else None)



def elastic_qp(B, g, ce, Je, ci, Ji, lo, hi, rho, relax=None, zero_rows=None) -> QPProblem:
    """Relaxed QP: c_E + J_E d = v - w, c_I + J_I d + s >= 0 (rows in ``relax``), v, w, s >= 0.

    ``relax`` (a boolean mask over the inequalities; default all) limits the
    slacks to the rows that need them, which keeps large QPs small.  Sparse Jacobians give
    a sparse QP, with the same variables and rows.
    """
    n, me, mi = g.size, ce.size, ci.size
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
    return QPProblem(P=P, q=q, G=G, h=qp_offsets(Ji, ci, zero_rows) if mi else None, A=A,
                     b=-ce if me else None, lb=lb, ub=ub)



def split_solution(sol, n, me, mi):
    d = sol.x[:n]
    y = sol.y[:me] if me else np.zeros(0)
    z = sol.z[:mi] if mi else np.zeros(0)
    zb = sol.z_box[:n] if np.size(sol.z_box) >= n else np.zeros(n)
    return d, y, z, zb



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
    if H.kind == "augmented":
        # its rho can leave the QP ill-conditioned: one attempt, then the clipped matrix
        sol = qp.single(qp_problem(H, it.g, it.ce, it.Je, it.ci, it.Ji, lo, hi, it.zero_rows), d_prev)
        if sol.ok:
            return Subproblem(sol, sol.time, sol.status, sol.backend, sol.iterations, False, rho_el, H)
        qp_time, H = sol.time, H.clipped()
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


