"""A primal-dual interior-point method for the collocation NLP: exact Hessian, filter line search.

The method of Waechter & Biegler (2006, "On the implementation of an interior-point filter
line-search algorithm for large-scale nonlinear programming", Math. Program. 106), on the NLP of
:class:`~.transcription.LGTranscription` with our own derivatives:

* the inequality rows c_in(z) >= 0 get slacks s >= 0 (c_in(z) - s = 0), so the variables are
  w = (z, s) with bounds L <= w <= U and the constraints c(w) = 0;
* the barrier problem min f(z) - mu sum ln(w - L) - mu sum ln(U - w) s.t. c(w) = 0 is solved
  approximately for a decreasing sequence of mu (the monotone Fiacco-McCormick rule);
* each step is the Newton step of its primal-dual equations, a sparse symmetric system with
  the Hessian of the Lagrangian (:func:`.derivatives.hessian_parts`: exact blocks from second
  differences, and the terminal functions' curvature, :func:`.derivatives.terminal_hessian_block`),
  solved by LU (a free final time's dense column through a border, :mod:`.kkt_lu`);
* where the Hessian is not positive definite on the constraints' null space, delta_w I is
  added until the matrix has the inertia of a minimum, counted by the signs of an LDL' of the
  Schur complement H + delta_w I + A'A / eps (the constraint block eliminated first,
  :func:`.kkt_lu.negative_eigenvalues_eliminated`; ``inertia="lu"``: from the pivots of a
  symmetric LU, and where that LU pivots off the diagonal, until the step has positive
  curvature, the test of Chiang & Zavala 2016, "An inertia-free filter line-search algorithm
  for large-scale nonlinear programming", Comput. Optim. Appl. 64); delta_w follows Waechter &
  Biegler's rule;
* the step length comes from the fraction-to-the-boundary rule and a backtracking line search
  whose trial points a filter of (violation, barrier objective) pairs judges, with one
  second-order correction at the full step.

Why an interior-point method beside the SCP (:mod:`.scp_sparse`): on problems whose control
enters linearly (singular and bang-bang arcs), the SCP's block-wise convexified Hessian gives
the control a curvature the problem does not have, and its single trust radius holds every
column to the step the most curved one allows; on Goddard's rocket it needed 643 iterations
where IPOPT needs 22 (docs/ocp.md).  The exact Hessian, corrected only where the reduced
Hessian is indefinite, does not have that problem.

When the line search finds no acceptable step (the step length falls below Waechter &
Biegler's alpha_min, Eq. 23), IPOPT's soft restoration phase tries first
(:meth:`InteriorPoint.soft_step`): the primal-dual step at its fraction-to-the-boundary length,
taken while it lowers the barrier problem's primal-dual system error, for at most SOFT_MAX
steps in a row, until the filter accepts a point again.  When that fails too (or no Hessian
correction gives a step), the feasibility
restoration phase of their Sec. 3.3 takes over (:class:`Restoration`): the same interior point
on min rho |p + n|_1 + zeta/2 |D_R (w - w_R)|^2 s.t. c(w) - p + n = 0, p, n >= 0, from the
point where the line search failed, until a point is acceptable to the (augmented) filter of
the original problem with its violation reduced by the factor KAPPA_RESTO (and, where the
phase is entered at a barrier parameter mu as small as a warm start's, |c|_inf at most
KAPPA_EPS mu: :meth:`Restoration.returns`); the original iterations then resume there.  The
phase starts on its own central path (:meth:`Restoration.central_start`).  When the
restoration phase converges to a point that is not acceptable (a local minimizer of the
violation: Status.INFEASIBLE) or itself finds no step (Status.NO_STEP), the method ends and
the caller may fall back to the SCP (:func:`sqpglide.collocation.solve.solve_collocation`
does).

Convergence is declared by the same certificate as the SCP's: the KKT residuals of the NLP at
the current point with the method's multipliers (bound multipliers included) below ``kkt_tol``
and the violation below ``feas_tol``.

Multipliers: the method's own are those of f + y'c(w) - zl'(w - L) - zu'(U - w); the result
carries them in :func:`sqpglide.minimize`'s convention (:func:`.scp_core.documented`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from scipy.optimize import OptimizeResult

from ..errors import MESSAGES, Status
from .derivatives import block_matrix, hessian_parts, sparse_jacobian, terminal_hessian_block
from .kkt_lu import ELIM_EPS, factorization, negative_eigenvalues, negative_eigenvalues_eliminated
from .scp_core import (F_ARMIJO, FILTER_GAMMA_F, FILTER_GAMMA_THETA, SWITCH_F, SWITCH_THETA, THETA_MAX_FACTOR,
                       Filter, bound_arrays, documented, improves, internal, violation)
from ..settings import Settings, with_table, count, flag, one_of, option, positive

#: the fraction-to-the-boundary parameter is max(TAU_MIN, 1 - mu)
TAU_MIN = 0.99
#: the barrier problem counts as solved when its error is below KAPPA_EPS mu; mu then becomes
#: max(tol / 10, min(KAPPA_MU mu, mu^THETA_MU))
KAPPA_EPS, KAPPA_MU, THETA_MU = 10.0, 0.2, 1.5
#: below this violation (times max(1, theta_0)) the Armijo condition decides an f-type step (the
#: filter, its envelope, switching condition and Armijo share are the SCP's: scp_core.Filter)
THETA_MIN_FACTOR = 1e-4
#: the smallest step length tried is GAMMA_ALPHA times Waechter & Biegler's estimate of Eq. 23
#: (:meth:`InteriorPoint.smallest_step`), and never below ALPHA_MIN
GAMMA_ALPHA, ALPHA_MIN = 0.05, 1e-10
#: the restoration phase (Waechter & Biegler, Sec. 3.3): the penalty on p + n, the violation
#: reduction that ends it, the bound multipliers above which the original ones restart at one
RHO_RESTO, KAPPA_RESTO, BOUND_MULT_RESET = 1000.0, 0.9, 1000.0
#: the soft restoration phase (IPOPT's ``soft_resto_pderror_reduction_factor`` and
#: ``max_soft_resto_iters``): a failed line search first tries the fraction-to-the-boundary step,
#: accepted when it lowers the primal-dual system error by this factor, for so many iterations
SOFT_REDUCTION, SOFT_MAX = 1.0 - 1e-4, 10
#: the Hessian correction delta_w: the first try, the factors up (first time / after) and
#: down, the largest (Waechter & Biegler, Algorithm IC)
DELTA_FIRST, DELTA_UP_FIRST, DELTA_UP, DELTA_DOWN, DELTA_MAX = 1e-4, 100.0, 8.0, 1.0 / 3.0, 1e20
#: the shift of the constraint block in the LU that counts the inertia
INERTIA_EPS = 1e-10
#: the smallest delta_w tried after a corrected step
DELTA_MIN = 1e-20
#: the curvature a step must have (d'(W + Sigma + delta I) d >= CURVATURE_MIN d'd)
CURVATURE_MIN = 1e-10
#: the regularization of the constraint block when the matrix is singular (times mu^(1/4))
DELTA_C = 1e-8
#: the initial slack from a bound: min(BOUND_PUSH max(1, |L|), BOUND_FRAC (U - L))
BOUND_PUSH, BOUND_FRAC = 1e-2, 1e-2
#: a warm start (the multipliers of a solve on the previous mesh) begins at this mu, the
#: variables pushed this far inside their bounds, the bound multipliers on the central path
WARM_MU, WARM_PUSH = 1e-8, 1e-8
#: least-squares first multipliers larger than this are replaced by zero
Y_INIT_MAX = 1e3
#: the scaling cap of the optimality error (IPOPT's s_max)
S_MAX = 100.0
#: the bound multipliers are kept within [mu / (KAPPA_SIGMA d), KAPPA_SIGMA mu / d]
KAPPA_SIGMA = 1e10
#: the ways of counting the primal-dual matrix' inertia (:meth:`InteriorPoint.factor`)
INERTIA_COUNTS = ("elimination", "lu")
IPM_MESSAGES = {**MESSAGES, Status.SUCCESS: "Interior point converged",
                Status.NO_STEP: "Line search found no acceptable step, in the restoration phase too",
                Status.INFEASIBLE: "Restoration phase converged to a point of nonzero violation "
                                   "(locally infeasible)"}


@with_table
@dataclass(frozen=True)
class IPMOptions(Settings):
    """The settings of :func:`ipm`, each declared once with its meaning (unknown names refused)."""
    LABEL: ClassVar[str] = "ipm options"
    mu_init: float = option(0.1, "the first barrier parameter of a cold start", check=positive())
    tol: float = option(1e-9, "the barrier error at which mu reaches its last value (tol / 10)",
                        check=positive())
    maxiter: int = option(300, "Newton steps at most", check=count(1))
    kkt_tol: float = option(1e-6, "KKT residual of the certificate that ends the run", check=positive())
    feas_tol: float = option(1e-7, "violation of the certificate that ends the run", check=positive())
    inertia: str = option("elimination", "how the inertia of the primal-dual matrix is counted: "
                          "'elimination' (an LDL' of H + A'A / eps, kkt_lu.negative_eigenvalues_eliminated) "
                          "or 'lu' (a symmetric LU, unknown where it pivots off the diagonal)",
                          check=one_of(INERTIA_COUNTS))
    restoration: bool = option(True, "a failed line search enters the feasibility restoration phase "
                               "(False: the run ends with NO_STEP there)", check=flag())


def pushed_inside(w, lo, hi, push: float = BOUND_PUSH):
    """w moved at least min(push max(1, |bound|), BOUND_FRAC (hi - lo)) inside each finite
    bound (Waechter & Biegler, Sec. 3.6)."""
    w = np.asarray(w, dtype=float).copy()
    width = np.where(np.isfinite(lo) & np.isfinite(hi), hi - lo, np.inf)
    frac = min(push, BOUND_FRAC)
    pl = np.minimum(push * np.maximum(1.0, np.abs(np.where(np.isfinite(lo), lo, 0.0))), frac * width)
    pu = np.minimum(push * np.maximum(1.0, np.abs(np.where(np.isfinite(hi), hi, 0.0))), frac * width)
    w = np.where(np.isfinite(lo), np.maximum(w, lo + pl), w)
    return np.where(np.isfinite(hi), np.minimum(w, hi - pu), w)


def fraction_to_boundary(v, dv, tau) -> float:
    """The largest alpha in (0, 1] with v + alpha dv >= (1 - tau) v, for v > 0."""
    neg = dv < 0
    if not neg.any():
        return 1.0
    return float(min(1.0, np.min(-tau * v[neg] / dv[neg])))


class InteriorPoint:
    """The state of one :func:`ipm` run: the primal w = (z, s), the multipliers (y, zl, zu), the
    barrier parameter, the filter, the Hessian correction, the history."""

    def __init__(self, tr, z0, opts: IPMOptions, callback=None, warm: dict | None = None):
        self.tr, self.o, self.callback = tr, opts, callback
        lb, ub = bound_arrays(tr)
        self.warm_started = warm is not None and warm.get("multipliers") is not None
        push = WARM_PUSH if self.warm_started else BOUND_PUSH
        self.n, self.me, self.mi = lb.size, tr.layout.m_eq, tr.layout.m_ineq
        self.L = np.r_[lb, np.zeros(self.mi)]
        self.U = np.r_[ub, np.full(self.mi, np.inf)]
        self.fl, self.fu = np.isfinite(self.L), np.isfinite(self.U)
        # lower = upper: a parameter, not a variable (IPOPT's fixed_variable_treatment
        # "make_parameter"): no barrier term, no step (:meth:`fixed_out`)
        self.fixed = self.fl & self.fu & (self.L == self.U)
        self.fl, self.fu = self.fl & ~self.fixed, self.fu & ~self.fixed
        self.free = (~self.fixed).astype(float)
        z = pushed_inside(np.clip(np.asarray(z0, dtype=float), lb, ub), lb, ub, push)
        e = tr.evaluate(z)
        s = pushed_inside(np.maximum(e["cin"], 0.0), self.L[self.n:], self.U[self.n:], push)
        self.w = np.r_[z, s]
        self.mu = float(WARM_MU if self.warm_started else opts.mu_init)
        self.y = np.zeros(self.me + self.mi)
        self.zl = np.where(self.fl, 1.0, 0.0)
        self.zu = np.where(self.fu, 1.0, 0.0)
        self.start_record(time.perf_counter())
        self.evaluate_point(e)
        if self.warm_started:
            nu, lam = internal(warm["multipliers"])
            self.y = np.r_[nu, -lam]
            self.zl, self.zu = self.central_bound_multipliers()
        else:
            self.y = self.least_squares_multipliers()
        self.filter = Filter(self.theta)

    def start_record(self, t_start: float) -> None:
        """No Hessian correction or factorization yet, an empty history and counts, MAXITER."""
        self.delta_last, self.kkt_solve, self.soft = 0.0, None, 0
        self.history, self.status, self.nit, self.kkt = [], Status.MAXITER, 0, None
        self.nfev = self.njev = 0
        self.t_start = t_start

    # --- evaluations -------------------------------------------------------------------------
    def gaps(self, fill: float = 1.0):
        """(w - L, U - w) where the bounds are finite, ``fill`` where they are not."""
        dl = np.where(self.fl, self.w - np.where(self.fl, self.L, 0.0), fill)
        du = np.where(self.fu, np.where(self.fu, self.U, 0.0) - self.w, fill)
        return dl, du

    def constraints(self, w, e) -> np.ndarray:
        return np.r_[e["ceq"], e["cin"] - w[self.n:]]

    def objective(self, w, e) -> float:
        """The objective the barrier problem minimizes: the NLP's f."""
        return float(e["f"])

    def barrier(self, w, e) -> float:
        """objective - mu sum ln(w - L) - mu sum ln(U - w) (inf outside the bounds)."""
        dl, du = w[self.fl] - self.L[self.fl], self.U[self.fu] - w[self.fu]
        if (dl <= 0).any() or (du <= 0).any():
            return np.inf
        return self.objective(w, e) - self.mu * float(np.sum(np.log(dl)) + np.sum(np.log(du)))

    def evaluate_point(self, e=None) -> None:
        """The evaluation, derivatives and Hessian parts at the current w."""
        z = self.w[:self.n]
        self.e = self.tr.evaluate(z) if e is None else e
        self.nfev += 1
        self.g, self.Je, self.Ji, self.info = sparse_jacobian(self.tr, z, base=self.e)
        self.njev += 1
        self.assemble()

    def evaluated_as(self, other: "InteriorPoint") -> None:
        """The evaluation and derivatives ``other`` holds at the same z (the restoration phase
        starts, and the outer iterations resume, where the other run is)."""
        self.e, self.g, self.Je, self.Ji, self.info = other.e, other.g, other.Je, other.Ji, other.info
        self.assemble()

    def assemble(self) -> None:
        """The Jacobian in w (the fixed variables' columns zeroed), c(w) and its violation from
        the current evaluation and derivatives."""
        self.A_full = self.jacobian()
        self.A = (self.A_full @ sp.diags(self.free)).tocsr() if self.fixed.any() else self.A_full
        self.c = self.constraints(self.w, self.e)
        self.theta = float(np.sum(np.abs(self.c)))

    def jacobian(self) -> sp.csr_matrix:
        """The constraints' Jacobian in w, the slacks' columns included."""
        return (sp.bmat([[self.Je, None], [self.Ji, -sp.identity(self.mi)]], format="csr") if self.mi
                else self.Je.tocsr())

    def central_bound_multipliers(self):
        """zl = mu / (w - L), zu = mu / (U - w): the bound multipliers of the central path at w."""
        dl, du = self.gaps()
        return np.where(self.fl, self.mu / dl, 0.0), np.where(self.fu, self.mu / du, 0.0)

    def least_squares_multipliers(self) -> np.ndarray:
        """The y that minimize the dual residual |grad f + A'y - zl + zu| at the start, or zero
        when they are larger than Y_INIT_MAX (Waechter & Biegler, Sec. 3.6): without them the
        first Hessian lacks the curvature of every Lagrange term carried by a quadrature
        state, and the first step is unbounded along it."""
        nw, m = self.w.size, self.y.size
        K = sp.bmat([[sp.identity(nw), self.A.T], [self.A, None]], format="csc")
        try:
            sol = factorization(K).solve(np.r_[-(self.grad_w() - self.zl + self.zu), np.zeros(m)])
        except RuntimeError:
            return np.zeros(m)
        y = sol[nw:]
        small = np.all(np.isfinite(y)) and float(np.max(np.abs(y), initial=0.0)) <= Y_INIT_MAX
        return y if small else np.zeros(m)

    def lagrangian_hessian(self) -> sp.csc_matrix:
        """The Hessian of the Lagrangian in w (zero in the slacks) at the current multipliers."""
        return self.fixed_out(self.constraint_hessian(self.y, objective=True))

    def constraint_hessian(self, y, objective: bool) -> sp.csc_matrix:
        """The Hessian in w of y'c(w), plus f's when ``objective`` (zero in the slacks)."""
        nu, lam = y[:self.me], -y[self.me:]
        blocks, extra = hessian_parts(self.tr, self.w[:self.n], nu, lam, self.info, objective=objective)
        extra = [*extra, terminal_hessian_block(self.tr, self.w[:self.n], nu, lam, self.info, base=self.e,
                                                objective=objective)]
        W = block_matrix(self.tr, blocks, 0.0, extra)
        return sp.block_diag([W, sp.csc_matrix((self.mi, self.mi))], format="csc") if self.mi else W

    def fixed_out(self, W):
        """W with the fixed variables' rows and columns replaced by the identity's: their step
        is zero (with the zero right-hand side of :meth:`barrier_gradient` there)."""
        if not self.fixed.any():
            return W
        F = sp.diags(self.free)
        return (F @ W @ F + sp.diags(self.fixed.astype(float))).tocsc()

    # --- the optimality error and the barrier rule --------------------------------------------
    def grad_w(self) -> np.ndarray:
        return np.r_[self.g, np.zeros(self.mi)]

    def dual_residual(self) -> np.ndarray:
        """grad f + A'y - zl + zu, zero at the fixed variables (their bound multipliers take it
        up, :meth:`fixed_multipliers`)."""
        return (self.grad_w() + self.A.T @ self.y - self.zl + self.zu) * self.free

    def fixed_multipliers(self):
        """The bound multipliers of the fixed variables: what stationarity leaves at them,
        grad f + A_full'y (positive: the lower bound's, negative: the upper's)."""
        r = np.zeros(self.w.size)
        if self.fixed.any():
            full = np.r_[self.g, np.zeros(self.mi)] + self.A_full.T @ self.y    # with their columns
            r[self.fixed] = full[self.fixed]
        return np.maximum(r, 0.0), np.maximum(-r, 0.0)

    def error(self, mu: float) -> float:
        """The scaled optimality error E_mu of the barrier problem (Waechter & Biegler, Eq. 5)."""
        m = self.y.size
        zsum = float(np.sum(np.abs(self.zl)) + np.sum(np.abs(self.zu)))
        nb = int(self.fl.sum() + self.fu.sum())
        s_d = max(S_MAX, (float(np.sum(np.abs(self.y))) + zsum) / max(1, m + nb)) / S_MAX
        s_c = max(S_MAX, zsum / max(1, nb)) / S_MAX
        dl, du = self.gaps(0.0)
        comp = max(float(np.max(np.abs(self.zl * dl - mu * self.fl), initial=0.0)),
                   float(np.max(np.abs(self.zu * du - mu * self.fu), initial=0.0)))
        return max(float(np.max(np.abs(self.dual_residual()), initial=0.0)) / s_d,
                   float(np.max(np.abs(self.c), initial=0.0)), comp / s_c)

    def system_error(self, mu: float) -> float:
        """The primal-dual system error of the barrier problem, IPOPT's: the 1-norms of the dual
        residual, of c and of the complementarity products' distance to mu, each divided by its
        number of entries (the soft restoration phase's measure, :meth:`soft_step`)."""
        dl, du = self.gaps(0.0)
        fl, fu = self.fl, self.fu
        comp = float(np.sum(np.abs(self.zl * dl - mu * fl)) + np.sum(np.abs(self.zu * du - mu * fu)))
        nb = int(self.fl.sum() + self.fu.sum())
        return (float(np.sum(np.abs(self.dual_residual()))) / max(1, self.w.size)
                + float(np.sum(np.abs(self.c))) / max(1, self.y.size) + comp / max(1, nb))

    def update_barrier(self) -> None:
        """Lower mu while the barrier problem is solved to KAPPA_EPS mu; a new mu starts a new
        filter."""
        floor = self.o.tol / 10.0
        while self.mu > floor and self.error(self.mu) <= KAPPA_EPS * self.mu:
            self.mu = max(floor, min(KAPPA_MU * self.mu, self.mu ** THETA_MU))
            self.filter.reset()

    # --- the certificate ----------------------------------------------------------------------
    def certificate(self) -> dict:
        """The NLP's KKT residuals at z with the method's multipliers, the SCP's scaling:
        stationarity (bound multipliers included), feasibility, complementarity of the inequality
        rows and of the bounds, dual sign."""
        n = self.n
        r = self.dual_residual()[:n]
        lam = -self.y[self.me:]
        scale = 1.0 + float(np.max(np.abs(self.y), initial=0.0))
        dl, du = (v[:n] for v in self.gaps(0.0))
        comp = max(float(np.max(np.abs(lam * self.e["cin"]), initial=0.0)),
                   float(np.max(np.abs(self.zl[:n] * dl), initial=0.0)),
                   float(np.max(np.abs(self.zu[:n] * du), initial=0.0)))
        return {"stationarity": float(np.max(np.abs(r), initial=0.0)) / scale,
                "feasibility": violation(self.e), "complementarity": comp / scale,
                "dual_sign": float(np.max(-lam, initial=0.0))}

    def certified(self) -> bool:
        """The certificate holds, mu is at its last value and its barrier problem is solved
        (a point of a larger mu, or one not yet centred for the last, is biased by the barrier:
        on Goddard's first mesh the residuals were within 1e-6 at mu = 2e-6 with the objective
        5e-5 from the optimum; on Van der Pol's last mesh, complementarity products of 5e-9 at
        the last mu left it 3e-6 from IPOPT's optimum of the same NLP)."""
        k, o = self.kkt, self.o
        return bool(self.mu <= o.tol / 10.0 and self.error(self.mu) <= KAPPA_EPS * self.mu
                    and k["feasibility"] <= o.feas_tol and k["stationarity"] <= o.kkt_tol
                    and k["complementarity"] <= o.kkt_tol and k["dual_sign"] <= o.kkt_tol)

    # --- the Newton step ----------------------------------------------------------------------
    def sigma(self) -> np.ndarray:
        dl, du = self.gaps()
        return np.where(self.fl, self.zl / dl, 0.0) + np.where(self.fu, self.zu / du, 0.0)

    def barrier_gradient(self) -> np.ndarray:
        """grad f - mu / (w - L) + mu / (U - w), zero at the fixed variables."""
        dl, du = self.gaps()
        return (self.grad_w() - np.where(self.fl, self.mu / dl, 0.0)
                + np.where(self.fu, self.mu / du, 0.0)) * self.free

    def factor(self, H, K, delta_w: float, delta_c: float):
        """(solve, negative eigenvalues) for the primal-dual matrix M = K + diag(delta_w I,
        -delta_c I), K = [[H, A'], [A, 0]]; (None, None) when singular.  ``solve(rhs)`` uses
        SuperLU's partially pivoted LU of M, its dense columns (a free final time's) bordered
        (:func:`.kkt_lu.factorization`).  The count (None: unknown) is, with ``inertia``:

        * ``"elimination"``: of M with the constraint block -(delta_c + ELIM_EPS) D^2 (D: the
          row norms of A), from an LDL' of its Schur complement
          (:func:`.kkt_lu.negative_eigenvalues_eliminated`);
        * ``"lu"``: from a symmetric LU of M (:func:`.kkt_lu.negative_eigenvalues`), the diagonal
          shifted by +-INERTIA_EPS so that the zero diagonal of the constraint block does not
          force a pivot; unknown where SuperLU still pivots off the diagonal (on the gallery
          about half the matrices: structurally zero diagonal entries).

        qdldl's LDL' of M itself, which never pivots, breaks down on the same matrices
        (docs/measurements.md)."""
        nw, m = self.w.size, self.y.size
        M = (K + sp.diags(np.r_[np.full(nw, delta_w), np.full(m, -delta_c)])).tocsc()
        try:
            fac = factorization(M)
        except RuntimeError:
            return None, None
        if self.o.inertia == "elimination":
            return fac.solve, negative_eigenvalues_eliminated(H + delta_w * sp.identity(nw), self.A,
                                                              delta_c + ELIM_EPS)
        eps = np.r_[np.full(nw, INERTIA_EPS), np.full(m, -INERTIA_EPS)]
        return fac.solve, negative_eigenvalues(M, eps, fac)

    def newton_step(self):
        """(dw, dy, delta_w): the primal-dual step for the current mu with the smallest Hessian
        correction delta_w that gives the matrix the inertia of a minimum (as many negative
        eigenvalues as constraints; Algorithm IC of Waechter & Biegler), or None.  When the
        inertia is unknown (:meth:`factor`), positive curvature along the step stands in for it
        (Chiang & Zavala)."""
        nw, m = self.w.size, self.y.size
        H = self.lagrangian_hessian() + sp.diags(self.sigma())
        K = sp.bmat([[H, self.A.T], [self.A, None]], format="csc")
        rhs = -np.r_[self.barrier_gradient() + self.A.T @ self.y, self.c]
        delta_c, delta_w = 0.0, 0.0
        for _ in range(60):
            lu, neg = self.factor(H, K, delta_w, delta_c)
            if lu is None and delta_c == 0.0:
                delta_c = DELTA_C * self.mu ** 0.25
                continue
            if lu is not None:
                sol = lu(rhs)
                dw = sol[:nw]
                good = neg == m if neg is not None else \
                    float(dw @ (H @ dw)) + delta_w * float(dw @ dw) >= CURVATURE_MIN * float(dw @ dw)
                if good and np.all(np.isfinite(sol)):
                    if delta_w > 0:
                        self.delta_last = delta_w
                    self.kkt_solve = lu
                    return dw, sol[nw:], delta_w
            delta_w = self.next_delta(delta_w)
            if delta_w > DELTA_MAX:
                return None
        return None

    def next_delta(self, delta_w: float) -> float:
        """The next Hessian correction to try after ``delta_w`` failed (Algorithm IC): from zero,
        DELTA_FIRST or a third of the last one used; else times DELTA_UP_FIRST (no correction
        used yet) or DELTA_UP."""
        if delta_w == 0.0:
            return DELTA_FIRST if self.delta_last == 0.0 else max(DELTA_MIN, DELTA_DOWN * self.delta_last)
        return delta_w * (DELTA_UP_FIRST if self.delta_last == 0.0 else DELTA_UP)

    def bound_steps(self, dw):
        """The steps of the bound multipliers for the primal step dw."""
        dl, du = self.gaps()
        dzl = np.where(self.fl, self.mu / dl - self.zl - self.zl / dl * dw, 0.0)
        dzu = np.where(self.fu, self.mu / du - self.zu + self.zu / du * dw, 0.0)
        return dzl, dzu

    def primal_max_step(self, dw) -> float:
        """The fraction-to-the-boundary step of the primal variables along dw."""
        tau = max(TAU_MIN, 1.0 - self.mu)
        dl, du = self.w[self.fl] - self.L[self.fl], self.U[self.fu] - self.w[self.fu]
        return min(fraction_to_boundary(dl, dw[self.fl], tau), fraction_to_boundary(du, -dw[self.fu], tau))

    def max_steps(self, dw, dzl, dzu):
        """The fraction-to-the-boundary steps (primal, bound multipliers)."""
        tau = max(TAU_MIN, 1.0 - self.mu)
        a_p = self.primal_max_step(dw)
        a_d = min(fraction_to_boundary(self.zl[self.fl], dzl[self.fl], tau),
                  fraction_to_boundary(self.zu[self.fu], dzu[self.fu], tau))
        return a_p, a_d

    # --- the line search ----------------------------------------------------------------------
    def trial(self, w):
        e = self.tr.evaluate(w[:self.n])
        self.nfev += 1
        c = self.constraints(w, e)
        return e, c, float(np.sum(np.abs(c))), self.barrier(w, e)

    def theta_min(self) -> float:
        """The violation below which the Armijo condition decides an f-type step."""
        return THETA_MIN_FACTOR * max(1.0, self.filter.theta_max / THETA_MAX_FACTOR)

    def smallest_step(self, gd: float) -> float:
        """The step length below which the line search gives up: GAMMA_ALPHA times the estimate
        of Waechter & Biegler's Eq. 23 of the smallest step that could still be accepted (by the
        filter's violation envelope, its objective envelope, or the switching condition), and
        at least ALPHA_MIN."""
        theta = self.theta
        est = FILTER_GAMMA_THETA
        if gd < 0:
            est = min(est, FILTER_GAMMA_F * theta / -gd)
            if theta <= self.theta_min():
                est = min(est, theta ** SWITCH_THETA / (-gd) ** SWITCH_F)
        return max(ALPHA_MIN, GAMMA_ALPHA * est)

    def judge(self, theta_t, phi_t, phi0, alpha, gd):
        """(accepted, f_type) of a trial point by the filter and the sufficient-decrease
        conditions (Waechter & Biegler, Sec. 2.3)."""
        if not self.filter.acceptable(theta_t, phi_t):
            return False, False
        theta = self.theta
        f_type = gd < 0 and alpha * (-gd) ** SWITCH_F > theta ** SWITCH_THETA and theta <= self.theta_min()
        if f_type:
            return phi_t <= phi0 + F_ARMIJO * alpha * gd, True
        return improves((theta_t, phi_t), (theta, phi0)), False

    def line_search(self, dw, a_max):
        """The accepted (w, e, alpha, corrected) or None: backtracking from the fraction-to-
        the-boundary step, a second-order correction when the full step raised the violation."""
        phi0 = self.barrier(self.w, self.e)
        gd = float(self.barrier_gradient() @ dw)
        alpha, alpha_min = a_max, self.smallest_step(gd)
        while alpha >= alpha_min:
            w_t = self.w + alpha * dw
            e_t, c_t, theta_t, phi_t = self.trial(w_t)
            ok, f_type = self.judge(theta_t, phi_t, phi0, alpha, gd)
            if ok:
                return self.accepted(w_t, e_t, alpha, False, f_type, phi0)
            if alpha == a_max and theta_t >= self.theta:
                soc = self.corrected(dw, a_max, c_t, phi0, gd)
                if soc is not None:
                    return soc
            alpha *= 0.5
        return None

    def corrected(self, dw, a_max, c_t, phi0, gd):
        """One second-order correction: the step for the constraint values a c(w) + c(w + a dw)."""
        lu = self.kkt_solve
        if lu is None:
            return None
        rhs = -np.r_[self.barrier_gradient() + self.A.T @ self.y, a_max * self.c + c_t]
        dws = lu(rhs)[:self.w.size]
        a = self.primal_max_step(dws)
        w_t = self.w + a * dws
        e_t, _, theta_t, phi_t = self.trial(w_t)
        ok, f_type = self.judge(theta_t, phi_t, phi0, a_max, gd)
        return self.accepted(w_t, e_t, a, True, f_type, phi0) if ok else None

    def accepted(self, w_t, e_t, alpha, soc, f_type, phi0):
        if not f_type:
            self.filter.add(self.theta, phi0)
        return w_t, e_t, alpha, soc

    # --- one iteration ------------------------------------------------------------------------
    def iteration(self, it: int) -> bool:
        """One Newton step and its line search (in the soft restoration phase: its step); True
        when the run ends."""
        self.update_barrier()
        if self.finished(it):
            return True
        step = self.newton_step()
        if step is None:
            return self.restore(it, 0.0)
        dw, dy, delta_w = step
        dzl, dzu = self.bound_steps(dw)
        a_p, a_d = self.max_steps(dw, dzl, dzu)
        found = None if self.soft else self.line_search(dw, a_p)
        if found is None:
            if self.soft_step(it, (dw, dy, dzl, dzu), min(a_p, a_d), delta_w):
                return False
            return self.restore(it, delta_w)
        w_t, e_t, alpha, soc = found
        self.take(it, w_t, e_t, (alpha, a_d), (dw, dy, dzl, dzu), soc=soc, delta_w=delta_w)
        return False

    def take(self, it, w_t, e_t, alphas, steps, **row) -> None:
        """A history row for the step, then :meth:`move`."""
        self.record(self.step_row(it, alphas[0], steps[0], **row))
        self.move(w_t, e_t, alphas, steps)

    def step_row(self, it, alpha, dw, soc=False, delta_w=0.0, **extra) -> dict:
        step = float(np.max(np.abs(dw[:self.n]), initial=0.0))
        return self.row(it, alpha, soc, delta_w, step=step, **extra)

    def record(self, row: dict) -> None:
        self.history.append(row)
        if self.callback is not None:
            self.callback(row)

    def move(self, w_t, e_t, alphas, steps) -> None:
        """To w_t (evaluated as e_t), the multipliers' steps of ``steps`` = (dw, dy, dzl, dzu) at
        the lengths ``alphas`` = (of y, of the bound multipliers); one more iteration."""
        (alpha, a_d), (_, dy, dzl, dzu) = alphas, steps
        self.w = w_t
        self.y = self.y + alpha * dy
        self.zl, self.zu = self.zl + a_d * dzl, self.zu + a_d * dzu
        self.evaluate_point(e_t)
        self.keep_bound_multipliers()
        self.nit += 1

    def soft_step(self, it, steps, alpha: float, delta_w: float) -> bool:
        """The soft restoration phase (IPOPT's, before the restoration phase of Waechter &
        Biegler's Sec. 3.3): the primal-dual step (dw, dy, dzl, dzu) of ``steps`` at the
        fraction-to-the-boundary length ``alpha`` (one length for all), taken when the filter
        and the current point accept it (the phase ends there) or when it lowers the
        primal-dual system error (:meth:`system_error`) by the factor SOFT_REDUCTION (the phase
        goes on, at most SOFT_MAX steps in a row, without a line search).  False (nothing
        changed) otherwise, or where the restoration phase is off."""
        if not self.o.restoration or self.soft >= SOFT_MAX:
            self.soft = 0
            return False
        phi0 = self.barrier(self.w, self.e)
        if not self.soft:                   # the phase starts: the current point joins the filter
            self.filter.add(self.theta, phi0)
        dw = steps[0]
        w_t = self.w + alpha * dw
        e_t, _, theta_t, phi_t = self.trial(w_t)
        if not np.isfinite(phi_t):
            self.soft = 0
            return False
        if self.filter.acceptable(theta_t, phi_t) and improves((theta_t, phi_t), (self.theta, phi0)):
            if self.soft:                   # (at the phase's first step it is there already)
                self.filter.add(self.theta, phi0)
            self.soft = 0
            self.take(it, w_t, e_t, (alpha, alpha), steps, delta_w=delta_w, soft="accepted")
            return True
        row = self.step_row(it, alpha, dw, delta_w=delta_w, soft="error")
        before, kept = self.system_error(self.mu), self.snapshot()
        self.move(w_t, e_t, (alpha, alpha), steps)
        if self.system_error(self.mu) <= SOFT_REDUCTION * before:
            self.record(row)
            self.soft += 1
            return True
        self.__dict__.update(kept)
        self.nit -= 1
        self.soft = 0
        return False

    def snapshot(self) -> dict:
        """The iterate and its evaluation (what :meth:`take` changes), to go back to."""
        names = ("w", "y", "zl", "zu", "e", "g", "Je", "Ji", "info", "A_full", "A", "c", "theta")
        return {k: getattr(self, k) for k in names}

    def finished(self, it: int) -> bool:
        """Whether the certificate holds (Status.SUCCESS, and a last history row)."""
        self.kkt = self.certificate()
        if not self.certified():
            return False
        self.status = Status.SUCCESS
        self.history.append(self.row(it, np.nan, False, 0.0, stop="kkt"))
        return True

    def restore(self, it: int, delta_w: float) -> bool:
        """The restoration phase from the current point (the line search failed there); True
        when the run ends (the phase failed), False when the iterations resume at the point it
        found.  Its iterations count in ``nit`` and are in the history (``phase``)."""
        if not self.o.restoration or not np.all(np.isfinite(self.c)):   # (c not evaluable: no phase)
            self.status = Status.NO_STEP
            self.history.append(self.row(it, np.nan, False, delta_w, stop="no_step"))
            return True
        self.history.append(self.row(it, np.nan, False, delta_w, stop="restoration"))
        self.filter.add(self.theta, self.barrier(self.w, self.e))
        resto = Restoration(self)
        for k in range(it + 1, self.o.maxiter):
            if resto.iteration(k):
                break
        self.nit += resto.nit
        self.nfev, self.njev = self.nfev + resto.nfev, self.njev + resto.njev
        self.history.extend(resto.history)
        if resto.status != Status.SUCCESS:
            self.status = resto.status
            return True
        self.resume(resto)
        return False

    def resume(self, resto: "Restoration") -> None:
        """The original iterations at the restoration phase's point: its bound multipliers (all
        reset to one when one exceeds BOUND_MULT_RESET), least-squares constraint multipliers."""
        nw = self.w.size
        self.w = resto.w[:nw].copy()
        self.evaluated_as(resto)
        zl, zu = resto.zl[:nw], resto.zu[:nw]
        if max(float(np.max(zl, initial=0.0)), float(np.max(zu, initial=0.0))) > BOUND_MULT_RESET:
            zl, zu = np.where(self.fl, 1.0, 0.0), np.where(self.fu, 1.0, 0.0)
        self.zl, self.zu = zl.copy(), zu.copy()
        self.keep_bound_multipliers()
        self.y = self.least_squares_multipliers()
        self.delta_last = 0.0

    def keep_bound_multipliers(self) -> None:
        """The bound multipliers kept within a factor KAPPA_SIGMA of mu / distance (Eq. 16)."""
        dl, du = self.gaps()
        k, mu = KAPPA_SIGMA, self.mu
        self.zl = np.where(self.fl, np.clip(self.zl, mu / (k * dl), k * mu / dl), 0.0)
        self.zu = np.where(self.fu, np.clip(self.zu, mu / (k * du), k * mu / du), 0.0)

    def row(self, it, alpha, soc, delta_w, **extra) -> dict:
        return {"iter": it, "f": self.e["f"], "cv": violation(self.e), "mu": self.mu, "alpha": alpha,
                "soc": soc, "delta_w": delta_w, **(self.kkt or {}), **extra}

    def result(self) -> OptimizeResult:
        z = self.w[:self.n]
        nu, lam = self.y[:self.me], -self.y[self.me:]
        message = IPM_MESSAGES[self.status]
        if self.status == Status.SUCCESS:
            message = f"{message} (feasible; KKT residuals within tolerance)"
        mult = documented(nu, lam)
        fl, fu = self.fixed_multipliers()
        mult["lower"], mult["upper"] = (self.zl + fl)[:self.n], (self.zu + fu)[:self.n]
        return OptimizeResult(x=z, fun=self.e["f"], success=self.status == Status.SUCCESS, status=self.status,
                              message=message, nit=self.nit, nfev=self.nfev, njev=self.njev, nqp=0,
                              qp_iterations=0, maxcv=violation(self.e), kkt=self.kkt, multipliers=mult,
                              history=self.history, mu=self.mu, wall_time=time.perf_counter() - self.t_start)


