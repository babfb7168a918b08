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

import numpy as np
from scipy.optimize import OptimizeResult

from ..qp import QPProblem, solve_qp
from ..qp.backends import spec
from .bfgs import damped_bfgs, initial_scaling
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
}

STATUS = {0: "Optimization terminated successfully (KKT conditions satisfied)",
          1: "Iteration limit reached",
          2: "Function evaluation limit reached",
          3: "Line search failed to reduce the merit function",
          4: "Problem appears infeasible: the elastic QP cannot reduce the constraint violation",
          5: "QP subproblem could not be solved",
          6: "Stopped by the callback"}


def _qp(B, g, ce, Je, ci, Ji, lo, hi) -> QPProblem:
    return QPProblem(P=B, q=g, G=-Ji if Ji.shape[0] else None, h=ci if Ji.shape[0] else None,
                     A=Je if Je.shape[0] else None, b=-ce if Je.shape[0] else None,
                     lb=lo if np.any(np.isfinite(lo)) else None, ub=hi if np.any(np.isfinite(hi)) else None)


def _elastic_qp(B, g, ce, Je, ci, Ji, lo, hi, rho, relax=None) -> QPProblem:
    """Relaxed QP: c_E + J_E d = v - w, c_I + J_I d + s >= 0 (rows in ``relax``), v, w, s >= 0.

    ``relax`` (a boolean mask over the inequalities; default all) limits the
    slacks to the rows that need them, which keeps large QPs small.
    """
    n, me, mi = g.size, ce.size, ci.size
    relax = np.ones(mi, dtype=bool) if relax is None else np.asarray(relax, dtype=bool)
    ms = int(relax.sum())
    N = n + 2 * me + ms
    P = np.zeros((N, N))
    P[:n, :n] = B
    P[n:, n:] = 1e-8 * np.eye(N - n)
    q = np.concatenate([g, np.full(N - n, rho)])
    A = np.hstack([Je, -np.eye(me), np.eye(me), np.zeros((me, ms))]) if me else None
    if mi:
        S = np.zeros((mi, ms))
        S[np.flatnonzero(relax), np.arange(ms)] = -1.0
        G = np.hstack([-Ji, np.zeros((mi, 2 * me)), S])
    else:
        G = None
    lb = np.concatenate([lo, np.zeros(N - n)])
    ub = np.concatenate([hi, np.full(N - n, np.inf)])
    return QPProblem(P=P, q=q, G=G, h=ci if mi else None, A=A, b=-ce if me else None, lb=lb, ub=ub)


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


