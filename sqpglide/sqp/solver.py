"""SQP with a quasi-Newton Hessian, L1 merit line search and elastic QPs (Appendix A.1).

Each iteration solves the QP subproblem of Eq. (2) of Appendix A.1,

    min_d  1/2 d'B d + grad f(x)'d
    s.t.   c_E(x) + J_E d = 0,   c_I(x) + J_I d >= 0,   lb - x <= d <= ub - x,

with B an approximation of the Hessian of the Lagrangian (:mod:`.hessian`; the QP keeps every
constraint; the active set is whatever the QP finds, :mod:`.subproblem`).  The step length
minimizes the exact L1 merit function approximately (Armijo backtracking, with second-order
corrections when the full step is rejected, :mod:`.linesearch`).  When the linearized
constraints are inconsistent the elastic QP (constraint violations as penalized slacks) is
solved instead.

Termination (all at x_k with the multipliers of the QP solved there):
  stationarity   ||grad f - J_E' l_E - J_I' l_I - l_B||_inf / max(1, ||grad f||_inf) <= tol
  feasibility    max constraint or bound violation <= feas_tol
  complementarity max |l_i c_i| <= comp_tol (inequalities and bounds)

The state of a run lives in one :class:`SQPRun`; each step of an iteration is one of its methods
(as scipy's SLSQP keeps its state in one object).
"""
from __future__ import annotations

import inspect
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from typing import Callable, Sequence

from numpy.typing import ArrayLike
from scipy.optimize import Bounds, OptimizeResult

from ..errors import Status
from ..qp.backends import spec
from ..qp.ldl import kkt_matrix, ldl
from .hessian import CurvaturePoint, CurvatureStep, Element, make_hessian
from .history import HEADER, IterationRecord, format_record
from .iterate import Iterate, start
from .linesearch import TINY_STEP, LineSearch, SearchContext, line_search, merit_slope
from .merit import max_violation, merit, update_penalty
from .nlp import build_nlp
from ..settings import options_table
from .options import DEFAULTS, SQPOptions, resolve, with_exact
from .subproblem import (QPCall, QPHessian, Subproblem, active_sets, any_sparse, qp_hessian, solve_subproblem,
                         split_solution)

#: the messages of :class:`sqpglide.Status` as the SQP says them
STATUS = {int(s): s.message for s in Status}

#: an elastic step this small (relative) that leaves the constraints violated: infeasible
ELASTIC_STALL = 1e-10
#: merit decrease below this (relative to 1 + |phi|) is below the working precision of f
PRECISION_DECREASE = 1e-10
#: with no acceptable step, x counts as optimal when stationarity is within this factor of tol
PRECISION_STAT_FACTOR = 100.0
#: the stall test of the re-seed: over a window, the best stationarity at feasible points stayed
#: above this share of the best of the window before ...
RESEED_RATIO = 0.5
#: ... while below this (far from a solution a quasi-Newton matrix is still being learned)
RESEED_BELOW = 1e-2
#: a point counts as feasible for the stall test within this multiple of feas_tol
RESEED_FEASIBLE = 10.0
#: a multiplier above this counts the constraint or bound as active in the iteration record
ACTIVE_COUNT = 1e-10


@dataclass
class StallMonitor:
    """Whether the SQP crawls: over ``window`` accepted iterations at (nearly) feasible points,
    the best scaled stationarity did not fall below RESEED_RATIO times the best of the window
    before, and is below RESEED_BELOW.  Finite-difference element Hessians at the current point
    then replace a partitioned SR1's learned curvature (``hessian_reseed``,
    docs/reproduction.md).  After a stall the windows start afresh."""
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


def kkt_residuals(it: Iterate, nlp, y, z, zb) -> dict:
    """Scaled stationarity, feasibility and complementarity at x with the QP multipliers."""
    gradL = it.lagrangian_gradient(y, z) + zb
    stat = float(np.max(np.abs(gradL), initial=0.0)) / max(1.0, float(np.max(np.abs(it.g), initial=0.0)))
    cv = max_violation(it.ce, it.ci, it.x, nlp.lb, nlp.ub)
    dist_lo = np.where(np.isfinite(nlp.lb), it.x - nlp.lb, 0.0)
    dist_hi = np.where(np.isfinite(nlp.ub), nlp.ub - it.x, 0.0)
    comp = max(float(np.max(np.abs(z * it.ci), initial=0.0)),
               float(np.max(np.maximum(-zb, 0) * np.abs(dist_lo), initial=0.0)),
               float(np.max(np.maximum(zb, 0) * np.abs(dist_hi), initial=0.0)))
    active = int(np.sum(z > ACTIVE_COUNT) + np.sum(np.abs(zb) > ACTIVE_COUNT))
    return {"stationarity": stat, "feasibility": cv, "complementarity": comp, "active": active}


