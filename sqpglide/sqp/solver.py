"""SQP with damped BFGS, L1 merit line search and elastic QPs (Appendix A.1).

Each iteration solves the QP subproblem of Eq. (2) of Appendix A.1,

    min_d  1/2 d'B d + grad f(x)'d
    s.t.   c_E(x) + J_E d = 0,   c_I(x) + J_I d >= 0,   lb - x <= d <= ub - x,

with B a Powell-damped BFGS approximation of the Hessian of the Lagrangian
(the QP keeps every constraint; the active set is whatever the QP finds).
The step length minimizes the exact L1 merit function approximately
(Armijo backtracking, with a second-order correction when the full step is
rejected).  When the linearized constraints are inconsistent the elastic QP
(constraint violations as penalized slacks) is solved instead.

Termination (all at x_k with the multipliers of the QP solved there):
  stationarity   ||grad f - J_E' l_E - J_I' l_I - l_B||_inf / max(1, ||grad f||_inf) <= tol
  feasibility    max constraint or bound violation <= feas_tol
  complementarity max |l_i c_i| <= comp_tol (inequalities and bounds)
"""
from __future__ import annotations

import inspect
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.optimize import OptimizeResult

from ..qp import QPProblem, solve_qp
from ..qp.backends import spec
from .hessian import Element, FiniteDifferenceHessian, make_hessian
from .history import HEADER, IterationRecord, format_record
from .merit import l1_violation, max_violation, merit, update_penalty
from .nlp import build_nlp

DEFAULTS = {
    "maxiter": 200,          # SQP iterations
    "maxfev": None,          # objective evaluations (default: 200 (n + 1) + 1000)
    "tol": 1e-6,             # scaled stationarity
    "feas_tol": 1e-6,        # absolute constraint violation
    "comp_tol": 1e-6,        # complementarity
    "disp": False,           # print the iteration table
    "fd": "forward",         # finite differences: 'forward' or 'central'
    "batch": None,           # batched evaluator X (k, n) -> (f, c_eq, c_ineq)
    "armijo": 1e-4,          # sufficient-decrease constant of the line search
    "soc": True,             # second-order correction
    "damping": 0.2,          # Powell damping threshold
    "qp_settings": None,     # extra backend settings for the QP solves
    "qp_fallback": True,     # on a failed QP check, retry and try other backends
    "qp_tol": 1e-7,          # scaled residual a QP answer must meet
    "elastic_penalty": None, # initial weight of the elastic slacks (default 100 max(1, |grad f|))
    "hessian": "bfgs",       # 'bfgs' (dense), 'block-bfgs'/'block-sr1' (need 'blocks'),
                             # 'partitioned-bfgs'/'partitioned-sr1' (need 'elements')
    "blocks": None,          # disjoint variable index blocks of a block-diagonal Hessian
    "elements": None,        # x -> list of hessian.Element (partially separable NLPs)
    "hessian_init": None,    # (n, n) matrix, or an earlier result's quasi_newton, to start from
    "hessian_seed": None,    # 'fd': a partitioned approximation takes finite-difference element
                             # Hessians at its first accepted point instead of the first update
    "hessian_reseed": None,  # with hessian_seed 'fd': a window W of accepted iterations; the
                             # seed is taken again where the SQP crawls (see StallMonitor)
    "sparse": False,         # Jacobians and QP matrices as scipy.sparse CSC (dense-only QP
                             # backends get them dense); on by itself when a jac is sparse
    "convexify": "eigen",    # an indefinite (SR1, fd) Hessian in the QP: 'eigen' (its
                             # eigenvalues clipped) or 'augmented' (B + rho A'A along the
                             # constraints active in the last QP, else clipped); see _qp_hessian
}

STATUS = {0: "Optimization terminated successfully (KKT conditions satisfied)",
          1: "Iteration limit reached",
          2: "Function evaluation limit reached",
          3: "Line search failed to reduce the merit function",
          4: "Problem appears infeasible: the elastic QP cannot reduce the constraint violation",
          5: "QP subproblem could not be solved",
          6: "Stopped by the callback",
          7: "Stopped by the callback (StopIteration)",
          8: "The step vanished while the KKT conditions fail (stationarity above 100 tol)"}


def _sparse(*mats) -> bool:
    return any(sp.issparse(M) for M in mats)


