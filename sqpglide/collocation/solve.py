"""Solve an OCP by hp-adaptive LG collocation with the sparse SCP, then verify densely."""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import OptimizeResult

from ..ocp.problem import OCP, control_at_start
from ..ocp.lowering import Lowering, autoscaled, guess_control, guess_trajectory, lower, user_guess
from ..settings import options_table
from ..ocp.verify import compare_with_nlp, dense_verify, judged, piecewise_verify, worst_violation
from ..ocp.options import preferred
from ..ocp.result import Result, as_points
from .options import CollocationOptions
from .mesh import (HP_REASONS, evaluate_polynomials, hessian_start, history_row, interval_errors,
                   mesh_solver, solve_hp, transfer, warm_start, with_points)
from .transcription import LGTranscription, interior_fractions


def graded_mesh(n_intervals: int, n_graded: int, chi: float, until: float) -> np.ndarray:
    """``n_intervals`` equal intervals, with the part before ``until`` (fraction of t_f) replaced
    by the nodes of the exponential grid of Eqs. (4.48-4.51) with ``n_graded`` nodes and spacing
    factor ``chi``: fine where the release transient needs it, uniform after.  Fractions of t_f."""
    from ..cvp.grids import exponential_grid
    uni = np.linspace(0.0, 1.0, int(n_intervals) + 1)
    if n_graded < 2:
        return uni
    exp = exponential_grid(0.0, 1.0, int(n_graded) + 1, chi)
    return np.unique(np.r_[exp[exp < until], uni[uni >= until]])


def bound_sides(pc) -> list:
    """The finite bounds of a path constraint with the sign that makes sign (v - b) its excess:
    [(lower, -1), (upper, +1)], either left out when infinite."""
    return [(b, sign) for b, sign in ((pc.lower, -1.0), (pc.upper, 1.0)) if np.isfinite(b)]


def violated_intervals(tr: LGTranscription, z, report: dict, rel_tol: float = 5e-4) -> np.ndarray:
    """Mesh intervals in which the dense re-simulation (``report`` of :func:`dense_verify`)
    violates a path constraint by more than ``rel_tol`` of its bound, with their neighbours (at
    the samples the dense check judges, :func:`sqpglide.ocp.verify.judged`)."""
    ocp = tr.ocp
    t, X, U = report["t"], report["X"], report["u"]
    bad = np.zeros(t.size, dtype=bool)
    upto = judged(ocp, t.size)
    for pc in ocp.path:
        v = pc.fun(X, U, t)
        for b, sign in bound_sides(pc):
            hit = sign * (v - b) > rel_tol * max(abs(b), pc.scale)
            hit[upto[pc.name]:] = False         # the final state of one that repeats a terminal equality
            bad |= hit
    k = tr.interval_of(t[bad], z)
    k = np.unique(np.r_[k, k - 1, k + 1])
    return k[(k >= 0) & (k < len(tr.degrees))]


#: scaled stationarity at or below which a converged collocation NLP counts as KKT-certified (the SCP
#: may also stop on a vanishing step or predicted decrease; its KKT residuals then say whether the
#: point is certified)
KKT_CERTIFIED = 1e-5