class Restoration(InteriorPoint):
    """The feasibility restoration phase of ``outer`` (Waechter & Biegler 2006, Sec. 3.3): the
    interior point on ::

        min  RHO_RESTO sum(p + n) + zeta/2 |D_R (w - w_R)|^2   s.t.  c(w) - p + n = 0,
             L <= w <= U,  p, n >= 0,

    zeta = sqrt(mu), ``D_R = diag(min(1, 1 / |w_R|))``, w_R the point where the outer line search
    failed; its variables are v = (w, p, n) and its barrier parameter starts at
    ``max(mu, |c(w_R)|_inf)``, w at w_R moved at least mu / RHO_RESTO inside its bounds
    (:meth:`central_start`), p and n at the minimizers of its barrier problem in (p, n) for that w
    (their Eq. 33), y = 0, the bound multipliers of w at min(RHO_RESTO, max(the outer ones,
    mu / distance)): on the phase's central path where the cap allows.  ``e``
    is the original problem's evaluation at w.  It ends with Status.SUCCESS at the first point
    acceptable to the outer filter (augmented by the failed point) whose outer violation is at
    most KAPPA_RESTO times the one it started from (and, entered at a small mu, within the
    barrier problem's tolerance: :meth:`returns`), with Status.INFEASIBLE when its own
    barrier problems are solved without such a point, with Status.NO_STEP when its line search
    fails."""

    def __init__(self, outer: InteriorPoint):
        self.outer, self.tr, self.o, self.callback = outer, outer.tr, outer.o, outer.callback
        self.n, self.me, self.mi = outer.n, outer.me, outer.mi
        self.nw, m = outer.w.size, outer.y.size
        self.w_ref, self.d_ref = outer.w.copy(), 1.0 / np.maximum(np.abs(outer.w), 1.0)
        self.theta_start = outer.theta
        # entered at a warm start's mu: the point it returns must meet the barrier problem's own
        # tolerance on |c|_inf (:meth:`returns`)
        self.c_target = KAPPA_EPS * outer.mu if outer.mu <= WARM_MU else np.inf
        self.mu = max(outer.mu, float(np.max(np.abs(outer.c), initial=0.0)))
        w0, e0 = self.central_start(outer)
        c = outer.constraints(w0, e0)
        half = (self.mu - RHO_RESTO * c) / (2.0 * RHO_RESTO)
        nn = half + np.sqrt(half ** 2 + self.mu * c / (2.0 * RHO_RESTO))
        pp = c + nn
        self.w = np.r_[w0, pp, nn]
        self.L, self.U = np.r_[outer.L, np.zeros(2 * m)], np.r_[outer.U, np.full(2 * m, np.inf)]
        self.fl, self.fu = np.r_[outer.fl, np.ones(2 * m, bool)], np.r_[outer.fu, np.zeros(2 * m, bool)]
        self.fixed = np.r_[outer.fixed, np.zeros(2 * m, bool)]
        self.free = (~self.fixed).astype(float)
        self.y = np.zeros(m)
        dl, du = self.gaps()
        on_path = lambda z, d, f: np.where(f, np.minimum(RHO_RESTO, np.maximum(z, self.mu / d)), 0.0)
        self.zl = np.r_[on_path(outer.zl, dl[:self.nw], outer.fl), self.mu / pp, self.mu / nn]
        self.zu = np.r_[on_path(outer.zu, du[:self.nw], outer.fu), np.zeros(2 * m)]
        self.start_record(outer.t_start)
        if e0 is outer.e:
            self.evaluated_as(outer)
        else:
            self.evaluate_point(e0)
        self.filter = Filter(self.theta)

    def central_start(self, outer: InteriorPoint):
        """(w, its evaluation): the failed point moved at least mu / RHO_RESTO inside its bounds
        (:func:`pushed_inside`), where the phase's bound multipliers, capped at RHO_RESTO, can be
        on its central path.  A warm start leaves the outer w about 1e-8 from its bounds; with
        the phase's mu of up to |c|_inf there, the first step's barrier gradient was 1e14 to 1e16
        and its line search failed at once (the SUGV's feasibility meshes)."""
        w0 = pushed_inside(outer.w, outer.L, outer.U, self.mu / RHO_RESTO)
        w0[outer.fixed] = outer.w[outer.fixed]
        if np.array_equal(w0[:self.n], outer.w[:self.n]):
            return w0, outer.e
        return w0, self.tr.evaluate(w0[:self.n])

    def split(self, v):
        """(w, p, n) of v."""
        nw, m = self.nw, self.y.size
        return v[:nw], v[nw:nw + m], v[nw + m:]

    def constraints(self, v, e) -> np.ndarray:
        w, p, n = self.split(v)
        return super().constraints(w, e) - p + n

    def objective(self, v, e) -> float:
        w, p, n = self.split(v)
        return float(RHO_RESTO * (np.sum(p) + np.sum(n))
                     + 0.5 * np.sqrt(self.mu) * np.sum((self.d_ref * (w - self.w_ref)) ** 2))

    def grad_w(self) -> np.ndarray:
        w, _, _ = self.split(self.w)
        return np.r_[np.sqrt(self.mu) * self.d_ref ** 2 * (w - self.w_ref),
                     np.full(2 * self.y.size, RHO_RESTO)]

    def jacobian(self) -> sp.csr_matrix:
        eye = sp.identity(self.y.size, format="csr")
        return sp.hstack([super().jacobian(), -eye, eye], format="csr")

    def lagrangian_hessian(self) -> sp.csc_matrix:
        """The Hessian of y'c(w) plus zeta D_R^2 in w, zero in p and n."""
        W = self.constraint_hessian(self.y, objective=False) + sp.diags(np.sqrt(self.mu) * self.d_ref ** 2)
        return self.fixed_out(sp.block_diag([W, sp.csc_matrix((2 * self.y.size, 2 * self.y.size))],
                                            format="csc"))

    def finished(self, it: int) -> bool:
        """Whether the phase ends: back to the outer problem (Status.SUCCESS) or infeasible."""
        if self.returns():
            self.status = Status.SUCCESS
        elif self.mu <= self.o.tol / 10.0 and self.error(self.mu) <= KAPPA_EPS * self.mu:
            self.status = Status.INFEASIBLE
        else:
            return False
        self.history.append(self.row(it, np.nan, False, 0.0, stop=self.status.name.lower()))
        return True

    def returns(self) -> bool:
        """Whether the original iterations can resume at the current w: the outer violation is at
        most KAPPA_RESTO times the one the phase started from, its largest row at most
        ``c_target``, and the outer filter (augmented by the failed point) accepts it.
        ``c_target`` is KAPPA_EPS mu where the phase was entered at mu <= WARM_MU (else no
        limit): at so small a mu, the original iterations from a point that still violated its
        rows took steps of 2 to 5 % (the fraction-to-the-boundary rule) and failed again (the
        SUGV's feasibility meshes, docs/ocp.md); with ``c_target`` the barrier problem's error
        is not held above its tolerance by the violation alone."""
        w = self.w[:self.nw]
        c = self.outer.constraints(w, self.e)
        theta = float(np.sum(np.abs(c)))
        return bool(theta <= KAPPA_RESTO * self.theta_start
                    and float(np.max(np.abs(c), initial=0.0)) <= self.c_target
                    and self.outer.filter.acceptable(theta, self.outer.barrier(w, self.e)))

    def soft_step(self, it, steps, alpha: float, delta_w: float) -> bool:
        """No soft restoration phase in the restoration phase."""
        return False

    def restore(self, it: int, delta_w: float) -> bool:
        """No restoration of the restoration phase: it ends (Status.NO_STEP)."""
        self.status = Status.NO_STEP
        self.history.append(self.row(it, np.nan, False, delta_w, stop="no_step"))
        return True

    def row(self, it, alpha, soc, delta_w, **extra) -> dict:
        return {**super().row(it, alpha, soc, delta_w, **extra), "phase": "restoration",
                "theta_resto": self.theta}