@dataclass
class QPHessian:
    """The Hessian of one iteration's QPs: ``P`` for the QP of Eq. (2) and its second-order
    corrections, ``convex`` (the approximation's own positive semidefinite matrix) for the
    elastic QP.  ``kind``: "none" (the approximation is positive definite as it is),
    "augmented" (P = B + rho A'A over the rows A expected active, with the linear term
    rho A'(A d + r) that vanishes where those rows hold, so the QP's solution is that of B
    whenever they are active at it), or "eigen" (P = ``convex``)."""
    P: np.ndarray
    convex: np.ndarray
    kind: str = "none"
    rho: float = 0.0
    A: np.ndarray | None = None
    rows: tuple = ()

    def clipped(self) -> "QPHessian":
        """The same iteration's QP Hessian without the augmentation (``convex``)."""
        return self if self.P is self.convex else QPHessian(self.convex, self.convex, "eigen")

    def shift(self, ce, ci, lo, hi):
        """rho A'r for a QP with constraint offsets ce, ci and step bounds lo, hi."""
        if self.A is None:
            return 0.0
        eq, ineq, low, high = self.rows
        r = np.concatenate([ce if eq else np.zeros(0), ci[ineq], -lo[low], -hi[high]])
        return self.rho * (self.A.T @ r)


#: eigenvalue floor of a QP Hessian, relative to the largest eigenvalue of the approximation
CONVEX_FLOOR = 1e-6
#: rho grows tenfold from |lambda_min(B)| / ||A'A|| up to this multiple of ||B|| / ||A'A|| (a larger
#: rho would only trade the indefiniteness for an ill-conditioned QP)
RHO_MAX = 1e6
#: a multiplier above this marks a constraint or bound as active in the last QP
ACTIVE_MULTIPLIER = 1e-10


def _qp_hessian(hess, it: "Iterate", active, lo, hi, convexify: str = "eigen") -> QPHessian:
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
    if not getattr(hess, "indefinite", False):        # BFGS: positive definite by construction
        return QPHessian(convex, convex)
    if convexify == "eigen":
        return QPHessian(convex, convex, "eigen")
    ineq, low, high = active
    Je = it.Je.toarray() if sp.issparse(it.Je) else it.Je
    Ji = it.Ji.toarray() if sp.issparse(it.Ji) else it.Ji
    eye = np.eye(it.x.size)
    A = np.vstack([Je, Ji[ineq], eye[low], eye[high]])
    if A.shape[0] == 0:             # nothing to convexify along: the clipped elements
        return QPHessian(convex, convex, "eigen")
    B = hess.raw()
    w = np.linalg.eigvalsh(B)
    scale = max(float(np.max(np.abs(w), initial=0.0)), 1e-300)
    if w[0] >= CONVEX_FLOOR * scale:
        return QPHessian(B, convex)
    AtA = A.T @ A
    norm_AtA = max(float(np.linalg.eigvalsh(AtA)[-1]), 1e-300)
    rho, rho_max = (CONVEX_FLOOR * scale - w[0]) / norm_AtA, RHO_MAX * scale / norm_AtA
    rows = (Je.shape[0] > 0, ineq, low, high)
    while True:
        P = B + rho * AtA
        if np.linalg.eigvalsh(P)[0] >= CONVEX_FLOOR * scale:
            return QPHessian(P, convex, "augmented", float(rho), A, rows)
        if rho >= rho_max:
            break
        rho = min(10.0 * rho, rho_max)
    return QPHessian(convex, convex, "eigen")      # the reduced Hessian itself is indefinite


def _active_sets(z, zb, ci=None, x_lo=None, x_hi=None):
    """(inequality rows, lower bounds, upper bounds) active in the last QP (multipliers), or
    before any QP, those that hold with equality at x (``ci``, the distances to the bounds)."""
    if z is None:
        return (np.flatnonzero(ci <= 0.0), np.flatnonzero(x_lo >= 0.0), np.flatnonzero(x_hi <= 0.0))
    return (np.flatnonzero(z > ACTIVE_MULTIPLIER), np.flatnonzero(zb < -ACTIVE_MULTIPLIER),
            np.flatnonzero(zb > ACTIVE_MULTIPLIER))


#: the QP offset of a constant, satisfied inequality row (a zero Jacobian row with c_i >= 0):
#: 0'd >= -1 holds strictly, so the row's multiplier is zero.  Left at its value (0 for a path
#: constraint on its bound at a fixed initial state), the row is active with any multiplier,
#: an interior-point backend returns an arbitrary one, and through the penalty floor
#: (:data:`sqpglide.sqp.merit.PENALTY_FLOOR`) that value sets the weight of every constraint
#: in the merit: on non-uniform N = 20 it jumped between 4 and 2400 from one iteration to the
#: next, for 140 iterations of crawling (docs/reproduction.md)
CONSTANT_ROW_OFFSET = 1.0


def _zero_rows(J) -> np.ndarray:
    """Which rows of a (dense or sparse) Jacobian are zero."""
    return np.asarray(abs(J).sum(axis=1)).ravel() == 0.0


