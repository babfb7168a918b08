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

from ..sqp.bfgs import damped_bfgs, initial_scaling
from .scp_sparse import iteration_row


def _factor(B: np.ndarray) -> np.ndarray:
    """L with L'L = B; eigenvalues clipped to 1e-10 max when rounding made B indefinite."""
    try:
        return np.linalg.cholesky(B).T
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(0.5 * (B + B.T))
        w = np.maximum(w, 1e-10 * max(float(w.max()), 1e-12))
        return (V * np.sqrt(w)).T


def _merit(e, rho):
    return e["f"] + rho * (np.sum(np.abs(e["ceq"])) + np.sum(np.maximum(-e["cin"], 0.0)))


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
    tr = transcription
    z = np.asarray(z0, dtype=float).copy()
    n = z.size
    e = tr.evaluate(z)
    me, mi = e["ceq"].size, e["cin"].size
    bnds = tr.bounds()
    lb = np.array([-np.inf if b[0] is None else b[0] for b in bnds])
    ub = np.array([np.inf if b[1] is None else b[1] for b in bnds])
    z = np.clip(z, lb, ub)

    dz = cp.Variable(n)
    P = {
        "g": cp.Parameter(n),
        "z": cp.Parameter(n),
        "delta": cp.Parameter(nonneg=True),
        "L": cp.Parameter((n, n)),
        "rho": cp.Parameter(nonneg=True),
    }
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
        con_eq = P["ce"] + P["Je"] @ dz == ve
        cons.append(con_eq)
        obj = obj + P["rho"] * cp.norm1(ve)
    if mi:
        P["Ji"], P["ci"] = cp.Parameter((mi, n)), cp.Parameter(mi)
        vi = cp.Variable(mi, nonneg=True)
        con_in = P["ci"] + P["Ji"] @ dz + vi >= 0
        cons.append(con_in)
        obj = obj + P["rho"] * cp.sum(vi)
    prob = cp.Problem(cp.Minimize(obj), cons)

    history, delta, status, nit = [], float(trust), 1, 0
    B = np.eye(n)
    scaled = False
    g, Je, Ji = tr.jacobian(z)
    t_start = time.perf_counter()
    for it in range(maxiter):
        e = tr.evaluate(z)
        P["g"].value, P["z"].value, P["delta"].value = g, z, delta
        P["L"].value = _factor(B)
        P["rho"].value = rho
        if me:
            P["Je"].value, P["ce"].value = Je, e["ceq"]
        if mi:
            P["Ji"].value, P["ci"].value = Ji, e["cin"]
        t0 = time.perf_counter()
        prob.solve(solver=solver)
        solve_time = time.perf_counter() - t0
        if dz.value is None:
            status = 5
            break
        d = np.asarray(dz.value)
        nu = np.asarray(con_eq.dual_value) if me else np.zeros(0)
        lam = np.asarray(con_in.dual_value) if mi else np.zeros(0)
        lam_max = float(np.max(np.abs(np.r_[nu, lam]), initial=0.0))
        if lam_max >= 0.99 * rho:
            # the slack weight must exceed the multipliers for the L1 merit to be exact
            rho = 2.0 * lam_max + 1.0
            continue
        phi0 = _merit(e, rho)
        lin = {"f": e["f"] + g @ d + 0.5 * d @ B @ d, "ceq": e["ceq"] + Je @ d, "cin": e["cin"] + Ji @ d}
        pred = phi0 - _merit(lin, rho)
        cv = max(float(np.max(np.abs(e["ceq"]), initial=0.0)), float(np.max(-e["cin"], initial=0.0)))
        if pred <= tol * (1.0 + abs(phi0)) and cv <= feas_tol:
            status = 0
            history.append(iteration_row(it, e["f"], cv, pred, np.nan, False, delta, 0.0, solve_time,
                                         prob.status))
            break
        zt = np.clip(z + d, lb, ub)
        et = tr.evaluate(zt)
        actual = phi0 - _merit(et, rho)
        ratio = actual / pred if pred > 0 else -np.inf
        accepted = ratio > 0.1
        history.append(iteration_row(it, e["f"], cv, pred, ratio, accepted, delta, float(np.max(np.abs(d))),
                                     solve_time, prob.status))
        if accepted:
            gn, Jen, Jin = tr.jacobian(zt)
            gradL = lambda gg, JE, JI: gg + (JE.T @ nu if me else 0.0) - (JI.T @ lam if mi else 0.0)
            s_, y_ = zt - z, gradL(gn, Jen, Jin) - gradL(g, Je, Ji)
            if not scaled:
                B = np.eye(n) * initial_scaling(s_, y_)
                scaled = True
            B, _ = damped_bfgs(B, s_, y_)
            z, g, Je, Ji = zt, gn, Jen, Jin
            nit += 1
            if ratio > 0.75 and np.max(np.abs(d)) > 0.9 * delta:
                delta = min(2.0 * delta, trust_max)
        else:
            delta *= 0.5
        if ratio < 0.25 and accepted:
            delta *= 0.5
        if delta < 1e-12:
            status = 3
            break
    e = tr.evaluate(z)
    cv = max(float(np.max(np.abs(e["ceq"]), initial=0.0)), float(np.max(-e["cin"], initial=0.0)))
    msgs = {0: "SCP converged (small predicted decrease, feasible)", 1: "Iteration limit reached",
            3: "Trust region collapsed", 5: "Convex subproblem failed"}
    return OptimizeResult(x=z, fun=e["f"], success=status == 0, status=status, message=msgs[status], nit=nit,
                          maxcv=cv, history=history, wall_time=time.perf_counter() - t_start)