@dataclass
class CollocationResult(Result):
    """An hp collocation solve: the final mesh's NLP result, the mesh history, the dense check
    (the contract of :class:`sqpglide.ocp.result.Result`).

    Attributes
    ----------
    transcription : LGTranscription
        The final mesh's transcription.
    nlp : scipy.optimize.OptimizeResult
        The final NLP's result (its ``nit`` counts that NLP only; :attr:`nit` counts them all).
    z : ndarray
        The optimal NLP variables (scaled).
    mesh : ndarray
        Interval boundaries as fractions of t_f.
    degrees : list of int
        LG points per interval.
    errors : ndarray
        The estimated relative defect per interval of the final mesh.
    mesh_history : list of dict
        One row per solved mesh (:func:`.mesh.history_row`; ``history`` too).
    t_final : float
        The final time (``t_f``).
    verification : dict
        The dense re-simulation's report, with ``verified`` and ``resimulation``.
    wall_time : float
        Seconds the solve took.
    hp_converged : bool
        Every interval's error estimate within ``tol``, every switch on a mesh point.
    hp_reason : str
        Why the hp refinement stopped (a key of :data:`.mesh.HP_REASONS`).
    """
    transcription: LGTranscription
    nlp: OptimizeResult
    z: np.ndarray
    mesh: np.ndarray                 # interval boundaries as fractions of t_f
    degrees: list                    # LG points per interval
    errors: np.ndarray               # estimated relative defect per interval (final mesh)
    mesh_history: list               # one row per solved mesh
    t_final: float
    verification: dict               # dense_verify report of the re-simulated control
    wall_time: float
    hp_converged: bool = False       # every interval's error estimate within tol, every switch placed
    hp_reason: str = ""              # why the hp refinement stopped (a key of mesh.HP_REASONS)
    extra: dict = field(default_factory=dict)
    lowering: Lowering | None = None

    @property
    def t_f(self) -> float:
        """The final time of the NLP, in the problem's time."""
        return float(self.t_final)

    @property
    def objective(self) -> float:
        """The NLP's objective in the OCP's units."""
        return self.transcription.objective_value(self.z)

    @property
    def certificate(self) -> str | None:
        """``"kkt"`` when the last NLP converged with its scaled stationarity within
        :data:`KKT_CERTIFIED`, else None."""
        kkt = self.nlp.get("kkt")
        ok = self.nlp.success and kkt is not None and kkt["stationarity"] <= KKT_CERTIFIED
        return "kkt" if ok else None

    @property
    def verified(self) -> bool:
        """The dense re-simulation meets the path constraints and its own final time and
        objective agree with the NLP's, all within ``verify_tol`` (relative; the refinement
        rounds aim at the tighter ``feasibility_tol``)."""
        return bool(self.verification.get("verified", False))

    @property
    def mesh_converged(self) -> bool:
        """Every interval's error estimate within ``tol`` and every switch placed."""
        return bool(self.hp_converged)

    def mesh_diagnosis(self) -> str:
        """Why the mesh is not within its tolerance: the hp reason, and the largest interval
        error against the tolerance (or that the errors are within it and a switch still moved)."""
        why = HP_REASONS.get(self.hp_reason, self.hp_reason)
        worst, tol = float(np.max(self.errors, initial=0.0)), self.extra.get("hp_tol")
        if tol is None:
            return f"the hp refinement stopped before its tolerance ({why})"
        where = (f"largest interval error {worst:.1e} > tol {tol:.0e}" if worst > tol
                 else f"errors within tol {tol:.0e}, a control switch still moving")
        return f"the hp refinement stopped before its tolerance ({why}; {where})"

    @property
    def history(self) -> list:
        """One row per solved mesh (:func:`.mesh.history_row`)."""
        return list(self.mesh_history)

    @property
    def nit(self) -> int:
        """NLP iterations over every mesh and feasibility round."""
        return int(sum(h["iterations"] for h in self.mesh_history))

    @property
    def n_points(self) -> int:
        return int(sum(self.degrees))

    @property
    def n_checked_intervals(self) -> int:
        """Intervals of the final mesh with check points (path constraints between LG points)."""
        return int(sum(self.transcription.path_checks))

    def control(self, t):
        """The collocated control (each interval's Lagrange polynomial, clipped to its box),
        (len(t), n_u) (a scalar t: (n_u,))."""
        U = evaluate_polynomials(self.transcription, self.z, np.atleast_1d(t))[1]
        return as_points(t, U[:, :self.lowering.user.n_u] if self.lowering is not None else U)

    def state(self, t):
        """The collocated state, (len(t), n_x) (a scalar t: (n_x,)); the problem's states only."""
        X = evaluate_polynomials(self.transcription, self.z, np.atleast_1d(t))[0]
        n = self.lowering.n_x if self.lowering is not None else X.shape[1]
        return as_points(t, X[:, :n])


