"""The merit line search of the SQP (Appendix A.1): Armijo backtracking on the exact L1 merit
with safeguarded quadratic interpolation, and repeated second-order corrections of a rejected
full step."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .iterate import Iterate, evaluate
from .merit import l1_violation, merit
from .subproblem import QPCall, QPHessian, qp_problem, solver_for

#: a step whose ||d||_inf is below this, relative to 1 + ||x||_inf, is no step at all
TINY_STEP = 1e-14
#: second-order corrections of a rejected full step at most (IPOPT's max_soc), each to cut
#: the constraint violation of the trial point by this factor at least (IPOPT's kappa_soc)
SOC_ROUNDS = 4
SOC_CONTRACTION = 0.99


@dataclass
class SearchContext:
    """What one iteration's line search works with: the NLP, the point ``it``, the merit
    weights ``mu``, the step box (``lo``, ``hi``: the bounds less x), the QP Hessian ``H`` and
    how its QPs are solved (``qp``), the Armijo constant, whether corrections are tried
    (``soc``) and the evaluation budget ``maxfev``."""
    nlp: object
    it: Iterate
    mu: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    H: QPHessian
    qp: QPCall
    armijo: float
    soc: bool
    maxfev: int


@dataclass
class LineSearch:
    """Outcome of the merit line search along the QP step."""
    accepted: Iterate | None
    evals: int = 0
    soc: bool = False
    soc_rounds: int = 0
    qp_time: float = 0.0


def merit_slope(it: Iterate, d, B, mu, elastic: bool) -> float:
    """Directional derivative D of the L1 merit along d (a descent substitute if not negative)."""
    viol = l1_violation(it.ce, it.ci, mu)
    if elastic:
        D = float(it.g @ d) + l1_violation(it.ce + it.Je @ d, it.ci + it.Ji @ d, mu) - viol
    else:
        D = float(it.g @ d) - viol
    return D if D < 0 else -float(d @ B @ d) - 1e-12


def line_search(ctx: SearchContext, d, D, elastic: bool) -> LineSearch:
    """Armijo backtracking on the L1 merit with safeguarded quadratic interpolation, and a
    second-order correction when the full step is rejected (Appendix A.1)."""
    nlp, it, mu = ctx.nlp, ctx.it, ctx.mu
    phi0 = merit(it.f, it.ce, it.ci, mu)
    constrained = bool(it.ce.size or it.ci.size)
    d_norm = float(np.max(np.abs(d), initial=0.0))
    ls = LineSearch(None)
    alpha = 1.0
    while nlp.nfev < ctx.maxfev:
        trial = evaluate(nlp, np.clip(it.x + alpha * d, nlp.lb, nlp.ub))
        ls.evals += 1
        phit = merit(trial.f, trial.ce, trial.ci, mu) if np.isfinite(trial.f) else np.inf
        if np.isfinite(phit) and phit <= phi0 + ctx.armijo * alpha * D:
            ls.accepted = trial
            return ls
        if alpha == 1.0 and ctx.soc and constrained and np.isfinite(phit) and not elastic:
            if second_order_correction(ctx, d, trial, phi0 + ctx.armijo * D, ls):
                return ls
        alpha = next_alpha(alpha, phit, phi0, D)
        if alpha * d_norm < TINY_STEP * (1.0 + float(np.max(np.abs(it.x)))):
            break
    return ls


def next_alpha(alpha: float, phit: float, phi0: float, D: float) -> float:
    """The next trial step: the minimizer of the quadratic through phi0, D and phi(alpha),
    kept within [0.1, 0.5] alpha; a tenth of alpha after a non-finite merit."""
    if not np.isfinite(phit):
        return 0.1 * alpha
    denom = 2.0 * (phit - phi0 - alpha * D)
    a_new = -D * alpha * alpha / denom if denom > 0 else 0.5 * alpha
    return min(max(a_new, 0.1 * alpha), 0.5 * alpha)


def second_order_correction(ctx: SearchContext, d, trial: Iterate, phi_max: float, ls: LineSearch) -> bool:
    """Second-order corrections of a rejected full step d (Appendix A.1; as IPOPT's, repeated):
    the QP at x_k with the constraints shifted by what the linearization missed at the last
    trial x_k + d_c, c(x_k + d_c) - J d_c, gives the next d_c.  Each round removes about one
    more order of the constraints' curvature, which a single round leaves at the size of the
    step when the constraints curve strongly along it (long shooting intervals).  Up to
    SOC_ROUNDS rounds, while the violation falls by SOC_CONTRACTION per round; the first
    corrected point with merit <= ``phi_max`` is taken (``ls.accepted``; True)."""
    nlp, it, H = ctx.nlp, ctx.it, ctx.H
    me, mi = it.ce.size, it.ci.size
    dc = d
    viol = l1_violation(trial.ce, trial.ci)
    # a failed correction with the augmented Hessian costs no backend fallbacks
    solve = solver_for(H, ctx.qp)
    for _ in range(SOC_ROUNDS):
        qs = qp_problem(H, it.g, trial.ce - (it.Je @ dc if me else 0.0), it.Je,
                        trial.ci - (it.Ji @ dc if mi else 0.0), it.Ji, ctx.lo, ctx.hi, it.zero_rows)
        ssol = solve(qs, dc)
        ls.qp_time += ssol.time
        if not ssol.ok:
            return False
        dc = ssol.x[:it.x.size]
        trial = evaluate(nlp, np.clip(it.x + dc, nlp.lb, nlp.ub))
        ls.evals += 1
        ls.soc_rounds += 1
        if not np.isfinite(trial.f):
            return False
        if merit(trial.f, trial.ce, trial.ci, ctx.mu) <= phi_max:
            ls.accepted, ls.soc = trial, True
            return True
        viol_new = l1_violation(trial.ce, trial.ci)
        if viol_new > SOC_CONTRACTION * viol:
            return False
        viol = viol_new
    return False