def _qp_offsets(Ji, ci, zero_rows=None):
    """The QP's inequality offsets: c_I, with the constant satisfied rows (zero Jacobian row,
    ``zero_rows`` if given, and c_i >= 0) raised to CONSTANT_ROW_OFFSET."""
    if ci.size == 0:
        return ci
    constant = (_zero_rows(Ji) if zero_rows is None else zero_rows) & (ci >= 0.0)
    return np.where(constant, np.maximum(ci, CONSTANT_ROW_OFFSET), ci) if constant.any() else ci


def _qp(H: QPHessian, g, ce, Je, ci, Ji, lo, hi, zero_rows=None) -> QPProblem:
    B = H.P
    g = g + H.shift(ce, ci, lo, hi)
    if _sparse(Je, Ji):
        B = sp.csc_matrix(B)
    ci = _qp_offsets(Ji, ci, zero_rows)
    return QPProblem(P=B, q=g, G=-Ji if Ji.shape[0] else None, h=ci if Ji.shape[0] else None,
                     A=Je if Je.shape[0] else None, b=-ce if Je.shape[0] else None,
                     lb=lo if np.any(np.isfinite(lo)) else None, ub=hi if np.any(np.isfinite(hi)) else None)


def _elastic_qp(B, g, ce, Je, ci, Ji, lo, hi, rho, relax=None, zero_rows=None) -> QPProblem:
    """Relaxed QP: c_E + J_E d = v - w, c_I + J_I d + s >= 0 (rows in ``relax``), v, w, s >= 0.

    ``relax`` (a boolean mask over the inequalities; default all) limits the
    slacks to the rows that need them, which keeps large QPs small.  Sparse Jacobians give
    a sparse QP, with the same variables and rows.
    """
    n, me, mi = g.size, ce.size, ci.size
    relax = np.ones(mi, dtype=bool) if relax is None else np.asarray(relax, dtype=bool)
    ms = int(relax.sum())
    N = n + 2 * me + ms
    if _sparse(Je, Ji):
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
    return QPProblem(P=P, q=q, G=G, h=_qp_offsets(Ji, ci, zero_rows) if mi else None, A=A,
                     b=-ce if me else None, lb=lb, ub=ub)


def _split(sol, n, me, mi):
    d = sol.x[:n]
    y = sol.y[:me] if me else np.zeros(0)
    z = sol.z[:mi] if mi else np.zeros(0)
    zb = sol.z_box[:n] if np.size(sol.z_box) >= n else np.zeros(n)
    return d, y, z, zb


def _wants_intermediate(callback) -> bool:
    try:
        return "intermediate_result" in inspect.signature(callback).parameters
    except (TypeError, ValueError):
        return False


#: a step whose ||d||_inf is below this, relative to 1 + ||x||_inf, is no step at all
TINY_STEP = 1e-14
#: an elastic step this small (relative) that leaves the constraints violated: infeasible
ELASTIC_STALL = 1e-10
#: merit decrease below this (relative to 1 + |phi|) is below the working precision of f
PRECISION_DECREASE = 1e-10
#: with no acceptable step, x counts as optimal when stationarity is within this factor of tol
PRECISION_STAT_FACTOR = 100.0
#: the elastic weight grows tenfold up to this value when the relaxed step adds violation
ELASTIC_RHO_MAX = 1e8
#: elastic QP rounds (weight increases) per iteration
ELASTIC_ROUNDS = 4
#: second-order corrections of a rejected full step at most (IPOPT's max_soc), each to cut
#: the constraint violation of the trial point by this factor at least (IPOPT's kappa_soc)
SOC_ROUNDS = 4
SOC_CONTRACTION = 0.99


#: the stall test of the re-seed: over a window, the best stationarity at feasible points stayed
#: above this share of the best of the window before ...
RESEED_RATIO = 0.5
#: ... while below this (far from a solution a quasi-Newton matrix is still being learned)
RESEED_BELOW = 1e-2
#: a point counts as feasible for the stall test within this multiple of feas_tol
RESEED_FEASIBLE = 10.0


@dataclass
class StallMonitor:
    """Whether the SQP crawls: over ``window`` accepted iterations at (nearly) feasible points,
    the best scaled stationarity did not fall below RESEED_RATIO times the best of the window
    before, and is below RESEED_BELOW.  Finite-difference element Hessians at the current point
    then replace a partitioned SR1's learned curvature (on the CVP's chi = 400 run: 124
    iterations instead of 245, docs/reproduction.md).  After a stall the windows start afresh."""
    window: int
    seen: list = field(default_factory=list)

    def stalled(self, stationarity: float, feasible: bool) -> bool:
        self.seen.append(float(stationarity) if feasible else np.inf)
        w = self.window
        if len(self.seen) < 2 * w:
            return False
        best = min(self.seen[-w:])
        if RESEED_RATIO * min(self.seen[-2 * w:-w]) < best < RESEED_BELOW:
            self.seen.clear()
            return True
        return False