def minimize(fun, x0, jac=None, bounds=None, constraints=(), qp_solver: str = "osqp",
             options: dict | None = None, callback=None, *, args=()) -> OptimizeResult:
    """Minimize ``fun`` subject to constraints and bounds by SQP.

    A drop-in for ``scipy.optimize.minimize(fun, x0, method="SLSQP", jac=...,
    bounds=..., constraints=...)``: same conventions for constraints (dicts,
    ``ineq`` meaning ``fun(x) >= 0``) and bounds.  ``qp_solver`` names any
    backend of ``qpsolvers.available_solvers``.  ``options``: see ``DEFAULTS``.

    Returns an ``OptimizeResult`` with ``x, fun, jac, success, status, message,
    nit, nfev, njev, maxcv, kkt, multipliers, history, hess`` where the
    multipliers satisfy grad f = J_E' l_eq + J_I' l_ineq + l_lower - l_upper,
    l_ineq, l_lower, l_upper >= 0.
    """
    opts = dict(DEFAULTS)
    unknown = set(options or {}) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"options: unknown option(s) {sorted(unknown)} (known: {', '.join(DEFAULTS)})")
    opts.update(options or {})
    spec(qp_solver)   # raises ValueError for an unavailable backend
    nlp, x = build_nlp(fun, x0, jac, bounds, constraints, args, opts)
    n = nlp.n
    maxfev = opts["maxfev"] or 200 * (n + 1) + 1000
    t_start = time.perf_counter()

    f = nlp.f(x)
    if not np.isfinite(f):
        raise ValueError("fun: non-finite value at x0")
    ce, ci = nlp.c_eq(x), nlp.c_ineq(x)
    me, mi = ce.size, ci.size
    g, Je, Ji = nlp.derivatives(x, f, ce, ci)
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(Je)) and np.all(np.isfinite(Ji))):
        raise ValueError("jac: non-finite derivatives at x0")

    B = np.eye(n)
    scaled_once = False
    rho_el = opts["elastic_penalty"] or 100.0 * max(1.0, float(np.max(np.abs(g), initial=0.0)))
    mu = None
    history: list[IterationRecord] = []
    d_prev = None
    status = 1
    y = np.zeros(me); z = np.zeros(mi); zb = np.zeros(n)
    stat = comp = np.inf
    just_reset = False
    precision_limit = False
    cb_intermediate = callback is not None and _wants_intermediate(callback)
    if opts["disp"]:
        print(HEADER)

    for k in range(opts["maxiter"] + 1):
        lo, hi = nlp.lb - x, nlp.ub - x
        sol = solve_qp(_qp(B, g, ce, Je, ci, Ji, lo, hi), qp_solver, initvals=d_prev,
                       settings=opts["qp_settings"], tol=opts["qp_tol"], fallback=opts["qp_fallback"])
        qp_time, qp_status, qp_backend, qp_iter = sol.time, sol.status, sol.backend, sol.iterations
        elastic = False
        if not sol.ok:
            # elastic QP; its weight rho_el is independent of mu and grows only when
            # the relaxed step predicts an increase of the constraint violation
            viol_now = l1_violation(ce, ci)
            # slacks first only on the inequalities that are violated or nearly so
            near = ci < 1.0 if mi else None
            for _ in range(4):
                sol = solve_qp(_elastic_qp(B, g, ce, Je, ci, Ji, lo, hi, rho_el, near), qp_solver,
                               settings=opts["qp_settings"], tol=opts["qp_tol"], fallback=opts["qp_fallback"])
                qp_time += sol.time
                if not sol.ok and near is not None and not near.all():
                    near = None
                    sol = solve_qp(_elastic_qp(B, g, ce, Je, ci, Ji, lo, hi, rho_el), qp_solver,
                                   settings=opts["qp_settings"], tol=opts["qp_tol"], fallback=opts["qp_fallback"])
                    qp_time += sol.time
                if sol.x is None:
                    break
                dd = sol.x[:n]
                lin = l1_violation(ce + Je @ dd, ci + Ji @ dd)
                if lin <= viol_now * (1.0 + 1e-9) or lin <= opts["feas_tol"] or rho_el >= 1e8:
                    break
                rho_el *= 10.0
            qp_status, qp_backend = "elastic:" + sol.status, sol.backend
            elastic = True
            if sol.x is None:
                status = 5
                break
        d, y, z, zb = _split(sol, n, me, mi)
        qp_res = max((v for k, v in (sol.residuals or {}).items() if k.endswith("_scaled")), default=float("nan"))
        # KKT residuals at x with the QP multipliers
        gradL = g + (Je.T @ y if me else 0.0) - (Ji.T @ z if mi else 0.0) + zb
        stat = float(np.max(np.abs(gradL), initial=0.0)) / max(1.0, float(np.max(np.abs(g), initial=0.0)))
        cv = max_violation(ce, ci, x, nlp.lb, nlp.ub)
        dist_lo = np.where(np.isfinite(nlp.lb), x - nlp.lb, 0.0)
        dist_hi = np.where(np.isfinite(nlp.ub), nlp.ub - x, 0.0)
        comp = max(float(np.max(np.abs(z * ci), initial=0.0)),
                   float(np.max(np.maximum(-zb, 0) * np.abs(dist_lo), initial=0.0)),
                   float(np.max(np.maximum(zb, 0) * np.abs(dist_hi), initial=0.0)))
        active = int(np.sum(z > 1e-10) + np.sum(np.abs(zb) > 1e-10))
        d_norm = float(np.max(np.abs(d), initial=0.0))
        converged = (stat <= opts["tol"] and cv <= opts["feas_tol"] and comp <= opts["comp_tol"]
                     and not elastic)
        tiny_step = d_norm <= 1e-14 * (1.0 + float(np.max(np.abs(x)))) and cv <= opts["feas_tol"]
        mu = update_penalty(mu, np.concatenate([y, z]))
        if elastic:
            # the L1 merit must be the elastic QP's own penalty function for its step to descend
            mu = np.maximum(mu, rho_el)
        phi0 = merit(f, ce, ci, mu)
        rec = dict(iter=k, f=f, cv=cv, stationarity=stat, feasibility=cv, complementarity=comp,
                   kkt=max(stat, cv, comp), merit=phi0, penalty=float(np.max(mu, initial=0.0)), step=0.0, d_norm=d_norm,
                   active=active, damping=1.0, qp_status=qp_status, qp_backend=qp_backend,
                   qp_time=qp_time, qp_iterations=qp_iter, qp_residual=qp_res, ls_evals=0, soc=False,
                   elastic=elastic,
                   nfev=nlp.nfev)
        if converged or tiny_step:
            status = 0
            history.append(IterationRecord(**rec))
            if opts["disp"]:
                print(format_record(history[-1]))
            break
        if k == opts["maxiter"]:
            status = 1
            history.append(IterationRecord(**rec))
            break
        if elastic and d_norm <= 1e-10 * (1.0 + float(np.max(np.abs(x)))) and cv > opts["feas_tol"]:
            status = 4
            history.append(IterationRecord(**rec))
            break
        # directional derivative of the merit along d
        viol = l1_violation(ce, ci, mu)
        if elastic:
            D = float(g @ d) + l1_violation(ce + Je @ d, ci + Ji @ d, mu) - viol
        else:
            D = float(g @ d) - viol
        if not D < 0:
            D = -float(d @ B @ d) - 1e-12
        # line search
        alpha, accepted, soc_used, ls_evals = 1.0, False, False, 0
        xn = fn = cen = cin = None
        while nlp.nfev < maxfev:
            xt = np.clip(x + alpha * d, nlp.lb, nlp.ub)
            ft = nlp.f(xt)
            cet, cit = nlp.c_eq(xt), nlp.c_ineq(xt)
            ls_evals += 1
            phit = merit(ft, cet, cit, mu) if np.isfinite(ft) else np.inf
            if np.isfinite(phit) and phit <= phi0 + opts["armijo"] * alpha * D:
                xn, fn, cen, cin, accepted = xt, ft, cet, cit, True
                break
            if alpha == 1.0 and opts["soc"] and (me or mi) and np.isfinite(phit) and not elastic:
                qs = _qp(B, g, cet - (Je @ d if me else 0.0), Je, cit - (Ji @ d if mi else 0.0), Ji, lo, hi)
                ssol = solve_qp(qs, qp_solver, initvals=d, settings=opts["qp_settings"],
                                tol=opts["qp_tol"], fallback=opts["qp_fallback"])
                rec["qp_time"] += ssol.time
                if ssol.ok:
                    xs = np.clip(x + ssol.x[:n], nlp.lb, nlp.ub)
                    fs = nlp.f(xs)
                    ces, cis = nlp.c_eq(xs), nlp.c_ineq(xs)
                    ls_evals += 1
                    if np.isfinite(fs) and merit(fs, ces, cis, mu) <= phi0 + opts["armijo"] * D:
                        xn, fn, cen, cin, accepted, soc_used = xs, fs, ces, cis, True, True
                        break
            # safeguarded quadratic interpolation of the merit along d
            if np.isfinite(phit):
                denom = 2.0 * (phit - phi0 - alpha * D)
                a_new = -D * alpha * alpha / denom if denom > 0 else 0.5 * alpha
                alpha = min(max(a_new, 0.1 * alpha), 0.5 * alpha)
            else:
                alpha *= 0.1
            if alpha * d_norm < 1e-14 * (1.0 + float(np.max(np.abs(x)))):
                break
        if not accepted:
            if abs(D) <= 1e-10 * (1.0 + abs(phi0)) and cv <= opts["feas_tol"] and stat <= 100.0 * opts["tol"]:
                # the predicted decrease is below the working precision of f (and of
                # finite-difference gradients) and the KKT residuals are within 100 tol:
                # x is optimal to the precision available
                status, precision_limit = 0, True
                history.append(IterationRecord(**rec))
                break
            if nlp.nfev >= maxfev:
                status = 2
                history.append(IterationRecord(**rec))
                break
            if not just_reset:
                B = np.eye(n) * (np.trace(B) / n if np.isfinite(np.trace(B)) else 1.0)
                just_reset = True
                rec["ls_evals"] = ls_evals
                history.append(IterationRecord(**rec))
                continue
            status = 3
            history.append(IterationRecord(**rec))
            break
        just_reset = False
        gn, Jen, Jin = nlp.derivatives(xn, fn, cen, cin)
        s = xn - x
        lam_terms = lambda gg, JE, JI: gg + (JE.T @ y if me else 0.0) - (JI.T @ z if mi else 0.0)
        yv = lam_terms(gn, Jen, Jin) - lam_terms(g, Je, Ji)
        if not scaled_once:
            B = np.eye(n) * initial_scaling(s, yv)
            scaled_once = True
        B, theta = damped_bfgs(B, s, yv, opts["damping"])
        rec.update(step=float(np.max(np.abs(s)) / d_norm) if d_norm > 0 else 0.0,
                   damping=theta, ls_evals=ls_evals, soc=soc_used)
        history.append(IterationRecord(**rec))
        if opts["disp"]:
            print(format_record(history[-1]))
        x, f, ce, ci, g, Je, Ji = xn, fn, cen, cin, gn, Jen, Jin
        d_prev = d
        if callback is not None:
            stop = callback(intermediate_result=OptimizeResult(x=x.copy(), fun=f)) if cb_intermediate else callback(x.copy())
            if stop is True:
                status = 6
                break
        if nlp.nfev >= maxfev:
            status = 2
            break

    cv = max_violation(ce, ci, x, nlp.lb, nlp.ub)
    lam_eq, lam_in = -y, z
    mult = {"eq": lam_eq, "ineq": lam_in, "lower": np.maximum(-zb, 0.0), "upper": np.maximum(zb, 0.0)}
    per_con, ie, ii = [], 0, 0
    for c in nlp.cons:
        if c.kind == "eq":
            per_con.append(lam_eq[ie:ie + c.m]); ie += c.m
        else:
            per_con.append(lam_in[ii:ii + c.m]); ii += c.m
    mult["constraints"] = per_con
    nit = sum(1 for r in history if r.step > 0)
    res = OptimizeResult(
        x=x, fun=f, jac=g, success=status == 0, status=status,
        message=(STATUS[0].replace("(KKT conditions satisfied)", "(no further decrease possible at working precision)")
                 if precision_limit else STATUS[status]),
        nit=nit, nfev=nlp.nfev, njev=nlp.njev, maxcv=cv,
        kkt={"stationarity": stat, "feasibility": cv, "complementarity": comp},
        multipliers=mult, history=[r.to_dict() for r in history], hess=B, qp_solver=qp_solver,
        wall_time=time.perf_counter() - t_start)
    if opts["disp"]:
        print(f"{res.message}: f = {f:.10g}, max violation {cv:.2e}, {nit} iterations, "
              f"{nlp.nfev} function evaluations")
    return res