@options_table(CollocationOptions)
def solve_collocation(ocp: OCP, options: CollocationOptions | dict | None = None, *,
                      mesh: ArrayLike | None = None, u_guess: ArrayLike | Callable | None = None,
                      t_guess: float | None = None, solve: Callable | None = None,
                      callback: Callable | None = None,
                      progress: Callable[[dict], None] | None = None) -> CollocationResult:
    """hp collocation of ``ocp`` (Appendix A.2), verified by a dense re-simulation.

    Parameters
    ----------
    ocp : OCP
        The problem.
    options : CollocationOptions or dict, optional
        The settings (table below), over the problem's preferred ones (``OCP.preferred``); a
        dict is checked, an unknown name refused, nested dicts (``scp``, ``ipm``) merged.  A
        :class:`CollocationOptions` instance is taken whole.
    mesh : array_like, optional
        The initial mesh, interval boundaries as fractions of t_f (default: :func:`graded_mesh`
        of ``n_intervals``, ``n_graded``, ``chi``, ``graded_until``).
    u_guess : array_like or callable, optional
        The control held at this value (default: mid-box), or a control history ``u_guess(t)``
        (e.g. a CVP solution's), with states from one forward simulation.
    t_guess : float, optional
        The guess of a free final time.
    solve : callable, optional
        ``solve(transcription, z0) -> OptimizeResult`` on every mesh instead of ``nlp``
        (e.g. :func:`.ipopt.solve_ipopt`).
    callback : callable, optional
        Called with every SCP or interior-point iteration record.
    progress : callable, optional
        Called with each mesh's history row.

    Returns
    -------
    CollocationResult
        The final mesh's NLP result, the mesh history and the dense check
        (:class:`sqpglide.ocp.result.Result`).

    Raises
    ------
    ValueError
        A setting, a guess or the problem refused, naming it, before any work.

    Notes
    -----
    Every mesh's NLP is solved by ``nlp``: the interior point (:func:`.ipm.ipm`, with the sparse
    SCP as its fallback on a mesh where it finds no step) or the sparse SCP
    (:func:`.scp_sparse.scp_sparse`).  Refinement (:func:`.mesh.solve_hp`): until every
    interval's estimated error is below ``tol``, ``max_points`` or ``max_refinements``.  The
    optimal control is then re-simulated with step ``dense_dt`` and every path constraint
    checked; while that re-simulation violates a bound by more than ``feasibility_tol``
    (relative) and ``feasibility_refinements`` allow, the intervals where it does (and their
    neighbours) get check points (the path constraints imposed between the LG points as well,
    see :class:`.transcription.LGTranscription`); checked intervals that still violate are split
    into pieces of 3 LG points and the NLP is re-solved from the previous solution, with the
    Hessian of the Lagrangian at it (:func:`.mesh.hessian_start`).  ``warm_starts``: every solve
    after the first also starts from the previous solve's penalty and multipliers
    (:func:`.mesh.warm_start`).  Static parameters become constant states with free initial
    values (:func:`sqpglide.ocp.lowering.parameters_as_states`); scales the problem leaves unset
    are chosen along the initial guess (:func:`sqpglide.ocp.lowering.autoscaled`).

    Options
    -------
    {options}

    Examples
    --------
    >>> import sqpglide as sg
    >>> from sqpglide.problems.brachistochrone import brachistochrone_ocp, GUESS
    >>> col = sg.solve_collocation(brachistochrone_ocp(), **GUESS)
    >>> col.converged and col.verified
    True
    """
    opts = preferred(ocp, CollocationOptions, options)
    ocp.check_functions(control_at_start(ocp, u_guess))
    low = lower(ocp, normalize_time=False)
    u_guess = user_guess(low, u_guess)
    mesh = (graded_mesh(opts.n_intervals, opts.n_graded, opts.chi, opts.graded_until)
            if mesh is None else np.asarray(mesh, dtype=float))
    degs = list(np.broadcast_to(np.asarray(opts.degrees, dtype=int), (mesh.size - 1,)))
    mesh, degs = with_points(mesh, degs, interior_fractions(low.ocp))
    if low.ocp.unset_scales:
        low = replace(low, ocp=autoscaled(low.ocp, *_guess(low.ocp, u_guess, t_guess)))
    ocp = low.ocp
    tr0 = LGTranscription(ocp, mesh, degs, t_guess=t_guess)
    z0 = tr0.initial_guess(control=u_guess) if callable(u_guess) else tr0.initial_guess(u_const=u_guess)
    solve = mesh_solver(solve, opts, callback)
    t0 = time.perf_counter()
    out = solve_hp(ocp, opts, mesh=mesh, z0=z0, t_guess=t_guess, solve=solve, progress=progress)
    run = FeasibilityRounds(ocp, out, solve, opts, t_guess=t_guess, progress=progress)
    for _ in range(int(opts.feasibility_refinements)):
        if not run.round():
            break
    wall = time.perf_counter() - t0
    tr, res, ver = run.tr, run.res, run.ver
    ver.update(_settled(tr, res, ver, run.dense_dt, opts.verify_tol))
    return CollocationResult(tr, res, np.asarray(res.x), run.mesh, run.degs, run.errs, run.history,
                             tr.t_f(res.x), ver, wall,
                             hp_converged=bool(out.converged and np.max(run.errs) <= opts.tol),
                             hp_reason=str(out.reason),
                             extra={"z_start_final": run.z_start, "hp_tol": float(opts.tol)}, lowering=low)