def ipm(tr, z0, options: IPMOptions | dict | None = None, *, callback=None, warm: dict | None = None,
        **settings) -> OptimizeResult:
    """Minimize the collocation NLP of ``tr`` from z0 by the interior-point method of the module
    docstring.  ``options``: an :class:`IPMOptions` or a dict of its fields (keywords win);
    ``callback`` is called with each iteration's history row.  ``warm`` with ``multipliers``
    (:func:`.mesh.hessian_start`, a solve on the previous mesh) starts warm: those multipliers,
    mu = WARM_MU, the variables WARM_PUSH inside their bounds, the bound multipliers on the
    central path; without, the first multipliers are the least-squares ones, mu = ``mu_init``.

    The result has scipy's fields, ``kkt`` (the certificate's residuals), ``multipliers``
    (``eq``, ``ineq``, ``lower``, ``upper`` in :func:`sqpglide.minimize`'s convention), ``mu``
    (the last barrier parameter), ``history`` (a row per iteration: objective, violation, mu,
    step length, whether corrected, delta_w, the residuals) and ``status``
    (:class:`sqpglide.Status`)."""
    run = InteriorPoint(tr, z0, IPMOptions.of(options, **settings), callback, warm)
    while run.nit < run.o.maxiter:
        if run.iteration(run.nit):
            break
    else:
        run.kkt = run.certificate()
        if run.certified():
            run.status = Status.SUCCESS
    return run.result()
