"""Sequential convex programming on a transcription's NLP, with the subproblem built once in cvxpy.

At each iterate z the constraints are linearized, c + J dz, and the convex subproblem

    min  g'dz + 1/2 dz'B dz + rho (|v_E|_1 + sum v_I)
    s.t. c_E + J_E dz = v_E,  c_I + J_I dz + v_I >= 0,  v_I >= 0,
         lb <= z + dz <= ub,  |dz|_inf <= Delta

is solved; the slacks ("virtual control") keep every subproblem feasible, and rho is raised
above twice the largest subproblem multiplier whenever it is not already above it.  B is a damped BFGS
approximation of the Hessian of the Lagrangian (multipliers from the subproblem's duals),
entered as |L dz|^2 with L = chol(B)' so that the problem stays DPP.  The problem is built once
with ``cvxpy.Parameter``s and re-solved with new values.  A step is accepted
when the L1 merit phi = f + rho (|c_E|_1 + |min(0, c_I)|_1) decreases by at least 10 % of the
decrease the linear model predicts; the trust radius Delta grows after good steps and shrinks
after poor or rejected ones.  Stops when the predicted decrease and the constraint violation are
both small.
"""
from __future__ import annotations

import time

import cvxpy as cp
import numpy as np
from scipy.optimize import OptimizeResult

from ..errors import SCP_MESSAGES, Status
from ..sqp.bfgs import damped_bfgs, initial_scaling
from .scp_core import (ACCEPT_RATIO, PENALTY_REACHED, TrustRegion, bound_arrays, iteration_row, merit,
                       violation)

#: the trust radius doubles after an accepted step above this model ratio that reached GROW_AT of
#: the radius, and halves after an accepted step below SHRINK_RATIO or a rejected one
GROW_RATIO = 0.75
GROW_AT = 0.9
SHRINK_RATIO = 0.25


def _factor(B: np.ndarray) -> np.ndarray:
    """L with L'L = B; eigenvalues clipped to 1e-10 max when rounding made B indefinite."""
    try:
        return np.linalg.cholesky(B).T
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(0.5 * (B + B.T))
        w = np.maximum(w, 1e-10 * max(float(w.max()), 1e-12))
        return (V * np.sqrt(w)).T


class _Subproblem:
    """The convex subproblem, built once with ``cvxpy.Parameter``s (module docstring)."""

    def __init__(self, n: int, me: int, mi: int, lb, ub, prox: float):
        self.me, self.mi = me, mi
        self.dz = dz = cp.Variable(n)
        P = self.P = {"g": cp.Parameter(n), "z": cp.Parameter(n), "delta": cp.Parameter(nonneg=True),
                      "L": cp.Parameter((n, n)), "rho": cp.Parameter(nonneg=True)}
        obj = P["g"] @ dz + 0.5 * cp.sum_squares(P["L"] @ dz) + 0.5 * prox * cp.sum_squares(dz)
        cons = [cp.norm(dz, "inf") <= P["delta"]]
        fin_lo, fin_hi = np.isfinite(lb), np.isfinite(ub)
        if fin_lo.any():
            cons.append(P["z"][fin_lo] + dz[fin_lo] >= lb[fin_lo])
        if fin_hi.any():
            cons.append(P["z"][fin_hi] + dz[fin_hi] <= ub[fin_hi])
        if me:
            P["Je"], P["ce"] = cp.Parameter((me, n)), cp.Parameter(me)
            ve = cp.Variable(me)
            self.con_eq = P["ce"] + P["Je"] @ dz == ve
            cons.append(self.con_eq)
            obj = obj + P["rho"] * cp.norm1(ve)
        if mi:
            P["Ji"], P["ci"] = cp.Parameter((mi, n)), cp.Parameter(mi)
            vi = cp.Variable(mi, nonneg=True)
            self.con_in = P["ci"] + P["Ji"] @ dz + vi >= 0
            cons.append(self.con_in)
            obj = obj + P["rho"] * cp.sum(vi)
        self.prob = cp.Problem(cp.Minimize(obj), cons)

    def solve(self, z, e, g, Je, Ji, B, delta, rho, solver):
        """(step or None, nu, lam, seconds) for the linearization at z."""
        P = self.P
        P["g"].value, P["z"].value, P["delta"].value = g, z, delta
        P["L"].value = _factor(B)
        P["rho"].value = rho
        if self.me:
            P["Je"].value, P["ce"].value = Je, e["ceq"]
        if self.mi:
            P["Ji"].value, P["ci"].value = Ji, e["cin"]
        t0 = time.perf_counter()
        self.prob.solve(solver=solver)
        seconds = time.perf_counter() - t0
        if self.dz.value is None:
            return None, None, None, seconds
        nu = np.asarray(self.con_eq.dual_value) if self.me else np.zeros(0)
        lam = np.asarray(self.con_in.dual_value) if self.mi else np.zeros(0)
        return np.asarray(self.dz.value), nu, lam, seconds


def _bfgs_update(B, scaled, s_, y_):
    """The damped BFGS update of B, scaled by y'y/s'y before the first one."""
    if not scaled:
        B = np.eye(s_.size) * initial_scaling(s_, y_)
    B, _ = damped_bfgs(B, s_, y_)
    return B, True


