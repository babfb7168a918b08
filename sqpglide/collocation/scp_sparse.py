"""Sequential convex programming for large collocation NLPs: sparse subproblems, block Hessian.

The same convex subproblem as :func:`sqpglide.collocation.scp.scp` (linearized constraints with
"virtual control" slacks, L1 penalty rho, box trust region, merit-ratio acceptance), but

* the Jacobians are the sparse structured ones of :mod:`.derivatives` (n_x + n_u vectorized
  dynamics evaluations for the whole mesh), and
* the quadratic term is the block-diagonal Hessian of the Lagrangian, one block per collocation
  point (and the shared t_f) from second differences (:func:`.derivatives.hessian_blocks`),
  convexified per block by
  clipping its eigenvalues at ``eig_floor`` (plus a small proximal term ``prox``; replacing
  them by their absolute values halved the iterations on one SUGV mesh but failed on another,
  so the plain clip stays),

and the subproblem is assembled as a sparse :class:`~sqpglide.qp.QPProblem` and solved through
our QP layer (Clarabel by default; any qpsolvers backend or ``"cvxpy"`` by ``qp_solver``).
Why not cvxpy with Parameters here: cvxpy's DPP compilation of this
subproblem with ``Parameter``s holds dense (variables x parameters) coefficient tensors; at
2000 collocation points it took 6 minutes and 2.4 GB to compile, so for meshes of thousands of
points the subproblem is stated directly in the form the QP solvers take.  The cvxpy-built
subproblem remains the small-problem reference (:func:`.scp.scp`), and the two agree on the
problems where both run (tests).

When the current violation is below ``elastic_below`` the subproblem is first tried without
slacks (a third of the size on collocation meshes); the elastic one is the fallback.

A rejected step cuts the trust radius to where the model's ratio, extrapolated linearly in the
radius, would be 0.75 (:func:`rejected_radius`, 1 %-25 % of the step), not by a fixed quarter.

A subproblem answer that fails our QP check (:func:`sqpglide.qp.solve_qp`; ``qp_ok`` in the
history) may still give a step, which the merit test judges, but never a convergence decision.

Stops with success when the subproblem's answer passed our QP check, the constraint violation
is below ``feas_tol`` and one of (:func:`stop_reason`): the KKT residuals at the current point,
with the multipliers of the last subproblem, are below ``kkt_tol`` (a certificate whatever the
trust region); the step is below ``xtol`` (inf-norm, scaled variables) with the trust region
inactive (a short step cut by the radius says nothing); the subproblem predicts no merit
decrease above ``ftol`` (relative).  The message names the test that held.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import scipy.sparse as sp
from scipy.optimize import OptimizeResult

from ..qp import QPProblem, rows_redundant_in_box, solve_qp
from ..qp.backends import spec
from .derivatives import check_hessian_blocks, check_weights, hessian_blocks, point_weights, sparse_jacobian


def _documented(nu, lam) -> dict:
    """The multipliers in the convention of :func:`sqpglide.minimize` (grad f = J_eq' l_eq +
    J_ineq' l_ineq, l_ineq >= 0) from the SCP's own (nu, lam) of f + nu' c_eq - lam' c_ineq."""
    return {"eq": -np.asarray(nu, dtype=float), "ineq": np.asarray(lam, dtype=float)}


def _internal(mult: dict) -> tuple:
    """(nu, lam) of the SCP from multipliers in the documented convention."""
    return -np.asarray(mult["eq"], dtype=float), np.asarray(mult["ineq"], dtype=float)


#: factor on the penalty when an infeasible point is stationary for the L1 merit
PENALTY_RAISE = 10.0


#: the model ratio a reduced trust radius aims at after a rejected step, and the bounds of the
#: reduction (fractions of the rejected step)
RADIUS_TARGET_RATIO = 0.75
RADIUS_SHRINK = (0.01, 0.25)


def rejected_radius(step: float, ratio: float) -> float:
    """The trust radius after a step of inf-norm ``step`` was rejected with model ratio ``ratio``.

    The ratio is extrapolated linearly in the radius, ratio(r) = 1 - (1 - ratio) r / step (the
    model's error grows one order faster in the step than the decrease it predicts: on collocation
    meshes a linearly predicted decrease of the objective against the quadratic violation of
    curved constraints), and the radius is where that line reaches ``RADIUS_TARGET_RATIO``,
    between 1 % and 25 % of the step.  A ratio near the acceptance threshold gives the plain
    quarter; a ratio of -40 a hundredth in one rejection instead of four quarterings (each one a
    subproblem and a correction).
    """
    lo, hi = RADIUS_SHRINK
    if not np.isfinite(ratio):
        return hi * step
    return step * float(np.clip((1.0 - RADIUS_TARGET_RATIO) / (1.0 - ratio), lo, hi))


def _merit(e, rho):
    return e["f"] + rho * (np.sum(np.abs(e["ceq"])) + np.sum(np.maximum(-e["cin"], 0.0)))


def _viol(e):
    return max(float(np.max(np.abs(e["ceq"]), initial=0.0)), float(np.max(-e["cin"], initial=0.0)))


def _convexify(H: np.ndarray, floor: float) -> np.ndarray:
    w, V = np.linalg.eigh(H)
    w = np.maximum(w, floor)
    return np.einsum("mij,mj,mkj->mik", V, w, V)


def _block_matrix(tr, blocks: np.ndarray, prox: float, extra=()) -> sp.csc_matrix:
    """The block Hessian: one (nx+nu(+1)) block per point at its columns (and t_f), plus the
    ``extra`` (columns, block) pairs (the check rows' interval blocks), plus ``prox`` I."""
    lay = tr.layout
    cols = np.hstack([lay.xcol, lay.ucol])                  # (M, nx+nu)
    if blocks.shape[1] > cols.shape[1]:                     # the t_f column shared by all blocks
        cols = np.hstack([cols, np.full((cols.shape[0], 1), tr.i_tf)])
    n = cols.shape[1]
    rows = [np.repeat(cols, n, axis=1).ravel()]
    cc = [np.tile(cols, (1, n)).ravel()]
    vals = [blocks.reshape(blocks.shape[0], -1).ravel()]
    for c, B in extra:
        rows.append(np.repeat(c, c.size)); cc.append(np.tile(c, c.size)); vals.append(B.ravel())
    H = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cc))),
                      shape=(tr.n_var, tr.n_var))
    return (H + prox * sp.identity(tr.n_var)).tocsc()