def documented_multipliers(nlp, y, z, zb) -> dict:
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


def wants_intermediate(callback) -> bool:
    """Whether the callback takes scipy's ``intermediate_result`` keyword."""
    try:
        return "intermediate_result" in inspect.signature(callback).parameters
    except (TypeError, ValueError):
        return False


def call_back(callback, intermediate: bool, it: Iterate, rec: dict) -> Status | None:
    """scipy's callback conventions: a return of True stops (Status.CALLBACK), so does
    ``StopIteration`` (Status.CALLBACK_STOP_ITERATION).  ``intermediate_result`` carries x, fun
    and the iteration's record (nit, stationarity, cv, step, d_norm)."""
    try:
        if intermediate:
            info = OptimizeResult(x=it.x.copy(), fun=it.f, nit=rec["iter"] + 1,
                                  stationarity=rec["stationarity"], cv=rec["cv"], step=rec["step"],
                                  d_norm=rec["d_norm"])
            stop = callback(intermediate_result=info)
        else:
            stop = callback(it.x.copy())
    except StopIteration:
        return Status.CALLBACK_STOP_ITERATION
    return Status.CALLBACK if stop is True else None


def whole_nlp_element(nlp):
    """x -> [the whole NLP as one Element] (the ``fd`` Hessian of an NLP that names no elements)."""
    def whole(x):
        f, ce, ci = nlp.f(x), nlp.c_eq(x), nlp.c_ineq(x)
        g, Je, Ji = nlp.derivatives(x, f, ce, ci)
        return [Element(np.arange(nlp.n), g, np.arange(ce.size), Je, np.arange(ci.size), Ji)]
    return whole


#: least-squares first multipliers larger than this are replaced by zero (IPOPT's y_init rule)
Y_INIT_MAX = 1e3