class FeasibilityRounds:
    """The dense-violation refinement after the hp refinement (:func:`solve_collocation`): the
    current transcription, its solution and dense check, the mesh with its checked intervals,
    the mesh history; each :meth:`round` checks, splits or backs off the violating intervals and
    re-solves."""

    def __init__(self, ocp, hp, solve, opts: CollocationOptions, *, t_guess, progress):
        self.ocp, self.tr, self.res, self.mesh = ocp, hp.transcription, hp.result, hp.mesh
        self.degs, self.errs, self.history = list(hp.degrees), hp.errors, hp.history
        self.solve, self.t_guess = solve, t_guess
        self.tol, self.feasibility_tol = opts.tol, opts.feasibility_tol
        self.dense_dt, self.verify_tol = opts.dense_dt, opts.verify_tol
        self.warm_starts, self.progress = opts.warm_starts, progress
        self.ver = _verified(self.tr, self.res, self.dense_dt, self.verify_tol)
        self.z_start = None                      # the initial guess of the final mesh's solve
        self.checks = [False] * len(self.degs)

    def round(self) -> bool:
        """One round; False when the dense check passes (nothing to refine)."""
        tr, res, ver = self.tr, self.res, self.ver
        ks = violated_intervals(tr, res.x, ver, self.feasibility_tol)
        gap = np.zeros(0, dtype=int) if ver["agrees"] else deviating_intervals(tr, res.x, ver)
        if ks.size == 0 and gap.size == 0:
            return False
        # checked intervals that still violate although their own defect is within the hp
        # tolerance: the error is inherited from the intervals before, which no split of theirs
        # removes, so they are backed off instead; the others are checked or split
        held = np.array([k for k in ks if self.checks[k] and self.errs[k] <= self.tol], dtype=int)
        margins = backed_off(tr, res.x, ver, held)
        for k in gap:                        # split at once: check points do not hold a stop
            self.checks[int(k)] = True
        self.mesh, self.degs, self.checks, margins, n_new, n_split = feasibility_step(
            self.mesh, self.degs, self.checks, margins, np.union1d(np.setdiff1d(ks, held), gap))
        new_tr = LGTranscription(self.ocp, self.mesh, self.degs, t_guess=self.t_guess,
                                 path_checks=self.checks, path_margins=margins)
        z_new = transfer(tr, res.x, new_tr, "polynomials") if n_split else res.x
        self.z_start = z_new
        warm = (warm_start if self.warm_starts else hessian_start)(tr, res, new_tr, z_new)
        self.res = res = self.solve(new_tr, z_new, warm)
        self.tr = tr = new_tr
        self.errs = interval_errors(tr, res.x)
        self.ver = ver = _verified(tr, res, self.dense_dt, self.verify_tol)
        self.history.append(history_row(len(self.history), tr, res, self.errs,
                                         kind="dense-violation checks/splits", checked_intervals=int(n_new),
                                         split_intervals=int(n_split), backed_off_intervals=int(held.size),
                                         max_margin=float(np.max(margins, initial=0.0)),
                                         objective_gap=ver["objective_gap"],
                                         violations={q: {"relative": v.get("relative"), "at_t": v.get("at_t")}
                                                     for q, v in ver["violations"].items()}))
        if self.progress is not None:
            self.progress(self.history[-1])
        return True