def _stall_monitor(opts) -> StallMonitor | None:
    """The monitor of ``options["hessian_reseed"]`` (None when unset), the option validated."""
    w = opts["hessian_reseed"]
    if w is None:
        return None
    if opts["hessian_seed"] != "fd":
        raise ValueError("options: hessian_reseed needs hessian_seed 'fd'")
    if isinstance(w, bool) or not isinstance(w, (int, np.integer)) or w < 1:
        raise ValueError(f"options: hessian_reseed must be a window of at least 1 iteration, got {w!r}")
    return StallMonitor(int(w))


@dataclass
class Iterate:
    """The current point of the SQP with its function values and derivatives."""
    x: np.ndarray
    f: float
    ce: np.ndarray
    ci: np.ndarray
    g: np.ndarray | None = None
    Je: np.ndarray | None = None
    Ji: np.ndarray | None = None
    zero_rows: np.ndarray | None = None     # the inequality rows of Ji that are zero

    elements: list | None = None

    def with_derivatives(self, nlp, elements=None) -> "Iterate":
        self.g, self.Je, self.Ji = nlp.derivatives(self.x, self.f, self.ce, self.ci)
        self.zero_rows = _zero_rows(self.Ji)
        if elements is not None:
            self.elements = elements(self.x)
        return self


def _evaluate(nlp, x) -> Iterate:
    return Iterate(x, nlp.f(x), nlp.c_eq(x), nlp.c_ineq(x))


def _qp_call(problem, qp_solver, opts, initvals=None):
    return solve_qp(problem, qp_solver, initvals=initvals, settings=opts["qp_settings"],
                    tol=opts["qp_tol"], fallback=opts["qp_fallback"])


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


def _subproblem(H: QPHessian, it: Iterate, lo, hi, qp_solver, opts, d_prev, rho_el) -> Subproblem:
    """The QP of Eq. (2) of Appendix A.1; when its check fails, the elastic QP.

    The elastic weight ``rho_el`` is independent of the merit penalty and grows only when
    the relaxed step predicts an increase of the constraint violation.
    """
    qp_time = 0.0
    if H.kind == "augmented":
        # its rho can leave the QP ill-conditioned: one attempt, then the clipped matrix
        single = {**opts, "qp_fallback": False}
        sol = _qp_call(_qp(H, it.g, it.ce, it.Je, it.ci, it.Ji, lo, hi, it.zero_rows), qp_solver, single,
                       d_prev)
        if sol.ok:
            return Subproblem(sol, sol.time, sol.status, sol.backend, sol.iterations, False, rho_el, H)
        qp_time, H = sol.time, H.clipped()
    sol = _qp_call(_qp(H, it.g, it.ce, it.Je, it.ci, it.Ji, lo, hi, it.zero_rows), qp_solver, opts, d_prev)
    qp_time += sol.time
    if sol.ok:
        return Subproblem(sol, qp_time, sol.status, sol.backend, sol.iterations, False, rho_el, H)
    viol_now = l1_violation(it.ce, it.ci)
    # slacks first only on the inequalities that are violated or nearly so
    near = it.ci < 1.0 if it.ci.size else None
    for _ in range(ELASTIC_ROUNDS):
        relaxed = _elastic_qp(H.convex, it.g, it.ce, it.Je, it.ci, it.Ji, lo, hi, rho_el, near, it.zero_rows)
        sol = _qp_call(relaxed, qp_solver, opts)
        qp_time += sol.time
        if not sol.ok and near is not None and not near.all():
            near = None
            sol = _qp_call(_elastic_qp(H.convex, it.g, it.ce, it.Je, it.ci, it.Ji, lo, hi, rho_el,
                                       zero_rows=it.zero_rows), qp_solver,
                           opts)
            qp_time += sol.time
        if sol.x is None:
            break
        dd = sol.x[:it.g.size]
        lin = l1_violation(it.ce + it.Je @ dd, it.ci + it.Ji @ dd)
        if lin <= viol_now * (1.0 + 1e-9) or lin <= opts["feas_tol"] or rho_el >= ELASTIC_RHO_MAX:
            break
        rho_el *= 10.0
    return Subproblem(sol, qp_time, "elastic:" + sol.status, sol.backend, sol.iterations, True, rho_el,
                      H.clipped())