def _hessian_parts(tr, z, nu, lam, info):
    """The point blocks and check-row interval blocks of the Lagrangian's Hessian at z for
    multipliers (nu, lam), exact (second differences)."""
    mu, eta = point_weights(tr, nu, lam, info["gphi"], info["gstop"], info.get("gboundary"))
    return hessian_blocks(tr, z, mu, eta), check_hessian_blocks(tr, z, check_weights(tr, lam))


def _convexified(parts, eig_floor):
    """The point blocks and the check-row interval blocks convexified (the interval blocks in
    one batch per block size)."""
    blocks, extra = parts
    out = [None] * len(extra)
    for size in {B.shape[0] for _, B in extra}:
        idx = [i for i, (_, B) in enumerate(extra) if B.shape[0] == size]
        for i, B in zip(idx, _convexify(np.stack([extra[i][1] for i in idx]), eig_floor)):
            out[i] = (extra[i][0], B)
    return _convexify(blocks, eig_floor), out


def _subproblem_solver(H, g, Je, Ji, lo, hi, rho, qp_solver, qp_settings, count=None):
    """``solve(ceq, cin, try_plain)``: the convex subproblem at the current linearization for
    constraint values (ceq, cin) -- the plain one first when ``try_plain`` (a third of the size),
    the elastic one (slacks v_E+, v_E-, v_I weighted by rho) otherwise or when the plain one
    fails, with the backend's settings for a Hessian that vanishes on the slacks
    (``degenerate`` in :mod:`sqpglide.qp.backends`) under the caller's ``qp_settings``.  The
    solution's x holds the step and the slacks (zero for the plain one).

    Inequality rows that every step of the trust box satisfies (:func:`sqpglide.qp.rows_redundant_in_box`)
    are left out of the QP with their slacks; their multipliers are zero, and the answer counts
    as checked only if our check of the smaller QP passed and the step meets the rows left out.

    ``count`` (a dict with ``solves`` and ``iterations``) adds up the QP solves and the backend's
    iterations of their answers.
    """
    me = Je.shape[0]

    def qp_answer(qp, settings):
        sol = solve_qp(qp, qp_solver, fallback=False, settings=settings)
        if count is not None:
            count["solves"] += 1
            count["iterations"] += sol.iterations or 0
        return sol
    elastic_settings = {**spec(qp_solver).get("degenerate", {}), **(qp_settings or {})}

    def solve(ceq, cin, try_plain):
        cin = np.asarray(cin, dtype=float)
        keep = ~rows_redundant_in_box(-Ji, cin, lo, hi)
        Jk, ck = Ji[keep], cin[keep]
        mk = Jk.shape[0]
        if try_plain:
            qp0 = QPProblem(P=H, q=g, G=-Jk, h=ck, A=Je, b=-ceq, lb=lo, ub=hi)
            s0 = qp_answer(qp0, qp_settings)
            if s0.ok:
                return _expanded(s0, keep, me, False, rho, Ji, cin)
        ns = 2 * me + mk
        Ie, Ik = sp.identity(me, format="csc"), sp.identity(mk, format="csc")
        qp = QPProblem(P=sp.block_diag([H, sp.csc_matrix((ns, ns))], format="csc"),
                       q=np.r_[g, np.full(ns, rho)],
                       A=sp.hstack([Je, -Ie, Ie, sp.csc_matrix((me, mk))], format="csc"), b=-ceq,
                       G=sp.hstack([-Jk, sp.csc_matrix((mk, 2 * me)), -Ik], format="csc"), h=ck,
                       lb=np.r_[lo, np.zeros(ns)], ub=np.r_[hi, np.full(ns, np.inf)])
        sol = qp_answer(qp, elastic_settings)
        return _expanded(sol, keep, me, True, rho, Ji, cin)
    return solve