def start_multipliers(it: Iterate) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares multipliers at the first point (internal signs: grad L = g + J_E'y - J_I'z),
    the inequality ones clipped at 0; both zero when they exceed Y_INIT_MAX (Waechter & Biegler
    2006, Sec. 3.6).  An exact Hessian's first matrix takes them: with zero multipliers a linear
    objective gives a zero Hessian, and its first QP nearly a linear program."""
    me, mi = it.ce.size, it.ci.size
    if me + mi == 0:
        return np.zeros(0), np.zeros(0)
    w = least_squares_multipliers(it)
    y, z = w[:me], np.maximum(w[me:], 0.0)
    if max(float(np.max(np.abs(y), initial=0.0)), float(np.max(z, initial=0.0))) > Y_INIT_MAX:
        return np.zeros(me), np.zeros(mi)
    return y, z


def least_squares_multipliers(it: Iterate) -> np.ndarray:
    """w = (y, z) minimizing ||g + J_E'y - J_I'z||: dense by lstsq; with sparse Jacobians from
    the augmented system [[I, M], [M', -eps I]] [r; w] = [-g; 0], M = [J_E', -J_I'] (one LDL')."""
    me, mi, n = it.ce.size, it.ci.size, it.x.size
    if not any_sparse(it.Je, it.Ji):
        Je = np.asarray(it.Je, dtype=float).reshape(me, n)
        Ji = np.asarray(it.Ji, dtype=float).reshape(mi, n)
        return np.linalg.lstsq(np.hstack([Je.T, -Ji.T]), -it.g, rcond=None)[0]
    M = sp.hstack([sp.csc_matrix(it.Je).T, -sp.csc_matrix(it.Ji).T], format="csc")
    factor = ldl(kkt_matrix(sp.identity(n, format="csc"), M.T))
    if factor.solver is None:
        return np.zeros(me + mi)
    return factor.solve(np.concatenate([-it.g, np.zeros(me + mi)]))[n:]


def build_hessian(opts: dict, nlp):
    """The approximation the options name, built whole for this NLP."""
    return make_hessian(opts["hessian"], nlp.n, blocks=opts["blocks"], damping=opts["damping"],
                        init=opts["hessian_init"], elements=opts["elements"], lb=nlp.lb, ub=nlp.ub,
                        seed=opts["hessian_seed"], whole=whole_nlp_element(nlp), hess=nlp.hess_fun,
                        memory=opts["memory"])


def shift_of(H: QPHessian, hess) -> float:
    """The shift delta I in this iteration's QP Hessian: the inertia correction's on the KKT
    matrix (kind "inertia"), the approximation's own (kind "shift"), else 0."""
    if H.kind == "inertia":
        return float(H.delta)
    return float(hess.shift) if H.kind == "shift" else 0.0


@dataclass
class Assessment:
    """What the QP answer says at x_k: the step, the multipliers, the KKT residuals, the merit."""
    d: np.ndarray
    d_norm: float
    kkt: dict
    phi0: float
    rec: dict
    slope: float = 0.0          # the merit's directional derivative along d (set by the search)


class SQPRun:
    """One run of :func:`minimize`: the NLP, the options, the Hessian approximation and the
    current point with everything the next iteration needs."""

    def __init__(self, nlp, x, opts: dict, qp_solver: str, callback=None):
        self.nlp, self.opts, self.qp_solver = nlp, opts, qp_solver
        self.qp = QPCall(qp_solver, opts["qp_settings"], opts["qp_tol"], opts["qp_fallback"], opts["qp_rows"])
        self.maxfev = opts["maxfev"] or 200 * (nlp.n + 1) + 1000
        self.t_start = time.perf_counter()
        self.hess = build_hessian(opts, nlp)
        self.elements = self.hess.elements if self.hess.uses_elements else None
        self.it = start(nlp, x, self.elements)
        me, mi = self.it.ce.size, self.it.ci.size
        y0, z0 = start_multipliers(self.it) if self.hess.start_multipliers else (np.zeros(me), np.zeros(mi))
        self.hess.begin(CurvaturePoint(self.it.x, self.it.elements, y0, z0))
        window = opts["hessian_reseed"]
        self.monitor = StallMonitor(int(window)) if window is not None else None
        self.reseeds = 0
        g_max = float(np.max(np.abs(self.it.g), initial=0.0))
        self.rho_el = opts["elastic_penalty"] or 100.0 * max(1.0, g_max)
        self.mu = None
        self.history: list[IterationRecord] = []
        self.d_prev = None
        self.status = Status.MAXITER
        self.y, self.z, self.zb = np.zeros(me), np.zeros(mi), np.zeros(nlp.n)
        self.kkt = {"stationarity": np.inf, "feasibility": np.inf, "complementarity": np.inf}
        self.just_reset = False
        self.kkt_delta = 0.0         # the last inertia correction of an equality-only QP
        self.precision_limit = False
        self.last_qp = None          # the multipliers (z, zb) of the last QP: its active set
        self.callback = callback
        self.intermediate = callback is not None and wants_intermediate(callback)
        if opts["disp"]:
            print(HEADER)

    def record(self, rec: dict) -> None:
        """Append the iteration's row to the history (and print it with ``disp``)."""
        self.history.append(IterationRecord(**rec))
        if self.opts["disp"]:
            print(format_record(self.history[-1]))

    def iteration(self, k: int) -> bool:
        """One SQP iteration; True when the run ends."""
        sub = self.subproblem()
        if sub.elastic and sub.sol.x is None:
            self.status = Status.QP_FAILED
            return True
        a = self.assess(k, sub)
        stop = self.termination(k, sub, a)
        if stop is not None:
            self.status = stop
            self.record(a.rec)
            return True
        ls = self.search(sub, a)
        if ls.accepted is None:
            return self.no_acceptable_step(a)
        self.just_reset = False
        self.accept(ls, a)
        return self.after_step(a.rec)

    def subproblem(self) -> Subproblem:
        """The QP at x_k (its Hessian convexified along the constraints active in the last QP)."""
        it, nlp = self.it, self.nlp
        self.lo, self.hi = nlp.lb - it.x, nlp.ub - it.x
        active = active_sets(*(self.last_qp or (None, None)), it.ci, self.lo, self.hi)
        H = qp_hessian(self.hess, it, active, self.lo, self.hi, self.opts["convexify"], self.kkt_delta)
        if H.kind == "inertia":
            self.kkt_delta = H.delta
        sub = solve_subproblem(H, it, self.lo, self.hi, self.qp, self.d_prev, self.rho_el,
                               self.opts["feas_tol"])
        self.rho_el = sub.rho_el
        return sub

    def assess(self, k: int, sub: Subproblem) -> Assessment:
        """The step and multipliers of the QP answer, the KKT residuals at x_k, the penalty and
        merit, and the iteration's record so far."""
        it, n = self.it, self.nlp.n
        d, self.y, self.z, self.zb = split_solution(sub.sol, n, it.ce.size, it.ci.size)
        self.last_qp = (self.z, self.zb)
        self.kkt = kkt = kkt_residuals(it, self.nlp, self.y, self.z, self.zb)
        self.mu = update_penalty(self.mu, np.concatenate([self.y, self.z]))
        if sub.elastic:
            # the L1 merit must be the elastic QP's own penalty function for its step to descend
            self.mu = np.maximum(self.mu, sub.rho_el)
        phi0 = merit(it.f, it.ce, it.ci, self.mu)
        d_norm = float(np.max(np.abs(d), initial=0.0))
        qp_res = max((v for key, v in (sub.sol.residuals or {}).items() if key.endswith("_scaled")),
                     default=float("nan"))
        cv = kkt["feasibility"]
        rec = dict(iter=k, f=it.f, cv=cv, stationarity=kkt["stationarity"], feasibility=cv,
                   complementarity=kkt["complementarity"],
                   kkt=max(kkt["stationarity"], cv, kkt["complementarity"]), merit=phi0,
                   penalty=float(np.max(self.mu, initial=0.0)), step=0.0, d_norm=d_norm,
                   active=kkt["active"], damping=1.0, qp_status=sub.status, qp_backend=sub.backend,
                   qp_time=sub.time, qp_iterations=sub.iterations, qp_residual=qp_res, ls_evals=0, soc=False,
                   soc_rounds=0, elastic=sub.elastic, nfev=self.nlp.nfev, hessian=self.hess.name,
                   convexification=sub.hessian.kind, rho_augmented=sub.hessian.rho,
                   hessian_shift=shift_of(sub.hessian, self.hess))
        return Assessment(d, d_norm, kkt, phi0, rec)

    def termination(self, k: int, sub: Subproblem, a: Assessment) -> Status | None:
        """Whether the run ends at x_k before a line search, and how."""
        o, kkt, cv = self.opts, a.kkt, a.kkt["feasibility"]
        x_size = 1.0 + float(np.max(np.abs(self.it.x)))
        converged = (kkt["stationarity"] <= o["tol"] and cv <= o["feas_tol"]
                     and kkt["complementarity"] <= o["comp_tol"] and not sub.elastic)
        tiny_step = a.d_norm <= TINY_STEP * x_size and cv <= o["feas_tol"]
        # a vanishing step is an optimum only where the QP's multipliers say so (a stiff QP
        # Hessian also shrinks the step); otherwise it is a stall
        if tiny_step and not converged and kkt["stationarity"] > PRECISION_STAT_FACTOR * o["tol"]:
            return Status.STALLED
        if converged or tiny_step:
            return Status.SUCCESS
        if k == o["maxiter"]:
            return Status.MAXITER
        if sub.elastic and a.d_norm <= ELASTIC_STALL * x_size and cv > o["feas_tol"]:
            return Status.INFEASIBLE
        return None

    def search(self, sub: Subproblem, a: Assessment) -> LineSearch:
        """The merit line search along the QP step; its counts go into the record."""
        H = sub.hessian
        a.slope = D = merit_slope(self.it, a.d, H.P, self.mu, sub.elastic)
        ctx = SearchContext(self.nlp, self.it, self.mu, self.lo, self.hi, H, self.qp, self.opts["armijo"],
                            self.opts["soc"], self.maxfev)
        ls = line_search(ctx, a.d, D, sub.elastic)
        a.rec["qp_time"] += ls.qp_time
        a.rec["ls_evals"] = ls.evals
        a.rec["soc_rounds"] = ls.soc_rounds
        return ls

    def no_acceptable_step(self, a: Assessment) -> bool:
        """No step passed the line search: optimal to working precision, out of evaluations,
        one reset of the Hessian and another try, or a failed line search."""
        o, D = self.opts, a.slope
        if (abs(D) <= PRECISION_DECREASE * (1.0 + abs(a.phi0)) and a.kkt["feasibility"] <= o["feas_tol"]
                and a.kkt["stationarity"] <= PRECISION_STAT_FACTOR * o["tol"]):
            # the predicted decrease is below the working precision of f (and of
            # finite-difference gradients) and the KKT residuals are within 100 tol:
            # x is optimal to the precision available
            self.status, self.precision_limit = Status.SUCCESS, True
        elif self.nlp.nfev >= self.maxfev:
            self.status = Status.MAXFEV
        elif not self.just_reset:
            self.hess.reset()
            self.just_reset = True
            self.record(a.rec)
            return False
        else:
            self.status = Status.NO_STEP
        self.record(a.rec)
        return True

    def accept(self, ls: LineSearch, a: Assessment) -> None:
        """Move to the accepted point and update the Hessian approximation there."""
        old, new = self.it, ls.accepted.with_derivatives(self.nlp, self.elements)
        feasible = a.kkt["feasibility"] <= RESEED_FEASIBLE * self.opts["feas_tol"]
        reseed = self.monitor is not None and self.monitor.stalled(a.kkt["stationarity"], feasible)
        if reseed:
            self.restart_curvature()
        step = CurvatureStep(new.x - old.x, new.lagrangian_gradient(self.y, self.z)
                             - old.lagrangian_gradient(self.y, self.z),
                             CurvaturePoint(old.x, old.elements, self.y, self.z),
                             CurvaturePoint(new.x, new.elements, self.y, self.z))
        theta = self.hess.update(step)
        a.rec.update(step=float(np.max(np.abs(new.x - old.x)) / a.d_norm) if a.d_norm > 0 else 0.0,
                     damping=theta, soc=ls.soc, reseeded=reseed)
        self.record(a.rec)
        self.it = new
        self.d_prev = a.d

    def restart_curvature(self) -> None:
        """The SQP crawls (:class:`StallMonitor`): finite-difference element Hessians at the new
        point replace the learned ones; at the ``hessian_switch``-th stall, a dense BFGS started
        from the approximation's matrix replaces it for the rest of the run.
        The elements' convexified curvature can be wrong along a direction that only their sum
        sees: on Goddard's singular arc the SQP crept with full steps, its stationarity falling
        by a few per cent per iteration through 22 re-seeds (docs/ocp.md); the dense BFGS learns
        the curvature of the whole Lagrangian.  (From a scaled identity instead, it did not
        converge in the 317 iterations left.)"""
        self.reseeds += 1
        switch = self.opts["hessian_switch"]
        if switch is None or self.reseeds < switch:
            self.hess.reseed()
            return
        self.hess = make_hessian("bfgs", self.nlp.n, damping=self.opts["damping"],
                                 init=self.hess.matrix())
        self.elements, self.monitor = None, None

    def after_step(self, rec: dict) -> bool:
        """The callback and the evaluation budget after an accepted step; True to stop."""
        if self.callback is not None:
            stop = call_back(self.callback, self.intermediate, self.it, rec)
            if stop is not None:
                self.status = stop
                return True
        if self.nlp.nfev >= self.maxfev:
            self.status = Status.MAXFEV
            return True
        return False

    def result(self) -> OptimizeResult:
        """The ``OptimizeResult`` at the last iterate."""
        it, nlp = self.it, self.nlp
        cv = max_violation(it.ce, it.ci, it.x, nlp.lb, nlp.ub)
        nit = sum(1 for r in self.history if r.step > 0)
        message = self.status.message
        if self.precision_limit:
            message = message.replace("(KKT conditions satisfied)",
                                      "(no further decrease possible at working precision)")
        if self.status != Status.SUCCESS and nlp.nonfinite:
            message += f"; fun or a constraint was not finite at {nlp.nonfinite} of the evaluations"
        res = OptimizeResult(
            x=it.x, fun=it.f, jac=it.g, success=self.status == Status.SUCCESS, status=self.status,
            message=message, nit=nit, nfev=nlp.nfev, njev=nlp.njev, maxcv=cv,
            kkt={"stationarity": self.kkt["stationarity"], "feasibility": cv,
                 "complementarity": self.kkt["complementarity"]},
            multipliers=documented_multipliers(nlp, self.y, self.z, self.zb),
            history=[r.to_dict() for r in self.history], hess=self.hess.matrix(), qp_solver=self.qp_solver,
            wall_time=time.perf_counter() - self.t_start, quasi_newton=self.hess)
        if self.opts["disp"]:
            print(f"{res.message}: f = {it.f:.10g}, max violation {cv:.2e}, {nit} iterations, "
                  f"{nlp.nfev} function evaluations")
        return res


@options_table(SQPOptions)
def minimize(fun: Callable, x0: ArrayLike, jac: Callable | bool | str | None = None,
             bounds: Bounds | Sequence | None = None, constraints: dict | Sequence[dict] = (),
             qp_solver: str = "osqp", options: SQPOptions | dict | None = None,
             callback: Callable | None = None, *, args: tuple = (),
             hess: Callable | None = None) -> OptimizeResult:
    """Minimize ``fun`` subject to constraints and bounds by SQP (Appendix A.1).

    A drop-in for ``scipy.optimize.minimize(fun, x0, method="SLSQP", jac=..., bounds=...,
    constraints=...)``: the same conventions for constraints and bounds.

    Parameters
    ----------
    fun : callable
        ``fun(x, *args) -> float`` (or ``(float, gradient)`` with ``jac=True``).
    x0 : array_like
        The start, projected into the bounds.
    jac : callable, True or None
        The gradient; None (or ``"2-point"``/``"3-point"``) for finite differences.
    bounds : scipy.optimize.Bounds or sequence of (lo, hi), optional
    constraints : dict or sequence of dict
        scipy's form: ``{"type": "eq" | "ineq", "fun": ..., "jac": ...}``, ``ineq`` meaning
        ``fun(x) >= 0``.
    qp_solver : str
        The QP backend: any of ``qpsolvers.available_solvers``, ``"cvxpy"`` or ``"cvxpy:SOLVER"``.
    options : SQPOptions or dict, optional
        The settings (table below); an unknown name, or a value its check refuses, raises a
        ValueError naming it.
    callback : callable, optional
        ``callback(xk)`` or ``callback(intermediate_result=OptimizeResult)`` after every accepted
        step; returning True stops (status 6), raising ``StopIteration`` stops (status 7).
    args : tuple
        Extra arguments of ``fun``, ``jac``, ``hess`` and the constraints.
    hess : callable, optional
        The Hessian of the Lagrangian, ``hess(x, l_eq, l_ineq, *args) -> (n, n)`` (dense or
        scipy.sparse): the Hessian of f - l_eq' c_eq - l_ineq' c_ineq in the multiplier convention
        below.  Given, the SQP uses it (option ``hessian`` "exact", the default then): each QP is
        first solved on its KKT system over the working set, with the smallest shift delta I that
        gives that system the inertia of a minimum (one sparse LDL'; ``convexification``
        "inertia", backend "ldl"); where that answer fails the check on the whole QP, the QP goes
        to ``qp_solver`` with a convex matrix.  Each iteration's shift is its ``hessian_shift``.

    Returns
    -------
    scipy.optimize.OptimizeResult
        ``x, fun, jac, success, status`` (a :class:`sqpglide.Status`), ``message, nit, nfev, njev,
        maxcv, kkt, multipliers, history, hess, quasi_newton`` (the approximation itself, to start
        another solve from with ``hessian_init``).  The multipliers satisfy grad f = J_E' l_eq +
        J_I' l_ineq + l_lower - l_upper, with l_ineq, l_lower, l_upper >= 0.

    Raises
    ------
    ValueError
        A bad input or option, naming it, before any iteration.

    Options
    -------
    {options}

    Examples
    --------
    >>> import sqpglide as sg
    >>> res = sg.minimize(lambda x: (x[0] - 1) ** 2 + (x[1] - 2) ** 2, [0.0, 0.0],
    ...                   constraints={"type": "ineq", "fun": lambda x: 1 - x[0] - x[1]})
    >>> res.success, [round(float(v), 6) for v in res.x]
    (True, [0.0, 1.0])
    """
    opts = resolve(options if hess is None else with_exact(options))
    spec(qp_solver)   # raises ValueError for an unavailable backend
    nlp, x = build_nlp(fun, x0, jac, bounds, constraints, args, opts, hess)
    run = SQPRun(nlp, x, opts, qp_solver, callback)
    for k in range(opts["maxiter"] + 1):
        if run.iteration(k):
            break
    return run.result()



__all__ = ["minimize", "DEFAULTS", "STATUS", "SQPRun", "StallMonitor"]