def _kkt_residuals(it: Iterate, nlp, y, z, zb) -> dict:
    """Scaled stationarity, feasibility and complementarity at x with the QP multipliers."""
    me, mi = it.ce.size, it.ci.size
    gradL = it.g + (it.Je.T @ y if me else 0.0) - (it.Ji.T @ z if mi else 0.0) + zb
    stat = float(np.max(np.abs(gradL), initial=0.0)) / max(1.0, float(np.max(np.abs(it.g), initial=0.0)))
    cv = max_violation(it.ce, it.ci, it.x, nlp.lb, nlp.ub)
    dist_lo = np.where(np.isfinite(nlp.lb), it.x - nlp.lb, 0.0)
    dist_hi = np.where(np.isfinite(nlp.ub), nlp.ub - it.x, 0.0)
    comp = max(float(np.max(np.abs(z * it.ci), initial=0.0)),
               float(np.max(np.maximum(-zb, 0) * np.abs(dist_lo), initial=0.0)),
               float(np.max(np.maximum(zb, 0) * np.abs(dist_hi), initial=0.0)))
    active = int(np.sum(z > 1e-10) + np.sum(np.abs(zb) > 1e-10))
    return {"stationarity": stat, "feasibility": cv, "complementarity": comp, "active": active}


def _merit_slope(it: Iterate, d, B, mu, elastic: bool) -> float:
    """Directional derivative D of the L1 merit along d (a descent substitute if not negative)."""
    viol = l1_violation(it.ce, it.ci, mu)
    if elastic:
        D = float(it.g @ d) + l1_violation(it.ce + it.Je @ d, it.ci + it.Ji @ d, mu) - viol
    else:
        D = float(it.g @ d) - viol
    return D if D < 0 else -float(d @ B @ d) - 1e-12


@dataclass
class LineSearch:
    """Outcome of the merit line search along the QP step."""
    accepted: Iterate | None
    evals: int = 0
    soc: bool = False
    soc_rounds: int = 0
    qp_time: float = 0.0


def _line_search(nlp, it: Iterate, d, D, H, mu, lo, hi, qp_solver, opts, maxfev, elastic) -> LineSearch:
    """Armijo backtracking on the L1 merit with safeguarded quadratic interpolation, and a
    second-order correction when the full step is rejected (Appendix A.1)."""
    phi0 = merit(it.f, it.ce, it.ci, mu)
    me, mi = it.ce.size, it.ci.size
    d_norm = float(np.max(np.abs(d), initial=0.0))
    ls = LineSearch(None)
    alpha = 1.0
    while nlp.nfev < maxfev:
        trial = _evaluate(nlp, np.clip(it.x + alpha * d, nlp.lb, nlp.ub))
        ls.evals += 1
        phit = merit(trial.f, trial.ce, trial.ci, mu) if np.isfinite(trial.f) else np.inf
        if np.isfinite(phit) and phit <= phi0 + opts["armijo"] * alpha * D:
            ls.accepted = trial
            return ls
        if alpha == 1.0 and opts["soc"] and (me or mi) and np.isfinite(phit) and not elastic:
            if _second_order_correction(nlp, it, d, trial, H, mu, phi0 + opts["armijo"] * D, lo, hi,
                                        qp_solver, opts, ls):
                return ls
        if np.isfinite(phit):
            denom = 2.0 * (phit - phi0 - alpha * D)
            a_new = -D * alpha * alpha / denom if denom > 0 else 0.5 * alpha
            alpha = min(max(a_new, 0.1 * alpha), 0.5 * alpha)
        else:
            alpha *= 0.1
        if alpha * d_norm < TINY_STEP * (1.0 + float(np.max(np.abs(it.x)))):
            break
    return ls


def _second_order_correction(nlp, it: Iterate, d, trial: Iterate, H, mu, phi_max, lo, hi, qp_solver, opts,
                             ls: LineSearch) -> bool:
    """Second-order corrections of a rejected full step d (Appendix A.1; as IPOPT's, repeated):
    the QP at x_k with the constraints shifted by what the linearization missed at the last
    trial x_k + d_c, c(x_k + d_c) - J d_c, gives the next d_c.  Each round removes about one
    more order of the constraints' curvature, which a single round leaves at the size of the
    step when the constraints curve strongly along it (long shooting intervals).  Up to
    SOC_ROUNDS rounds, while the violation falls by SOC_CONTRACTION per round; the first
    corrected point with merit <= ``phi_max`` is taken (``ls.accepted``; True)."""
    me, mi = it.ce.size, it.ci.size
    dc = d
    viol = l1_violation(trial.ce, trial.ci)
    if H.kind == "augmented":           # a failed correction costs no backend fallbacks
        opts = {**opts, "qp_fallback": False}
    for _ in range(SOC_ROUNDS):
        qs = _qp(H, it.g, trial.ce - (it.Je @ dc if me else 0.0), it.Je,
                 trial.ci - (it.Ji @ dc if mi else 0.0), it.Ji, lo, hi, it.zero_rows)
        ssol = _qp_call(qs, qp_solver, opts, dc)
        ls.qp_time += ssol.time
        if not ssol.ok:
            return False
        dc = ssol.x[:it.x.size]
        trial = _evaluate(nlp, np.clip(it.x + dc, nlp.lb, nlp.ub))
        ls.evals += 1
        ls.soc_rounds += 1
        if not np.isfinite(trial.f):
            return False
        if merit(trial.f, trial.ce, trial.ci, mu) <= phi_max:
            ls.accepted, ls.soc = trial, True
            return True
        viol_new = l1_violation(trial.ce, trial.ci)
        if viol_new > SOC_CONTRACTION * viol:
            return False
        viol = viol_new
    return False