def _expanded(sol, keep, me, elastic, rho, Ji, cin):
    """A subproblem answer on the kept inequality rows as one on all rows: the rows left out get
    zero multipliers (and, in the elastic form, zero slacks at their bound, multiplier -rho);
    ``ok`` also requires that the step meets those rows.  The plain form's x gets zero slacks
    for all rows."""
    if sol.x is None:
        return sol
    n = Ji.shape[1]
    kept = np.flatnonzero(keep)
    z = np.zeros(keep.size)
    z[kept] = sol.z
    d = sol.x[:n]
    vI = np.zeros(keep.size)
    if elastic:
        vI[kept] = sol.x[n + 2 * me:]
        zb = np.r_[sol.z_box[:n + 2 * me], np.full(keep.size, -rho)]
        zb[n + 2 * me + kept] = sol.z_box[n + 2 * me:]
    else:
        zb = sol.z_box[:n]
    x = np.r_[sol.x[:n + 2 * me] if elastic else np.r_[d, np.zeros(2 * me)], vI]
    left_out = ~keep
    met = not left_out.any() or float(np.min(cin[left_out] + Ji[left_out] @ d)) >= 0.0
    return replace(sol, x=x, z=z, z_box=zb, ok=bool(sol.ok and met))


def kkt_residuals(tr, z, g, Je, Ji, nu, lam, lb, ub, e) -> dict:
    """Scaled KKT residuals of the NLP at z with multipliers (nu, lam); bound multipliers implied."""
    r = g + Je.T @ nu - Ji.T @ lam
    at_lo = np.isfinite(lb) & (z - lb <= 1e-9) & (r > 0)
    at_hi = np.isfinite(ub) & (ub - z <= 1e-9) & (r < 0)
    r = np.where(at_lo | at_hi, 0.0, r)
    scale = 1.0 + max(float(np.max(np.abs(nu), initial=0.0)), float(np.max(np.abs(lam), initial=0.0)))
    return {"stationarity": float(np.max(np.abs(r))) / scale, "feasibility": _viol(e),
            "complementarity": float(np.max(np.abs(lam * e["cin"]), initial=0.0)) / scale,
            "dual_sign": float(np.max(-lam, initial=0.0))}


def at_radius(step: float, radius: float) -> bool:
    """A step of inf-norm ``step`` that the trust radius cut (within 1 %)."""
    return step >= 0.99 * radius


#: the stop tests of :func:`stop_reason`, as the result's message names them
STOP_TESTS = {"kkt": "KKT residuals within tolerance", "step": "small step",
              "decrease": "no predicted decrease"}


def stop_reason(qp_ok: bool, cv: float, kkt: dict, step: float, radius: float, pred: float, phi0: float,
                *, feas_tol: float, kkt_tol: float, xtol: float, ftol: float) -> str | None:
    """Why the SCP may stop at the current point, or None: ``"kkt"`` (KKT residuals within
    ``kkt_tol``: stationarity of the Lagrangian with the subproblem's multipliers and
    complementarity, a first-order certificate of the point itself, so the trust radius does not
    matter), ``"step"`` (a step below ``xtol`` that the radius did not cut: a step at the radius
    is short because the radius is), ``"decrease"`` (the subproblem predicts no merit decrease
    above ``ftol`` relative).  Never for an answer that failed our QP check (``qp_ok``) or a
    point whose violation ``cv`` is above ``feas_tol``."""
    if not qp_ok or cv > feas_tol:
        return None
    if kkt["stationarity"] <= kkt_tol and kkt["complementarity"] <= kkt_tol:
        return "kkt"
    if step <= xtol and not at_radius(step, radius):
        return "step"
    if pred <= ftol * (1.0 + abs(phi0)):
        return "decrease"
    return None