def _guess(ocp: OCP, u_guess, t_guess):
    """The initial guess's trajectory (t, X, U) for the automatic scales: the control held at
    ``u_guess`` (or the callable), over t_guess (default: as the transcription takes it)."""
    horizon = ocp.final_time_guess() if t_guess is None else t_guess
    return guess_trajectory(ocp, guess_control(ocp, u_guess), horizon)


def _verified(tr, res, dense_dt, verify_tol) -> dict:
    """The dense re-simulation of the collocated control and its comparison with the NLP's
    final time and objective (:func:`~sqpglide.ocp.verify.compare_with_nlp`), one dict."""
    ocp = tr.ocp
    ver = dense_verify(ocp, _control(tr, res.x), dense_dt,
                       x0=tr.initial_state(res.x), t_f=tr.t_f(res.x) if ocp.free_final_time else None)
    return _against_nlp(tr, res.x, ver, verify_tol)


def _control(tr, z):
    """The collocated control of z as a function of time (the re-simulations' input)."""
    return lambda t: evaluate_polynomials(tr, z, t)[1]


def _against_nlp(tr, z, report: dict, verify_tol) -> dict:
    """A re-simulation ``report`` with its comparison with the NLP's final time and objective
    (:func:`~sqpglide.ocp.verify.compare_with_nlp`) added."""
    report.update(compare_with_nlp(tr.ocp, report, tr.objective_value(z), tr.t_f(z), verify_tol))
    return report


def _settled(tr, res, ver, dense_dt, verify_tol) -> dict:
    """``verified`` and how (``resimulation``): the open-loop re-simulation ``ver`` agrees with
    the NLP and meets every bound within ``verify_tol``; else the re-simulation restarted at every
    mesh point from the collocated state (:func:`~sqpglide.ocp.verify.piecewise_verify`) does,
    and its restart defects are within ``verify_tol`` too.  The second is for unstable systems,
    whose open-loop re-simulation amplifies the control's interpolation error over the horizon;
    its summary is kept under ``piecewise`` whichever way it ends."""
    if ver["agrees"] and worst_violation(ver) <= verify_tol:
        return {"verified": True, "resimulation": "open_loop"}
    t_mesh = np.asarray(tr.s, dtype=float) * tr.t_f(res.x)
    starts = evaluate_polynomials(tr, res.x, t_mesh)[0]
    pw = _against_nlp(tr, res.x, piecewise_verify(tr.ocp, _control(tr, res.x), t_mesh, starts, dense_dt),
                      verify_tol)
    ok = bool(pw["agrees"] and worst_violation(pw) <= verify_tol and pw["restart_defect"] <= verify_tol)
    keys = ("objective_gap", "t_f_gap", "agrees", "restart_defect", "restart_defect_at")
    summary = {k: pw[k] for k in keys}
    summary.update(worst_violation=worst_violation(pw), verified=ok)
    return {"verified": ok, "resimulation": "piecewise" if ok else "open_loop", "piecewise": summary}


