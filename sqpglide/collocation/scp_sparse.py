"""Sequential convex programming for large collocation NLPs: sparse subproblems, block Hessian.

The same convex subproblem as :func:`sqpglide.collocation.cvxpy_scp.scp` (linearized constraints with
"virtual control" slacks, L1 penalty rho, box trust region), but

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
Why not cvxpy with Parameters here: cvxpy's DPP compilation of this subproblem with
``Parameter``s holds dense (variables x parameters) coefficient tensors, whose compilation grows
with both (docs/measurements.md), so for meshes of thousands of points the subproblem is stated
directly in the form the QP solvers take.  The cvxpy-built subproblem remains the small-problem
reference (:func:`.scp.scp`), and the two agree on the problems where both run (tests).

When the current violation is below ``elastic_below`` the subproblem is first tried without
slacks (a third of the size on collocation meshes); the elastic one is the fallback.

The trust box bounds every column but the quadrature states' (:func:`trusted_columns`), and
the Hessian blocks are scaled down after steps whose ratio says the model is more curved than
the merit (:meth:`SparseSCP.adapt_curvature`).

A trial point is judged by a filter (``acceptance="filter"``, the default: it must improve on
the filter's (violation, objective) pairs in one or the other, an f-type step also decrease the
objective; :func:`.scp_core.filter_verdict`) or by the L1 merit (``"merit"``: a decrease of at
least ACCEPT_RATIO of the predicted one).  Under the filter the penalty weights only the
elastic slacks and is steered up when they keep the violation (:meth:`SparseSCP.steer_penalty`).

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
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from scipy.optimize import OptimizeResult

from ..errors import SCP_MESSAGES, Status
from ..qp import QPProblem, rows_redundant_in_box, solve_qp
from ..qp.backends import check_qp, spec
from .derivatives import block_matrix, hessian_parts, sparse_jacobian
from .scp_core import (ACCEPT_RATIO, PENALTY_RAISE, PENALTY_REACHED, Filter, TrustRegion, at_radius,
                       bound_arrays, documented, filter_verdict, internal, iteration_row, l1_violation, merit,
                       violation)
from ..settings import Settings, with_table, count, flag, one_of, option, positive


def convexify_blocks(H: np.ndarray, floor: float) -> np.ndarray:
    w, V = np.linalg.eigh(H)
    w = np.maximum(w, floor)
    return np.einsum("mij,mj,mkj->mik", V, w, V)


def convexified(parts, eig_floor):
    """The point blocks and the check-row interval blocks convexified (the interval blocks in
    one batch per block size)."""
    blocks, extra = parts
    out = [None] * len(extra)
    for size in {B.shape[0] for _, B in extra}:
        idx = [i for i, (_, B) in enumerate(extra) if B.shape[0] == size]
        for i, B in zip(idx, convexify_blocks(np.stack([extra[i][1] for i in idx]), eig_floor)):
            out[i] = (extra[i][0], B)
    return convexify_blocks(blocks, eig_floor), out


def subproblem_solver(H, g, Je, Ji, lo, hi, rho, qp_solver, qp_settings, count=None):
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
                return expanded(s0, keep, me, False, rho, Ji, cin)
        ns = 2 * me + mk
        Ie, Ik = sp.identity(me, format="csc"), sp.identity(mk, format="csc")
        qp = QPProblem(P=sp.block_diag([H, sp.csc_matrix((ns, ns))], format="csc"),
                       q=np.r_[g, np.full(ns, rho)],
                       A=sp.hstack([Je, -Ie, Ie, sp.csc_matrix((me, mk))], format="csc"), b=-ceq,
                       G=sp.hstack([-Jk, sp.csc_matrix((mk, 2 * me)), -Ik], format="csc"), h=ck,
                       lb=np.r_[lo, np.zeros(ns)], ub=np.r_[hi, np.full(ns, np.inf)])
        sol = qp_answer(qp, elastic_settings)
        return expanded(sol, keep, me, True, rho, Ji, cin)
    return solve


def expanded(sol, keep, me, elastic, rho, Ji, cin):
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
    return {"stationarity": float(np.max(np.abs(r))) / scale, "feasibility": violation(e),
            "complementarity": float(np.max(np.abs(lam * e["cin"]), initial=0.0)) / scale,
            "dual_sign": float(np.max(-lam, initial=0.0))}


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




#: the QP backend of the sparse SCP when none is named
DEFAULT_QP = "clarabel"
#: a step whose model ratio is below this gets a second-order correction (when its trial point's
#: violation is above ``soc_share`` of the current one)
SOC_RATIO = 0.75
#: the trust radius doubles after an accepted step above this ratio that the radius cut ...
GROW_RATIO = 0.5
#: ... and halves after an accepted step below this one
SHRINK_RATIO = 0.2
#: the slacks of an answer count as inactive below this (the linearization is satisfiable)
SLACK_INACTIVE = 1e-8
#: an accepted step inside the radius with a model ratio above this (a quadratic model whose
#: minimizer is d, of a merit that is linear along d, has ratio 2) scales the Hessian blocks down
#: by CURVATURE_CUT, to CURVATURE_MIN of themselves at most; a rejected step or one below
#: SHRINK_RATIO restores them (:meth:`SparseSCP.adapt_curvature`)
FLAT_RATIO, CURVATURE_CUT, CURVATURE_MIN = 1.5, 10.0, 1e-6
#: under the filter, an elastic step inside the radius that removes less than this share of the
#: violation (its slacks active) raises the penalty by PENALTY_RAISE (:meth:`SparseSCP.steer_penalty`)
PENALTY_STEER = 0.1
#: the acceptance rules of :class:`SCPOptions` (``acceptance``)
ACCEPTANCE = ("filter", "merit")


@with_table
@dataclass(frozen=True)
class SCPOptions(Settings):
    """The settings of :func:`scp_sparse`, each declared once with its meaning (a dict of them is
    checked against these fields, an unknown name refused)."""
    LABEL: ClassVar[str] = "scp options"
    rho: float = option(10.0, "the first L1 penalty", check=positive())
    rho_max: float = option(1e6, "the cap of the L1 penalty", check=positive())
    trust: float = option(1.0, "the first trust radius (inf-norm, scaled variables)", check=positive())
    trust_max: float = option(100.0, "the cap of the trust radius", check=positive())
    prox: float = option(1e-6, "the proximal term added to the block Hessian",
                         check=positive(allow_zero=True))
    eig_floor: float = option(1e-6, "the eigenvalue floor of each convexified block", check=positive())
    maxiter: int = option(300, "subproblems at most", check=count(0))
    xtol: float = option(1e-7, "step below which the run stops (stop_reason)", check=positive())
    feas_tol: float = option(1e-7, "constraint violation of a certified point", check=positive())
    kkt_tol: float = option(1e-6, "KKT residual of a certified point", check=positive())
    ftol: float = option(1e-10, "relative objective change below which the run stops", check=positive())
    qp_solver: str = option(DEFAULT_QP, "QP backend of the subproblems", check=check_qp)
    qp_settings: dict | None = option(None, "extra backend settings for the subproblems")
    elastic_below: float = option(1e-2, "the violation under which the plain subproblem is tried first",
                                  check=positive(allow_zero=True))
    soc_share: float = option(0.5, "the trial violation, as a share of the current one, above which a "
                              "poor step gets a second-order correction", check=positive())
    trust_quadrature: bool = option(False, "whether the trust region also bounds the quadrature states' "
                                    "columns (trusted_columns)", check=flag())
    acceptance: str = option("filter", "how a trial point is judged: 'filter' (it must improve on the "
                             "filter's entries in violation or objective, scp_core.filter_verdict) or "
                             "'merit' (the L1 merit decreases by ACCEPT_RATIO of its prediction)",
                             check=one_of(ACCEPTANCE))


def trusted_columns(tr, quadrature_too: bool = False) -> np.ndarray:
    """The columns the trust region bounds: all but the quadrature states' (``OCP.quadrature``)
    unless ``quadrature_too``.  A quadrature state enters its defects and continuity rows
    linearly and feeds back into nothing, so its linearization is exact and its step is set by
    the other columns' (which the radius bounds); boxing it too cut the CSTR's steps by the
    radius in the running cost alone (docs/measurements.md)."""
    trusted = np.ones(tr.n_var, dtype=bool)
    q = list(tr.ocp.quadrature)
    if q and not quadrature_too:
        lay = tr.layout
        cols = np.r_[np.asarray(lay.xcol)[:, q].ravel(), np.asarray(lay.start_cols)[:, q].ravel()]
        trusted[cols[cols >= 0]] = False
    return trusted


class SparseSCP:
    """The state of one :func:`scp_sparse` run: the point z with its evaluation, derivatives and
    multipliers, the convexified Hessian blocks, the penalty, the trust region, the history."""

    def __init__(self, tr, z0, opts: SCPOptions, callback=None, warm: dict | None = None):
        self.tr, self.o, self.callback = tr, opts, callback
        self.lb, self.ub = bound_arrays(tr)
        self.trusted = trusted_columns(tr, opts.trust_quadrature)
        self.z = np.clip(np.asarray(z0, dtype=float).copy(), self.lb, self.ub)
        self.e = tr.evaluate(self.z)
        self.n, me, mi = self.z.size, self.e["ceq"].size, self.e["cin"].size
        self.g, self.Je, self.Ji, self.info = sparse_jacobian(tr, self.z, base=self.e)
        self.nu, self.lam = np.zeros(me), np.zeros(mi)
        M = sum(tr.degrees)
        nb = tr.ocp.n_x + tr.ocp.n_u + (1 if tr.free_time else 0)
        self.parts = (np.zeros((M, nb, nb)), [])
        self.blocks, self.extra = convexified(self.parts, opts.eig_floor)
        self.rho, self.curvature = opts.rho, 1.0
        self.region = TrustRegion(float(opts.trust), opts.trust_max, GROW_RATIO, SHRINK_RATIO)
        self.trust0 = self.region.radius        # the first radius: restored after a penalty raise
        self.filter = Filter(l1_violation(self.e))
        if warm is not None:
            self.warm(warm)
        self.history, self.status, self.nit, self.reason, self.kkt = [], Status.MAXITER, 0, None, None
        self.nfev = self.njev = 1
        self.qp_count = {"solves": 0, "iterations": 0}
        self.t_start = time.perf_counter()

    def warm(self, warm: dict) -> None:
        """Start from an earlier solve: its penalty, trust radius and multipliers (the first
        Hessian)."""
        self.rho = float(warm.get("rho", self.rho))
        self.region.radius = self.trust0 = float(warm.get("trust", self.region.radius))
        if warm.get("multipliers") is not None:
            self.nu, self.lam = internal(warm["multipliers"])
            self.parts = hessian_parts(self.tr, self.z, self.nu, self.lam, self.info)
            self.blocks, self.extra = convexified(self.parts, self.o.eig_floor)

    def iteration(self, it: int) -> bool:
        """One subproblem and what follows from it; True when the run ends."""
        o, delta = self.o, self.region.radius
        H = self.model_hessian()
        radius = np.where(self.trusted, delta, np.inf)
        lo, hi = np.maximum(self.lb - self.z, -radius), np.minimum(self.ub - self.z, radius)
        solve = subproblem_solver(H, self.g, self.Je, self.Ji, lo, hi, self.rho, o.qp_solver, o.qp_settings,
                                  self.qp_count)
        sol = solve(self.e["ceq"], self.e["cin"], violation(self.e) <= o.elastic_below)
        if sol.x is None:
            self.status = Status.QP_FAILED
            return True
        d = sol.x[:self.n]
        nu_new, lam_new = sol.y, np.maximum(sol.z, 0.0)
        if self.penalty_below_multipliers(sol, nu_new, lam_new):
            return False
        phi0 = merit(self.e, self.rho)
        Hd = H @ d
        lin = {"f": self.e["f"] + self.g @ d + 0.5 * d @ Hd, "ceq": self.e["ceq"] + self.Je @ d,
               "cin": self.e["cin"] + self.Ji @ d}
        dq = -(float(self.g @ d) + 0.5 * float(d @ Hd))       # the model's objective decrease
        pred = phi0 - merit(lin, self.rho)
        step = float(np.max(np.abs(d[self.trusted]), initial=0.0))
        cv = violation(self.e)
        self.kkt = kkt_residuals(self.tr, self.z, self.g, self.Je, self.Ji, nu_new, lam_new, self.lb, self.ub,
                                 self.e)
        self.reason = stop_reason(bool(sol.ok), cv, self.kkt, step, delta, pred, phi0, feas_tol=o.feas_tol,
                                  kkt_tol=o.kkt_tol, xtol=o.xtol, ftol=o.ftol)
        if self.reason is not None:
            self.nu, self.lam = nu_new, lam_new
            self.status = Status.SUCCESS
            self.history.append(iteration_row(it, self.e["f"], cv, pred, np.nan, False, delta, step, sol.time,
                                              sol.status, qp_ok=True, stop=self.reason, **self.kkt))
            return True
        if cv > o.feas_tol and pred <= o.ftol * (1.0 + abs(phi0)) and self.rho < o.rho_max:
            # an infeasible point where the subproblem predicts no decrease of the L1 merit is a
            # minimizer of the penalty function, not of the NLP: rho is below a multiplier
            self.rho = min(PENALTY_RAISE * self.rho, o.rho_max)
            self.region.radius = max(self.region.radius, self.trust0)
            return False
        if o.acceptance == "filter" and self.steer_penalty(sol, lin, step, delta, cv):
            return False
        zt, et, ratio, soc, accepted = self.trial(solve, d, lin, dq, phi0, pred, cv)
        self.history.append(iteration_row(it, self.e["f"], cv, pred, ratio, accepted, delta, step, sol.time,
                                          sol.status, qp_ok=bool(sol.ok), soc=soc,
                                          step_at=int(np.argmax(np.abs(d))) if d.size else -1, **self.kkt))
        if self.callback is not None:
            self.callback(self.history[-1])
        self.adapt_curvature(accepted, ratio, step, delta)
        if accepted:
            self.accept(zt, et, nu_new, lam_new)
        if self.region.after_step(accepted, ratio, step):
            self.status = Status.NO_STEP
            return True
        return False

    def penalty_below_multipliers(self, sol, nu_new, lam_new) -> bool:
        """The linearization is satisfiable and a multiplier reached the penalty: the L1 merit
        needs rho above the multipliers (while slacks are active, multipliers sit at rho by
        construction and say nothing).  Raises rho and says True when so."""
        o = self.o
        mult = float(np.max(np.abs(np.r_[nu_new, lam_new]), initial=0.0))
        slack = float(np.max(sol.x[self.n:], initial=0.0))
        if mult >= PENALTY_REACHED * self.rho and slack <= SLACK_INACTIVE and self.rho < o.rho_max:
            self.rho = min(2.0 * mult + 1.0, o.rho_max)
            return True
        return False

    def steer_penalty(self, sol, lin, step, delta, cv) -> bool:
        """Under the filter the penalty only weights the elastic slacks; when they are active,
        the step is inside the radius and it removes less than PENALTY_STEER of the violation,
        the subproblem prefers objective to feasibility: the penalty is below a multiplier.
        Raises it by PENALTY_RAISE and says True (one Bryson-Denham mesh otherwise ended at an
        infeasible stationary point of the penalty function)."""
        o = self.o
        slack = float(np.max(sol.x[self.n:], initial=0.0))
        if cv <= o.feas_tol or slack <= SLACK_INACTIVE or at_radius(step, delta) or self.rho >= o.rho_max:
            return False
        theta = l1_violation(self.e)
        if theta - l1_violation(lin) >= PENALTY_STEER * theta:
            return False
        self.rho = min(PENALTY_RAISE * self.rho, o.rho_max)
        return True

    def judge(self, lin, dq, et, phi0, pred):
        """(ratio, accepted, augment) of the trial evaluation ``et`` of a step whose linearization
        is ``lin`` and whose model objective decrease is ``dq``: by the merit (ratio of actual to
        predicted merit decrease ``pred``) or by the filter (:func:`.scp_core.filter_verdict`)."""
        if self.o.acceptance == "merit":
            actual = phi0 - merit(et, self.rho)
            ratio = actual / pred if pred > 0 else (1.0 if actual >= 0 and abs(actual) < 1e-14 else -np.inf)
            return ratio, ratio > ACCEPT_RATIO, False
        theta0 = l1_violation(self.e)
        v = filter_verdict(self.filter, (theta0, self.e["f"]), (l1_violation(et), et["f"]), dq,
                           theta0 - l1_violation(lin))
        return v.ratio, v.accepted, v.augment

    def trial(self, solve, d, lin, dq, phi0, pred, cv):
        """The trial point z + d, its model ratio and verdict (:meth:`judge`), and a second-order
        correction (against the Maratos effect: the same subproblem with the constraint values of
        the trial point, c(z + d) - J d) when the step is rejected (by the merit: its ratio is
        below SOC_RATIO) and the trial's violation is above ``soc_share`` times the current one
        (a Newton-type restoration would at least halve it; on the SUGV's second mesh, steps
        along a nearly flat direction cut it by a fifth each for 18 iterations without the
        correction).  The correction is judged against the prediction of d.  Always the
        elastic form: the plain one, which must meet the corrected linearization exactly, took
        274 subproblems instead of 41 on the first SUGV mesh.  An accepted step that the filter
        takes as theta-type adds the current point to the filter.  Returns (z, evaluation,
        ratio, corrected, accepted)."""
        zt = np.clip(self.z + d, self.lb, self.ub)
        et = self.tr.evaluate(zt)
        self.nfev += 1
        ratio, accepted, augment = self.judge(lin, dq, et, phi0, pred)
        soc = False
        poor = ratio < SOC_RATIO if self.o.acceptance == "merit" else not accepted
        if poor and violation(et) > self.o.soc_share * cv:
            sol_c = solve(et["ceq"] - self.Je @ d, et["cin"] - self.Ji @ d, False)
            if sol_c.x is not None:
                zc = np.clip(self.z + sol_c.x[:self.n], self.lb, self.ub)
                ec = self.tr.evaluate(zc)
                self.nfev += 1
                verdict = self.judge(lin, dq, ec, phi0, pred)
                better = verdict[0] > ratio if self.o.acceptance == "merit" else verdict[1]
                if better:
                    zt, et, soc = zc, ec, True
                    ratio, accepted, augment = verdict
        if augment:
            self.filter.add(l1_violation(self.e), self.e["f"])
        return zt, et, ratio, soc, accepted

    def accept(self, zt, et, nu_new, lam_new) -> None:
        """Move to the accepted point: derivatives, multipliers and Hessian blocks there."""
        self.z, self.e = zt, et
        self.nu, self.lam = nu_new, lam_new
        self.g, self.Je, self.Ji, self.info = sparse_jacobian(self.tr, self.z, base=self.e)
        self.njev += 1
        self.parts = hessian_parts(self.tr, self.z, self.nu, self.lam, self.info)
        self.blocks, self.extra = convexified(self.parts, self.o.eig_floor)
        self.nit += 1

    def adapt_curvature(self, accepted: bool, ratio: float, step: float, radius: float) -> None:
        """Scale the Hessian blocks of the next subproblems (``curvature``): down by CURVATURE_CUT
        after an accepted step inside the radius whose ratio is above FLAT_RATIO (the model is
        more curved than the merit: where the dynamics are linear in a control, clipping the
        negative eigenvalue of a block that couples it with a state gives the control a
        curvature the merit does not have; on Goddard's first mesh the SCP crept by steps of
        gradient/curvature with ratio 1.97 for 130 iterations), down to CURVATURE_MIN; back to 1
        after a rejected step or a ratio below SHRINK_RATIO."""
        if accepted and ratio > FLAT_RATIO and not at_radius(step, radius):
            self.curvature = max(self.curvature / CURVATURE_CUT, CURVATURE_MIN)
        elif not accepted or ratio < SHRINK_RATIO:
            self.curvature = 1.0

    def model_hessian(self) -> sp.csc_matrix:
        """The quadratic term of the subproblem: the convexified blocks times ``curvature``,
        plus ``prox`` I."""
        return block_matrix(self.tr, self.curvature * self.blocks, self.o.prox,
                            [(c, self.curvature * B) for c, B in self.extra])

    def result(self) -> OptimizeResult:
        e = self.tr.evaluate(self.z)
        message = SCP_MESSAGES[self.status]
        if self.status == Status.SUCCESS:
            message = f"{message} (feasible; {STOP_TESTS.get(self.reason, '')})"
        return OptimizeResult(x=self.z, fun=e["f"], success=self.status == Status.SUCCESS, status=self.status,
                              message=message, nit=self.nit, nfev=self.nfev, njev=self.njev,
                              nqp=self.qp_count["solves"], qp_iterations=self.qp_count["iterations"],
                              maxcv=violation(e), kkt=self.kkt, multipliers=documented(self.nu, self.lam),
                              history=self.history, rho=self.rho, trust=self.region.radius,
                              wall_time=time.perf_counter() - self.t_start)


def scp_sparse(tr, z0, options: SCPOptions | dict | None = None, *, callback=None, warm: dict | None = None,
               **settings) -> OptimizeResult:
    """Minimize the collocation NLP of ``tr`` from z0; see the module docstring.

    ``options``: an :class:`SCPOptions` or a dict of its fields; single settings may also be given
    as keywords (``scp_sparse(tr, z0, maxiter=50, qp_solver="piqp")``).  ``callback`` is called
    with each iteration's history row.

    The result has, beside scipy's fields, ``nqp`` (QP solves: subproblems, their plain tries
    and corrections) and ``qp_iterations`` (the QP backend's iterations over all of them), a
    measure of the work that does not vary with the machine's speed, and ``status``
    (:class:`sqpglide.Status`).

    ``warm``: a start from an earlier solve (:func:`.mesh.warm_start`): ``multipliers``
    (``{"eq", "ineq"}`` on this NLP's rows) give the first Hessian, ``rho`` the penalty and
    ``trust`` the first trust radius.  Without it the first step has only the proximal term.
    """
    run = SparseSCP(tr, z0, SCPOptions.of(options, **settings), callback, warm)
    for it in range(run.o.maxiter):
        if run.iteration(it):
            break
    return run.result()