def iteration_row(it, f, cv, pred, ratio, accepted, trust, step, qp_time, qp_status, **extra) -> dict:
    """One SCP iteration of the history (both SCP variants), with extra fields (KKT, ``soc``,
    ``step_at``: the variable with the largest step component; on the last row of a converged
    run ``stop``: the test of :func:`stop_reason` that held)."""
    return {"iter": it, "f": f, "cv": cv, "pred": pred, "ratio": ratio, "accepted": accepted, "trust": trust,
            "step": step, "qp_time": qp_time, "qp_status": qp_status, **extra}


def scp_sparse(
    tr,
    z0,
    *,
    rho: float = 10.0,
    rho_max: float = 1e6,
    trust: float = 1.0,
    trust_max: float = 100.0,
    prox: float = 1e-6,
    eig_floor: float = 1e-6,
    maxiter: int = 200,
    xtol: float = 1e-7,
    feas_tol: float = 1e-7,
    kkt_tol: float = 1e-6,
    ftol: float = 1e-10,
    qp_solver: str = "clarabel",
    qp_settings: dict | None = None,
    elastic_below: float = 1e-2,
    soc_share: float = 0.5,
    callback=None,
    warm: dict | None = None,
) -> OptimizeResult:
    """Minimize the collocation NLP of ``tr`` from z0; see the module docstring.

    A rejected-looking step (model ratio below 0.75) whose trial point's violation is above
    ``soc_share`` times the current one gets a second-order correction (``soc`` in the history).

    The result has, beside scipy's fields, ``nqp`` (QP solves: subproblems, their plain tries
    and corrections) and ``qp_iterations`` (the QP backend's iterations over all of them), a
    measure of the work that does not vary with the machine's speed.

    ``warm``: a start from an earlier solve (:func:`.mesh.warm_start`): ``multipliers``
    (``{"eq", "ineq"}`` on this NLP's rows) give the first Hessian, ``rho`` the penalty and
    ``trust`` the first trust radius.  Without it the first step has only the proximal term.
    """
    if not (np.isfinite(soc_share) and soc_share > 0):
        raise ValueError(f"soc_share: a positive number, got {soc_share!r}")
    z = np.asarray(z0, dtype=float).copy()
    bnds = tr.bounds()
    lb = np.array([-np.inf if b[0] is None else b[0] for b in bnds])
    ub = np.array([np.inf if b[1] is None else b[1] for b in bnds])
    z = np.clip(z, lb, ub)
    e = tr.evaluate(z)
    n, me, mi = z.size, e["ceq"].size, e["cin"].size
    g, Je, Ji, info = sparse_jacobian(tr, z, base=e)
    nu, lam = np.zeros(me), np.zeros(mi)
    M = sum(tr.degrees)
    nb = tr.ocp.n_x + tr.ocp.n_u + (1 if tr.free_time else 0)
    blocks, extra = _convexified((np.zeros((M, nb, nb)), []), eig_floor)
    if warm is not None:
        rho = float(warm.get("rho", rho))
        trust = float(warm.get("trust", trust))
        if warm.get("multipliers") is not None:
            nu, lam = _internal(warm["multipliers"])
            blocks, extra = _convexified(_hessian_parts(tr, z, nu, lam, info), eig_floor)
    history, status, nit, delta, reason = [], 1, 0, float(trust), None
    nfev, njev = 1, 1
    qp_count = {"solves": 0, "iterations": 0}
    kkt = None
    t_start = time.perf_counter()
    for it in range(maxiter):
        H = _block_matrix(tr, blocks, prox, extra)
        lo = np.maximum(lb - z, -delta)
        hi = np.minimum(ub - z, delta)
        solve = _subproblem_solver(H, g, Je, Ji, lo, hi, rho, qp_solver, qp_settings, qp_count)
        sol = solve(e["ceq"], e["cin"], _viol(e) <= elastic_below)
        if sol.x is None:
            status = 5
            break
        d = sol.x[:n]
        nu_new, lam_new = sol.y, np.maximum(sol.z, 0.0)
        mult = float(np.max(np.abs(np.r_[nu_new, lam_new]), initial=0.0))
        slack = float(np.max(sol.x[n:], initial=0.0))
        if mult >= 0.99 * rho and slack <= 1e-8 and rho < rho_max:
            # the linearization is satisfiable and a multiplier reached the penalty: the L1 merit
            # needs rho above the multipliers (while slacks are active, multipliers sit at rho
            # by construction and say nothing)
            rho = min(2.0 * mult + 1.0, rho_max)
            continue
        phi0 = _merit(e, rho)
        lin = {"f": e["f"] + g @ d + 0.5 * d @ (H @ d), "ceq": e["ceq"] + Je @ d, "cin": e["cin"] + Ji @ d}
        pred = phi0 - _merit(lin, rho)
        step = float(np.max(np.abs(d), initial=0.0))
        cv = _viol(e)
        kkt = kkt_residuals(tr, z, g, Je, Ji, nu_new, lam_new, lb, ub, e)
        reason = stop_reason(bool(sol.ok), cv, kkt, step, delta, pred, phi0, feas_tol=feas_tol,
                             kkt_tol=kkt_tol, xtol=xtol, ftol=ftol)
        if reason is not None:
            nu, lam = nu_new, lam_new
            status = 0
            history.append(iteration_row(it, e["f"], cv, pred, np.nan, False, delta, step, sol.time,
                                         sol.status, qp_ok=True, stop=reason, **kkt))
            break
        if cv > feas_tol and pred <= ftol * (1.0 + abs(phi0)) and rho < rho_max:
            # an infeasible point where the subproblem predicts no decrease of the L1 merit is a
            # minimizer of the penalty function, not of the NLP: rho is below a multiplier
            rho = min(PENALTY_RAISE * rho, rho_max)
            delta = max(delta, trust)
            continue
        zt = np.clip(z + d, lb, ub)
        et = tr.evaluate(zt)
        nfev += 1
        actual = phi0 - _merit(et, rho)
        ratio = actual / pred if pred > 0 else (1.0 if actual >= 0 and abs(actual) < 1e-14 else -np.inf)
        soc = False
        if ratio < 0.75 and _viol(et) > soc_share * cv:
            # second-order correction (against the Maratos effect of the L1 merit): the same
            # subproblem with the constraint values of the trial point, c(z + d) - J d, when the
            # trial's violation is above soc_share times the current one (a Newton-type
            # restoration would at least halve it; on the SUGV's second mesh, steps along a nearly
            # flat direction cut it by a fifth each for 18 iterations without the correction)
            # (always the elastic one: the plain one, which must meet the corrected
            # linearization exactly, took 274 subproblems instead of 41 on the first SUGV mesh)
            sol_c = solve(et["ceq"] - Je @ d, et["cin"] - Ji @ d, False)
            if sol_c.x is not None:
                zc = np.clip(z + sol_c.x[:n], lb, ub)
                ec = tr.evaluate(zc)
                nfev += 1
                ratio_c = (phi0 - _merit(ec, rho)) / pred if pred > 0 else -np.inf
                if ratio_c > ratio:
                    zt, et, ratio, soc = zc, ec, ratio_c, True
        accepted = ratio > 0.1
        history.append(iteration_row(it, e["f"], cv, pred, ratio, accepted, delta, step, sol.time, sol.status,
                                     qp_ok=bool(sol.ok), soc=soc,
                                     step_at=int(np.argmax(np.abs(d))) if d.size else -1, **kkt))
        if callback is not None:
            callback(history[-1])
        if accepted:
            z, e = zt, et
            nu, lam = nu_new, lam_new
            g, Je, Ji, info = sparse_jacobian(tr, z, base=e)
            njev += 1
            blocks, extra = _convexified(_hessian_parts(tr, z, nu, lam, info), eig_floor)
            nit += 1
            if ratio > 0.5 and at_radius(step, delta):
                delta = min(2.0 * delta, trust_max)
            elif ratio < 0.2:
                delta *= 0.5
        else:
            delta = rejected_radius(step, ratio)
        if delta < 1e-12:
            status = 3
            break
    e = tr.evaluate(z)
    msgs = {
        0: f"SCP converged (feasible; {STOP_TESTS.get(reason, '')})",
        1: "Iteration limit reached",
        3: "Trust region collapsed",
        5: "Convex subproblem failed",
    }
    return OptimizeResult(x=z, fun=e["f"], success=status == 0, status=status, message=msgs[status], nit=nit,
                          nfev=nfev, njev=njev, nqp=qp_count["solves"], qp_iterations=qp_count["iterations"],
                          maxcv=_viol(e), kkt=kkt, multipliers=_documented(nu, lam),
                          history=history, rho=rho, trust=delta, wall_time=time.perf_counter() - t_start)