def deviating_intervals(tr: LGTranscription, z, report: dict, share: float = 0.1) -> np.ndarray:
    """Mesh intervals where the dense re-simulation (``report``) departs from the collocated
    state: each interval's growth of max_s |X_dense - X_coll| / x_scale, those with at least
    ``share`` of the largest growth, plus the interval where the re-simulation stopped (when
    before the NLP's t_f) and those where the collocated state is below the stopping manifold."""
    ocp = tr.ocp
    tf = tr.t_f(z)
    t = report["t"]
    keep = t <= tf
    t, Xd = t[keep], report["X"][keep]
    Xc = evaluate_polynomials(tr, z, t)[0]
    dev = np.max(np.abs(Xd - Xc) / ocp.x_scale, axis=1)
    K = len(tr.degrees)
    k_of = tr.interval_of(t, z)
    growth = np.zeros(K)
    for k in np.unique(k_of):
        d = dev[k_of == k]
        growth[k] = d.max() - d[0]
    out = list(np.flatnonzero(growth >= share * max(growth.max(), 1e-300)))
    if ocp.stop is not None:
        if report["stopped"] and report["t_f"] < tf:
            out.append(int(tr.interval_of(report["t_f"], z)))
        out += list(np.unique(k_of[ocp.stop(Xc) < 0]))
    return np.unique(np.asarray(out, dtype=int))


def feasibility_step(mesh, degs, checks, margins, ks):
    """One round of the dense-violation refinement on intervals ``ks``: an interval without
    check points gets them; one that has them and still violates is split into pieces of 3 LG
    points (max(2, ceil(N/3)) of them, all checked, each with the interval's path margins).
    Returns (mesh, degrees, checks, margins, newly checked, split)."""
    kset = set(int(k) for k in ks)
    new_mesh, new_deg, new_chk, new_mrg = [mesh[0]], [], [], []
    n_new = n_split = 0
    for k in range(len(degs)):
        if k in kset and checks[k]:
            pieces = max(2, int(np.ceil(degs[k] / 3)))
            for j in range(1, pieces):
                new_mesh.append(mesh[k] + (mesh[k + 1] - mesh[k]) * j / pieces)
            new_deg += [3] * pieces
            new_chk += [True] * pieces
            new_mrg += [margins[k]] * pieces
            n_split += 1
        else:
            new_deg.append(degs[k])
            new_chk.append(bool(checks[k] or k in kset))
            new_mrg.append(margins[k])
            n_new += int(k in kset and not checks[k])
        new_mesh.append(mesh[k + 1])
    return np.array(new_mesh), new_deg, new_chk, np.array(new_mrg).reshape(len(new_deg), -1), n_new, n_split


#: the factor on the dense excess by which :func:`backed_off` tightens an interval's path rows
BACKOFF_FACTOR = 1.5


def backed_off(tr: LGTranscription, z, report: dict, intervals) -> np.ndarray:
    """Path margins (a back-off of Eq. 14) for the next solve: those of ``tr``, raised in each of
    ``intervals`` by ``BACKOFF_FACTOR`` times the dense re-simulation's worst excess over each
    bound there (in units of the constraint's scale).  For checked intervals whose own defect
    is small: the collocated path meets its bounds at the LG and check points, but the dense
    flight, which inherits the state error of the intervals before, does not; splitting them
    does not change that, tightening their rows by the measured excess does.  Each interval's
    neighbours are raised as much, so that the tightened solution does not ride the bound just
    beside them."""
    ocp = tr.ocp
    margins = tr.path_margins.copy()
    if np.size(intervals) == 0:
        return margins
    t, X, U = report["t"], report["X"], report["u"]
    k_of = tr.interval_of(t, z)
    K = margins.shape[0]
    held = np.asarray(intervals, dtype=int)
    upto = judged(ocp, t.size)
    for q, pc in enumerate(ocp.path):
        v = pc.fun(X, U, t)
        excess = np.zeros(t.size)
        for b, sign in bound_sides(pc):
            excess = np.maximum(excess, sign * (v - b) / pc.scale)
        excess[upto[pc.name]:] = 0.0            # the final state of one that repeats a terminal equality
        worst = np.zeros(K)                  # each interval's worst excess
        np.maximum.at(worst, k_of, excess)
        raise_by = np.zeros(K)
        raise_by[held] = BACKOFF_FACTOR * worst[held]
        # the neighbours too: the tightened solution rides the bound just beside the window
        margins[:, q] += np.maximum(raise_by, np.maximum(np.r_[0.0, raise_by[:-1]], np.r_[raise_by[1:], 0.0]))
    return margins