def _quasi_newton_update(hess, it: Iterate, new: Iterate, y, z, seeder=None) -> float:
    """Update ``hess`` with the step and the Lagrangian gradient difference (same multipliers);
    a partitioned approximation takes each element's own difference, or, with a ``seeder``
    (a :class:`FiniteDifferenceHessian`), its finite-difference element Hessians at new.x."""
    if hasattr(hess, "compute"):
        hess.compute(new.x, new.elements, y, z)
        return 1.0
    if seeder is not None:
        hess.seed(new.elements, seeder.element_hessians(new.x, new.elements, y, z))
        return 1.0
    if hasattr(hess, "update_elements"):
        return hess.update_elements(new.x - it.x, it.elements, new.elements, y, z)
    me, mi = it.ce.size, it.ci.size
    lag = lambda p: p.g + (p.Je.T @ y if me else 0.0) - (p.Ji.T @ z if mi else 0.0)
    return hess.update(new.x - it.x, lag(new) - lag(it))


def _call_back(callback, cb_intermediate: bool, it: Iterate, rec: dict) -> int | None:
    """scipy's callback conventions: a return of True stops (status 6), so does
    ``StopIteration`` (status 7).  ``intermediate_result`` carries x, fun and the iteration's
    record (nit, stationarity, cv, step, d_norm)."""
    try:
        if cb_intermediate:
            info = OptimizeResult(
                x=it.x.copy(),
                fun=it.f,
                nit=rec["iter"] + 1,
                stationarity=rec["stationarity"],
                cv=rec["cv"],
                step=rec["step"],
                d_norm=rec["d_norm"],
            )
            stop = callback(intermediate_result=info)
        else:
            stop = callback(it.x.copy())
    except StopIteration:
        return 7
    return 6 if stop is True else None


def _multipliers(nlp, y, z, zb) -> dict:
    """Multipliers in the documented sign convention, also split per constraint."""
    lam_eq, lam_in = -y, z
    mult = {"eq": lam_eq, "ineq": lam_in, "lower": np.maximum(-zb, 0.0), "upper": np.maximum(zb, 0.0)}
    per_con, ie, ii = [], 0, 0
    for c in nlp.cons:
        if c.kind == "eq":
            per_con.append(lam_eq[ie:ie + c.m]); ie += c.m
        else:
            per_con.append(lam_in[ii:ii + c.m]); ii += c.m
    mult["constraints"] = per_con
    return mult


def _elements_of(hess, opts, nlp):
    """The element callable the Hessian approximation needs (None for the others); the
    finite-difference Hessian without ``elements`` takes the whole NLP as one element."""
    if hasattr(hess, "compute"):
        if opts["elements"] is not None:
            return opts["elements"]

        def whole(x):
            f, ce, ci = nlp.f(x), nlp.c_eq(x), nlp.c_ineq(x)
            g, Je, Ji = nlp.derivatives(x, f, ce, ci)
            return [Element(np.arange(nlp.n), g, np.arange(ce.size), Je, np.arange(ci.size), Ji)]
        return whole
    if hasattr(hess, "update_elements"):
        if not callable(opts["elements"]):
            raise ValueError(f"options: hessian '{opts['hessian']}' needs 'elements' (x -> list of Element)")
        return opts["elements"]
    return None


def _start(nlp, x, elements=None) -> Iterate:
    it = _evaluate(nlp, x)
    if not np.isfinite(it.f):
        raise ValueError("fun: non-finite value at x0")
    it.with_derivatives(nlp, elements)
    finite = lambda J: np.all(np.isfinite(J.data if sp.issparse(J) else J))
    if not (np.all(np.isfinite(it.g)) and finite(it.Je) and finite(it.Ji)):
        raise ValueError("jac: non-finite derivatives at x0")
    return it