class _Run:
    """The state of one :func:`scp` run: the point, its derivatives, the BFGS matrix, the
    penalty, the trust region and the history."""

    def __init__(self, tr, z0, rho, trust, trust_max, prox, tol, feas_tol, solver):
        self.tr, self.rho, self.tol, self.feas_tol, self.solver = tr, rho, tol, feas_tol, solver
        self.lb, self.ub = bound_arrays(tr)
        self.z = np.clip(np.asarray(z0, dtype=float).copy(), self.lb, self.ub)
        e = tr.evaluate(self.z)
        n, self.me, self.mi = self.z.size, e["ceq"].size, e["cin"].size
        self.sub = _Subproblem(n, self.me, self.mi, self.lb, self.ub, prox)
        self.history, self.status, self.nit = [], Status.MAXITER, 0
        self.region = TrustRegion(float(trust), trust_max, GROW_RATIO, SHRINK_RATIO, at_share=GROW_AT,
                                  extrapolate=False)
        self.B, self.scaled = np.eye(n), False
        self.g, self.Je, self.Ji = tr.jacobian(self.z)
        self.t_start = time.perf_counter()

    def gradient_of_lagrangian(self, g, Je, Ji, nu, lam):
        return g + (Je.T @ nu if self.me else 0.0) - (Ji.T @ lam if self.mi else 0.0)

    def iteration(self, it: int) -> bool:
        """One subproblem and what follows from it; True when the run ends."""
        tr, z, g, Je, Ji, B = self.tr, self.z, self.g, self.Je, self.Ji, self.B
        e = tr.evaluate(z)
        delta, rho = self.region.radius, self.rho
        d, nu, lam, solve_time = self.sub.solve(z, e, g, Je, Ji, B, delta, rho, self.solver)
        if d is None:
            self.status = Status.QP_FAILED
            return True
        lam_max = float(np.max(np.abs(np.r_[nu, lam]), initial=0.0))
        if lam_max >= PENALTY_REACHED * rho:
            # the slack weight must exceed the multipliers for the L1 merit to be exact
            self.rho = 2.0 * lam_max + 1.0
            return False
        phi0 = merit(e, rho)
        lin = {"f": e["f"] + g @ d + 0.5 * d @ B @ d, "ceq": e["ceq"] + Je @ d, "cin": e["cin"] + Ji @ d}
        pred = phi0 - merit(lin, rho)
        cv = violation(e)
        if pred <= self.tol * (1.0 + abs(phi0)) and cv <= self.feas_tol:
            self.status = Status.SUCCESS
            self.history.append(iteration_row(it, e["f"], cv, pred, np.nan, False, delta, 0.0, solve_time,
                                              self.sub.prob.status))
            return True
        zt = np.clip(z + d, self.lb, self.ub)
        ratio = (phi0 - merit(tr.evaluate(zt), rho)) / pred if pred > 0 else -np.inf
        accepted = ratio > ACCEPT_RATIO
        step = float(np.max(np.abs(d)))
        self.history.append(iteration_row(it, e["f"], cv, pred, ratio, accepted, delta, step, solve_time,
                                          self.sub.prob.status))
        if accepted:
            self.accept(zt, nu, lam)
        if self.region.after_step(accepted, ratio, step):
            self.status = Status.NO_STEP
            return True
        return False

    def accept(self, zt, nu, lam) -> None:
        """Move to zt; the BFGS update with the Lagrangian's gradient difference there."""
        gn, Jen, Jin = self.tr.jacobian(zt)
        y_ = (self.gradient_of_lagrangian(gn, Jen, Jin, nu, lam)
              - self.gradient_of_lagrangian(self.g, self.Je, self.Ji, nu, lam))
        self.B, self.scaled = _bfgs_update(self.B, self.scaled, zt - self.z, y_)
        self.z, self.g, self.Je, self.Ji = zt, gn, Jen, Jin
        self.nit += 1

    def result(self) -> OptimizeResult:
        e = self.tr.evaluate(self.z)
        message = SCP_MESSAGES[self.status]
        if self.status == Status.SUCCESS:
            message += " (small predicted decrease, feasible)"
        return OptimizeResult(x=self.z, fun=e["f"], success=self.status == Status.SUCCESS, status=self.status,
                              message=message, nit=self.nit, maxcv=violation(e), history=self.history,
                              wall_time=time.perf_counter() - self.t_start)


def scp(
    transcription,
    z0,
    *,
    rho: float = 1.0,
    trust: float = 0.5,
    trust_max: float = 10.0,
    prox: float = 1e-4,
    maxiter: int = 200,
    tol: float = 1e-9,
    feas_tol: float = 1e-7,
    solver: str = "CLARABEL",
) -> OptimizeResult:
    """Minimize the NLP of ``transcription`` (``evaluate``, ``jacobian``, ``bounds``) from z0."""
    run = _Run(transcription, z0, rho, trust, trust_max, prox, tol, feas_tol, solver)
    for it in range(maxiter):
        if run.iteration(it):
            break
    return run.result()