def minimize(fun, x0, jac=None, bounds=None, constraints=(), qp_solver: str = "osqp",
             options: dict | None = None, callback=None, *, args=()) -> OptimizeResult:
    """Minimize ``fun`` subject to constraints and bounds by SQP.

    A drop-in for ``scipy.optimize.minimize(fun, x0, method="SLSQP", jac=...,
    bounds=..., constraints=...)``: same conventions for constraints (dicts,
    ``ineq`` meaning ``fun(x) >= 0``) and bounds.  ``qp_solver`` names any
    backend of ``qpsolvers.available_solvers``.  ``options``: see ``DEFAULTS``.
    ``callback(xk)`` or ``callback(intermediate_result=OptimizeResult)`` is called after every
    accepted step; returning True stops (status 6), raising ``StopIteration`` stops (status 7).

    Returns an ``OptimizeResult`` with ``x, fun, jac, success, status, message,
    nit, nfev, njev, maxcv, kkt, multipliers, history, hess, quasi_newton`` (the
    approximation itself, to start another solve from with ``hessian_init``) where the
    multipliers satisfy grad f = J_E' l_eq + J_I' l_ineq + l_lower - l_upper,
    l_ineq, l_lower, l_upper >= 0.
    """
    opts = dict(DEFAULTS)
    unknown = set(options or {}) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"options: unknown option(s) {sorted(unknown)} (known: {', '.join(DEFAULTS)})")
    opts.update(options or {})
    if opts["convexify"] not in ("augmented", "eigen"):
        raise ValueError(f"options: convexify must be 'augmented' or 'eigen', got {opts['convexify']!r}")
    spec(qp_solver)   # raises ValueError for an unavailable backend
    nlp, x = build_nlp(fun, x0, jac, bounds, constraints, args, opts)
    n = nlp.n
    maxfev = opts["maxfev"] or 200 * (n + 1) + 1000
    t_start = time.perf_counter()
    hess = make_hessian(opts["hessian"], n, opts["blocks"], opts["damping"], opts["hessian_init"])
    elements = _elements_of(hess, opts, nlp)
    it = _start(nlp, x, elements)
    me, mi = it.ce.size, it.ci.size
    if hasattr(hess, "compute"):
        hess.lb, hess.ub, hess.elements = nlp.lb, nlp.ub, elements
        hess.compute(it.x, it.elements, np.zeros(me), np.zeros(mi))
    seeder = fd_seeder = None             # the seed's finite differences (and colouring), kept for re-seeds
    if opts["hessian_seed"] is not None:
        if opts["hessian_seed"] != "fd" or not hasattr(hess, "seed"):
            raise ValueError("options: hessian_seed 'fd' is for the partitioned hessians")
        fd_seeder = FiniteDifferenceHessian(n, elements, nlp.lb, nlp.ub)
        if hess.variables is None:        # not continued from an earlier approximation
            seeder = fd_seeder
    monitor = _stall_monitor(opts)

    rho_el = opts["elastic_penalty"] or 100.0 * max(1.0, float(np.max(np.abs(it.g), initial=0.0)))
    mu = None
    history: list[IterationRecord] = []
    d_prev = None
    status = 1
    y = np.zeros(me); z = np.zeros(mi); zb = np.zeros(n)
    kkt = {"stationarity": np.inf, "feasibility": np.inf, "complementarity": np.inf}
    just_reset = False
    precision_limit = False
    cb_intermediate = callback is not None and _wants_intermediate(callback)
    if opts["disp"]:
        print(HEADER)

    def record(rec):
        history.append(IterationRecord(**rec))
        if opts["disp"]:
            print(format_record(history[-1]))

    last_qp = None          # the multipliers (z, zb) of the last QP: its active set
    for k in range(opts["maxiter"] + 1):
        lo, hi = nlp.lb - it.x, nlp.ub - it.x
        active = _active_sets(*(last_qp or (None, None)), it.ci, lo, hi)
        H = _qp_hessian(hess, it, active, lo, hi, opts["convexify"])
        sub = _subproblem(H, it, lo, hi, qp_solver, opts, d_prev, rho_el)
        rho_el, H = sub.rho_el, sub.hessian
        if sub.elastic and sub.sol.x is None:
            status = 5
            break
        d, y, z, zb = _split(sub.sol, n, me, mi)
        last_qp = (z, zb)
        qp_res = max((v for key, v in (sub.sol.residuals or {}).items() if key.endswith("_scaled")),
                     default=float("nan"))
        kkt = _kkt_residuals(it, nlp, y, z, zb)
        cv = kkt["feasibility"]
        d_norm = float(np.max(np.abs(d), initial=0.0))
        x_size = 1.0 + float(np.max(np.abs(it.x)))
        converged = (kkt["stationarity"] <= opts["tol"] and cv <= opts["feas_tol"]
                     and kkt["complementarity"] <= opts["comp_tol"] and not sub.elastic)
        tiny_step = d_norm <= TINY_STEP * x_size and cv <= opts["feas_tol"]
        # a vanishing step is an optimum only where the QP's multipliers say so (a stiff QP
        # Hessian also shrinks the step); otherwise it is a stall
        stalled = tiny_step and kkt["stationarity"] > PRECISION_STAT_FACTOR * opts["tol"]
        mu = update_penalty(mu, np.concatenate([y, z]))
        if sub.elastic:
            # the L1 merit must be the elastic QP's own penalty function for its step to descend
            mu = np.maximum(mu, sub.rho_el)
        phi0 = merit(it.f, it.ce, it.ci, mu)
        rec = dict(iter=k, f=it.f, cv=cv, stationarity=kkt["stationarity"], feasibility=cv,
                   complementarity=kkt["complementarity"],
                   kkt=max(kkt["stationarity"], cv, kkt["complementarity"]), merit=phi0,
                   penalty=float(np.max(mu, initial=0.0)), step=0.0, d_norm=d_norm,
                   active=kkt["active"], damping=1.0, qp_status=sub.status, qp_backend=sub.backend,
                   qp_time=sub.time, qp_iterations=sub.iterations, qp_residual=qp_res, ls_evals=0, soc=False,
                   soc_rounds=0,
                   elastic=sub.elastic, nfev=nlp.nfev, hessian=hess.name,
                   convexification=H.kind, rho_augmented=H.rho)
        stop = None
        if stalled and not converged:
            stop = 8
        elif converged or tiny_step:
            stop = 0
        elif k == opts["maxiter"]:
            stop = 1
        elif sub.elastic and d_norm <= ELASTIC_STALL * x_size and cv > opts["feas_tol"]:
            stop = 4
        if stop is not None:
            status = stop
            record(rec)
            break
        D = _merit_slope(it, d, H.P, mu, sub.elastic)
        ls = _line_search(nlp, it, d, D, H, mu, lo, hi, qp_solver, opts, maxfev, sub.elastic)
        rec["qp_time"] += ls.qp_time
        rec["ls_evals"] = ls.evals
        rec["soc_rounds"] = ls.soc_rounds
        if ls.accepted is None:
            if (abs(D) <= PRECISION_DECREASE * (1.0 + abs(phi0)) and cv <= opts["feas_tol"]
                    and kkt["stationarity"] <= PRECISION_STAT_FACTOR * opts["tol"]):
                # the predicted decrease is below the working precision of f (and of
                # finite-difference gradients) and the KKT residuals are within 100 tol:
                # x is optimal to the precision available
                status, precision_limit = 0, True
            elif nlp.nfev >= maxfev:
                status = 2
            elif not just_reset:
                hess.reset()
                just_reset = True
                history.append(IterationRecord(**rec))
                continue
            else:
                status = 3
            history.append(IterationRecord(**rec))
            break
        just_reset = False
        new = ls.accepted.with_derivatives(nlp, elements)
        reseed = monitor is not None and monitor.stalled(kkt["stationarity"],
                                                         cv <= RESEED_FEASIBLE * opts["feas_tol"])
        if reseed:
            seeder = fd_seeder
        theta = _quasi_newton_update(hess, it, new, y, z, seeder)
        seeder = None
        rec.update(step=float(np.max(np.abs(new.x - it.x)) / d_norm) if d_norm > 0 else 0.0,
                   damping=theta, soc=ls.soc, reseeded=reseed)
        record(rec)
        it = new
        d_prev = d
        if callback is not None:
            stop = _call_back(callback, cb_intermediate, it, rec)
            if stop is not None:
                status = stop
                break
        if nlp.nfev >= maxfev:
            status = 2
            break
    res = _result(it, nlp, status, precision_limit, y, z, zb, kkt, history, hess.matrix(), qp_solver, t_start,
                  opts)
    res.quasi_newton = hess
    return res


def _result(it: Iterate, nlp, status, precision_limit, y, z, zb, kkt, history, B, qp_solver, t_start,
            opts) -> OptimizeResult:
    """The ``OptimizeResult`` at the last iterate."""
    cv = max_violation(it.ce, it.ci, it.x, nlp.lb, nlp.ub)
    nit = sum(1 for r in history if r.step > 0)
    message = STATUS[status]
    if precision_limit:
        message = STATUS[0].replace("(KKT conditions satisfied)",
                                    "(no further decrease possible at working precision)")
    res = OptimizeResult(
        x=it.x, fun=it.f, jac=it.g, success=status == 0, status=status, message=message,
        nit=nit, nfev=nlp.nfev, njev=nlp.njev, maxcv=cv,
        kkt={"stationarity": kkt["stationarity"], "feasibility": cv,
             "complementarity": kkt["complementarity"]},
        multipliers=_multipliers(nlp, y, z, zb), history=[r.to_dict() for r in history], hess=B,
        qp_solver=qp_solver, wall_time=time.perf_counter() - t_start)
    if opts["disp"]:
        print(f"{res.message}: f = {it.f:.10g}, max violation {cv:.2e}, {nit} iterations, "
              f"{nlp.nfev} function evaluations")
    return res
