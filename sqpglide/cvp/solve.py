"""Solve a CVP transcription with our SQP or scipy SLSQP, then verify densely."""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import OptimizeResult
from scipy.optimize import minimize as scipy_minimize

from ..ocp.lowering import Lowering, autoscaled, guess_control, guess_trajectory, lower, user_guess
from ..errors import Status
from ..ocp.options import preferred
from ..ocp.problem import OCP, checked_guess, control_at_start
from ..ocp.result import Result, as_points
from ..sqp import minimize
from ..sqp.hessian import HESSIAN_NEEDS, continuation
from ..sqp.options import SQPOptions
from ..settings import options_table
from ..ocp.verify import DENSE_TOL, compare_with_nlp, dense_verify, violation_peaks
from .graze import GrazeWatch
from .options import SLSQP_DEFAULTS, CVPOptions
from .pieces import EXPLORE, solve_on_pieces
from .transcription import CVPTranscription

#: the quasi-Newton Hessian of our SQP on CVP NLPs: partitioned SR1 over the shooting
#: intervals (each element: its shooting state and the nodal controls its interpolant reaches),
#: each element convexified (docs/reproduction.md, "5. Convergence", for the measurements)
DEFAULT_HESSIAN = "partitioned-sr1"
#: a partitioned Hessian starts from finite-difference element Hessians (one colour per
#: Jacobian, at the first accepted point)
DEFAULT_SEED = "fd"
#: and takes them again where the SQP crawls (``hessian_reseed``: over 8 accepted iterations the
#: stationarity did not halve); on the chi = 400 run of ``sqpglide reproduce`` it halves the
#: iterations (docs/measurements.md)
DEFAULT_RESEED = 8
#: and gives way to a dense BFGS at the third stall (``hessian_switch``): the SQP still crawls
#: after two re-seeds, so the elements' curvature is wrong where only their sum sees it
#: (docs/ocp.md); the chi = 400 run of ``sqpglide reproduce`` converges after its second stall
DEFAULT_SWITCH = 3


@dataclass
class CVPResult(Result):
    """A CVP solve: the NLP result, the control, and the dense verification (the contract of
    :class:`sqpglide.ocp.result.Result`).

    Attributes
    ----------
    transcription : CVPTranscription
        The NLP's transcription (of the lowered problem).
    nlp : scipy.optimize.OptimizeResult
        Our SQP's (or SLSQP's) result, counts over every piece and sample round.
    z : ndarray
        The optimal NLP variables (scaled).
    nodes : ndarray
        The node times (with a free final time: fractions of t_f).
    U : ndarray, shape (N, n_u)
        The nodal controls, physical units.
    t_s : float
        The NLP's stop (final) time on the transcription's horizon.
    verification : dict
        The dense re-simulation's report.
    wall_time : float
        Seconds the solve took.
    nlp_solver : str
        ``"sqpglide"`` or ``"slsqp"``.
    extra : dict
        ``sample_rounds`` (the refinement rounds), ``graze`` (where the iterates touched the
        stopping manifold).

    Notes
    -----
    With a free final time the transcription works on the normalized horizon s = t / t_f
    (:func:`sqpglide.ocp.lowering.time_scaled`): ``nodes`` and ``t_s`` are then fractions of t_f,
    while ``t_f``, ``control`` and the verification's ``t``/``t_f`` are in the problem's time."""
    transcription: CVPTranscription
    nlp: OptimizeResult
    z: np.ndarray
    nodes: np.ndarray
    U: np.ndarray                    # nodal controls (physical units), (N, n_u)
    t_s: float                       # stop (final) time of the NLP on the transcription's horizon
    verification: dict               # dense_verify report
    wall_time: float
    nlp_solver: str
    extra: dict = field(default_factory=dict)
    lowering: Lowering | None = None

    def control(self, t):
        """The control at times ``t`` of the problem's time, (len(t), n_u) (a scalar t: (n_u,))."""
        u = self.transcription.control(self.z)
        s = np.asarray(t, dtype=float)
        if self.lowering is not None and self.lowering.tf_col is not None:
            s = s / self.t_f
        n_u = self.transcription.ocp.n_u
        U = np.asarray(u(np.atleast_1d(s)), dtype=float).reshape(np.size(s), n_u)
        return as_points(t, U[:, :self.lowering.user.n_u] if self.lowering is not None else U)

    def state(self, t):
        """The state of the dense re-simulation at times ``t`` (linear between its steps),
        (len(t), n_x) (a scalar t: (n_x,)); the problem's states only."""
        ver = self.verification
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        X = np.asarray(ver["X"])
        n = self.lowering.n_x if self.lowering is not None else X.shape[1]
        out = np.column_stack([np.interp(tt, ver["t"], X[:, i]) for i in range(n)])
        return as_points(t, out)

    @property
    def t_f(self) -> float:
        """The NLP's final time (its stop time, or the free final time), in the problem's time."""
        if self.lowering is None:
            return float(self.t_s)
        return self.lowering.t_f(self.transcription.evaluate(self.z)["x_f"], self.t_s)

    @property
    def objective(self) -> float:
        """The NLP's objective in the OCP's units."""
        return float(self.verification["objective_nlp"])

    @property
    def certificate(self) -> str | None:
        """``"kkt"`` or ``"nonsmooth"`` (PCHIP kinks) from our SQP; None for SLSQP."""
        return self.nlp.get("certificate")

    @property
    def verified(self) -> bool:
        """The dense re-simulation agrees with the NLP (final time, objective, the stop) and
        meets every path constraint within :data:`sqpglide.ocp.verify.DENSE_TOL` (relative)."""
        return bool(self.verification.get("agrees", False) and path_feasible(self.verification))

    @property
    def nit(self) -> int:
        """SQP iterations over every piece and sample-refinement round."""
        return int(self.nlp.get("nit", 0))


def on_horizon(options: CVPOptions, low: Lowering) -> CVPOptions:
    """``options`` with their time spans on the transcription's horizon (:meth:`Lowering.span`)."""
    return replace(options, **{name: low.span(getattr(options, name)) for name in SPANS})


#: the settings of :class:`CVPOptions` that are spans of the problem's time
SPANS = ("dt_max", "sample_dt", "dense_window", "dense_dt")


@options_table(CVPOptions)
def solve_cvp(ocp: OCP, nodes: ArrayLike | int, options: CVPOptions | dict | None = None, *,
              u_guess: ArrayLike | None = None, z0: ArrayLike | None = None, t_guess: float | None = None,
              callback: Callable | None = None, progress: Callable[[str], None] | None = None) -> CVPResult:
    """Transcribe ``ocp`` on ``nodes`` by CVP, solve, and re-simulate densely.

    Parameters
    ----------
    ocp : OCP
        The problem.
    nodes : array_like or int
        Node times spanning [0, t_max], or an integer N for N uniform nodes; with a free final
        time (``final_time=(lo, hi)``) fractions of t_f spanning [0, 1] (the transcription works
        on s = t / t_f).
    options : CVPOptions or dict, optional
        The settings (table below), over the problem's preferred ones (``OCP.preferred``); a
        dict is checked, an unknown name refused.  A :class:`CVPOptions` instance is taken whole.
    u_guess : array_like, optional
        Nodal controls of the initial guess, a constant or (N, n_u) values (default: the middle
        of the control box), with shooting states from one forward simulation.
    z0 : array_like, optional
        The initial guess as the NLP's scaled variables instead.
    t_guess : float, optional
        The guess of a free final time (default: the middle of its interval).
    callback : callable, optional
        Called after every accepted SQP step (``minimize``'s convention; True or StopIteration stops).
    progress : callable, optional
        Called with one line of text per stage (pieces, sample refinement rounds).

    Returns
    -------
    CVPResult
        The NLP result, the control and the dense verification (:class:`sqpglide.results.Result`).

    Raises
    ------
    ValueError
        A setting, a guess or the problem refused, naming it, before any work.

    Notes
    -----
    Static parameters and free initial states are variables of the NLP; boundary constraints are
    rows.  Scales the problem leaves unset are chosen along the initial guess
    (:func:`sqpglide.ocp.lowering.autoscaled`).  Our SQP uses the partitioned SR1 Hessian over
    :meth:`CVPTranscription.elements`, seeded with finite-difference element Hessians at the start
    and again where it crawls, and replaced by a dense BFGS when it still crawls after two re-seeds
    (:func:`sqp_options`), unless ``options.sqp`` names another.  With PCHIP controls it solves
    piece by piece (:func:`sqpglide.cvp.pieces.solve_on_pieces`).

    Sample refinement (an exchange method for the semi-infinite path constraints): when the
    converged optimum violates a path bound on the dense re-simulation by more than
    :data:`sqpglide.ocp.verify.DENSE_TOL` (relative), the local maxima of the violation become
    additional samples (:func:`sqpglide.ocp.verify.violation_peaks`) and the NLP is solved again
    from the optimum, for at most ``sample_rounds`` rounds; the result's ``extra["sample_rounds"]``
    lists them, its iteration counts cover all of them.  With a stop, ``graze_stop`` ends the SQP
    where its iterates approach a touch of the stopping manifold, the sign that the first-crossing
    problem has no maximizer (:class:`sqpglide.cvp.graze.GrazeWatch`): the result is then not
    converged and ``extra["graze"]`` holds the iteration, the touch time and the dip's depth.

    Options
    -------
    {options}

    Examples
    --------
    >>> import sqpglide as sg
    >>> from sqpglide.problems.brachistochrone import brachistochrone_ocp, GUESS
    >>> res = sg.solve_cvp(brachistochrone_ocp(), 11, {"kind": "linear"}, **GUESS)
    >>> res.converged and res.verified
    True
    """
    opts = preferred(ocp, CVPOptions, options)
    if ocp.interior_times and ocp.quadrature:
        raise ValueError("OCP.interior_times: solve_cvp reads the states at the interior times from its "
                         "shooting states, which leave out quadrature states (solve_collocation takes both)")
    if z0 is None:
        ocp.check_functions(control_at_start(ocp, u_guess))
    low = lower(ocp, normalize_time=True, t_guess=t_guess)
    u_guess = user_guess(low, u_guess)
    nodes = node_grid(nodes, low.ocp.t_max)
    if low.ocp.interior_times:                      # each interior time a (shooting) node
        nodes = np.union1d(nodes, low.ocp.interior_times)
    u_guess = nodal_guess(low.ocp, u_guess, z0, nodes)
    if low.ocp.unset_scales and z0 is None:
        low = replace(low, ocp=autoscaled(low.ocp, *guess_trajectory(low.ocp, guess_control(low.ocp, u_guess,
                                                                                            nodes))))
    lowered = on_horizon(opts, low)
    first = {} if opts.extra_samples is None else extra_samples_by_name(low.ocp, opts.extra_samples)

    def transcription(extra=None) -> CVPTranscription:
        merged = {k: np.union1d(first.get(k, np.zeros(0)), (extra or {}).get(k, np.zeros(0)))
                  for k in set(first) | set(extra or {})}
        return CVPTranscription(low.ocp, nodes, lowered, extra_samples=merged)

    def run(tr: CVPTranscription, z, warm: dict | None = None) -> CVPResult:
        t0 = time.perf_counter()
        watch = GrazeWatch(tr, callback) if opts.graze_stop and tr.ocp.stop is not None else None
        cb = callback if watch is None else watch
        if opts.nlp_solver == "sqpglide":
            sqp = sqp_options(tr, {**opts.sqp_given(), **(warm or {})})
            res = solve_sqpglide(tr, z, opts.qp_solver, sqp, cb, progress, explore=0 if warm else EXPLORE)
        else:
            res = solve_slsqp(tr, z, opts.sqp_given(), cb)
        result = verified_result(tr, res, low, lowered.dense_dt, time.perf_counter() - t0, opts.nlp_solver)
        if watch is not None and watch.found is not None:
            res.message = watch.message()
            result.extra["graze"] = watch.found
        result.extra["sensitivities"] = sensitivities_report(tr)
        return result
    tr = transcription()
    if z0 is None:
        z0 = tr.initial_guess(np.asarray(u_guess, dtype=float).reshape(tr.nodes.size, low.ocp.n_u))
    rounds = (SAMPLE_ROUNDS if opts.samples == "dense" else 0) if opts.sample_rounds is None \
        else int(opts.sample_rounds)
    known = [pc.name for pc in low.ocp.path]
    names = known if opts.refine is None else list(opts.refine)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"cvp options: refine: no path constraint named {', '.join(map(repr, unknown))}")
    return refine_samples(run(tr, z0), transcription, run, rounds, names, progress)




def sensitivities_report(tr: CVPTranscription) -> dict:
    """How the NLP's first derivatives were obtained: ``kind`` (``"fd"`` or ``"exact"``) and, for
    exact ones, per function of the problem the method (:class:`sqpglide.ocp.tangents.Tangents`:
    analytic, complex step or central differences) and the flight's (the problem's tangent
    integrator, ``"analytic"``, or the generic tangent RK4)."""
    return {"kind": tr.sensitivities,
            "methods": dict(tr.tangents.methods) if tr.sensitivities == "exact" else None}


def extra_samples_by_name(ocp: OCP, extra) -> dict:
    """``extra_samples`` of :func:`solve_cvp` as a mapping from path-constraint names to times:
    a mapping as it is, a sequence of times for every path constraint."""
    if isinstance(extra, dict):
        return {k: np.asarray(v, dtype=float).ravel() for k, v in extra.items()}
    times = np.asarray(extra, dtype=float).ravel()
    return {pc.name: times for pc in ocp.path}


#: rounds of sample refinement of a densely sampled CVP by default
SAMPLE_ROUNDS = 4
#: a local maximum of the dense violation joins the samples when it exceeds this share of
#: DENSE_TOL (so that the refined optimum meets DENSE_TOL with room for the re-simulation's
#: finer steps)
PEAK_SHARE = 0.1


def path_feasible(report: dict, tol: float = DENSE_TOL, names=None) -> bool:
    """Every path constraint of a dense report (those in ``names``, default all) within ``tol``
    relative (the boundary and interior-time rows are checked by the NLP at its own states)."""
    return all(v["relative"] <= tol for name, v in report["violations"].items()
               if not name.startswith(("boundary:", "interior:")) and (names is None or name in names))


def refine_samples(result: CVPResult, transcription, run, rounds: int, names, progress=None) -> CVPResult:
    """Sample refinement (see :func:`solve_cvp`) of the path constraints ``names``:
    ``transcription(extra_samples)`` builds the NLP with more samples, ``run(tr, z0, warm)``
    solves and verifies it."""
    log = [_round_row(0, result, 0, result.nlp.nit, names)]
    extra = {name: np.zeros(0) for name in names}
    total = result.wall_time
    for k in range(1, rounds + 1):
        if not result.nlp.success or path_feasible(result.verification, names=names):
            break
        ver = result.verification
        peaks = violation_peaks(result.transcription.ocp, ver, PEAK_SHARE * DENSE_TOL,
                                t=ver["t_transcription"], names=names)
        new = {name: times[~np.isin(times, extra[name])] for name, times in peaks.items()}
        added = sum(v.size for v in new.values())
        if added == 0:
            break
        extra = {name: np.union1d(extra[name], new.get(name, np.zeros(0))) for name in names}
        if progress is not None:
            progress(f"      sample refinement {k}: {added} samples added at the dense violation peaks")
        previous = result.nlp
        result = run(transcription(extra), result.z, warm_start(previous))
        total += result.wall_time
        log.append(_round_row(k, result, added, result.nlp.nit, names))
        _add_counts(result.nlp, previous)
    result.wall_time = total
    result.extra["sample_rounds"] = log
    return result


def warm_start(nlp) -> dict:
    """Our SQP's options that continue from an earlier result ``nlp``: its Hessian approximation
    (when it learns from steps), and no exploration before the pieces (empty for SLSQP)."""
    return continuation(nlp.get("quasi_newton"))


def _round_row(k: int, result: CVPResult, added: int, iterations: int, names) -> dict:
    ver = result.verification
    worst = max((v["relative"] for n, v in ver["violations"].items() if n in names), default=0.0)
    return {"round": k, "samples_added": added, "constraint_rows": int(result.transcription.m_ineq),
            "iterations": int(iterations), "certificate": result.nlp.get("certificate"),
            "max_violation_relative": float(worst), "dense_feasible": bool(path_feasible(ver, names=names))}


def _add_counts(nlp, previous) -> None:
    """The counts and the history of the earlier rounds added to the last round's result."""
    for key in ("nit", "nfev", "njev"):
        if key in previous and key in nlp:
            nlp[key] = nlp[key] + previous[key]
    if "history" in previous and "history" in nlp:
        nlp.history = list(previous.history) + list(nlp.history)


def node_grid(nodes, t_max: float) -> np.ndarray:
    """The node times: as given, or N uniform nodes on [0, t_max] for an integer N."""
    if isinstance(nodes, (int, np.integer)):
        if nodes < 2:
            raise ValueError(f"nodes: at least 2, got {nodes}")
        nodes = np.linspace(0.0, t_max, int(nodes))
    return np.asarray(nodes, dtype=float)


def nodal_guess(ocp: OCP, u_guess, z0, nodes):
    """Nodal controls (N, n_u) of the guess: ``u_guess`` (a constant or nodal values), else the
    middle of the control box; None when the start is ``z0``."""
    if u_guess is None and z0 is None:
        u_guess = ocp.default_control()
    if u_guess is None:
        return None
    u_guess = checked_guess(ocp, u_guess, nodes.size)
    return np.tile(u_guess, (nodes.size, 1)) if u_guess.shape[0] == 1 else u_guess


#: a CVP NLP with at least this many inequality rows (densely sampled path constraints) solves
#: its QPs on a working set of them (``qp_rows="working_set"``)
WORKING_SET_ROWS = 1000


def sqp_options(tr: CVPTranscription, opts: dict) -> dict:
    """Our SQP's options on a CVP NLP: the given ones, with the Hessian defaults (the partitioned
    SR1 for multiple shooting, dense BFGS for single shooting; seeded and re-seeded), the QPs on
    a working set of the rows for a densely sampled NLP (:data:`WORKING_SET_ROWS`), and the
    structure the Hessian needs (:data:`sqpglide.sqp.hessian.HESSIAN_NEEDS`) from the
    transcription."""
    opts = dict(opts)
    if "qp_rows" not in opts and tr.m_ineq >= WORKING_SET_ROWS:
        opts["qp_rows"] = "working_set"
    if "hessian" not in opts:
        # single shooting has no state blocks: one dense matrix over the controls
        opts["hessian"] = DEFAULT_HESSIAN if tr.M > 1 else "bfgs"
    if opts["hessian"].startswith("partitioned") and "hessian_seed" not in opts:
        opts["hessian_seed"] = DEFAULT_SEED
    if opts.get("hessian_seed") == "fd" and "hessian_reseed" not in opts:
        opts["hessian_reseed"] = DEFAULT_RESEED
        opts.setdefault("hessian_switch", DEFAULT_SWITCH)
    structure = {"blocks": tr.blocks, "elements": lambda: tr.elements}
    for need in HESSIAN_NEEDS.get(opts["hessian"], ()):
        if opts.get(need) is None:
            opts[need] = structure[need]()
    return opts


def solve_sqpglide(tr: CVPTranscription, z0, qp_solver: str, opts: dict, callback,
                   progress, explore: int = EXPLORE) -> OptimizeResult:
    """Our SQP on the NLP: piece by piece for PCHIP controls (after ``explore`` iterations on
    PCHIP itself), else in one solve."""
    if tr.kind == "pchip":
        res = solve_on_pieces(tr, z0, qp_solver=qp_solver, options=opts, callback=callback, progress=progress,
                              explore=explore)
    else:
        nlp = tr.nlp(sparse=bool(SQPOptions.of(opts).sparse))
        res = minimize(nlp["fun"], z0, jac=nlp["jac"], bounds=nlp["bounds"], constraints=nlp["constraints"],
                       qp_solver=qp_solver, options=opts, callback=callback)
        res.certificate = "kkt" if res.success else None
    res.hessian = opts["hessian"]
    return res


def solve_slsqp(tr: CVPTranscription, z0, opts: dict, callback) -> OptimizeResult:
    """scipy's SLSQP on the same NLP (no certificate, no history)."""
    nlp = tr.nlp()
    sl = {**SLSQP_DEFAULTS, **opts}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = scipy_minimize(nlp["fun"], z0, jac=nlp["jac"], bounds=nlp["bounds"],
                             constraints=nlp["constraints"], method="SLSQP", options=sl, callback=callback)
    e = tr.evaluate(res.x)
    res.maxcv = float(max(np.max(np.abs(e["ceq"]), initial=0.0), np.max(-e["cin"], initial=0.0)))
    res.kkt, res.history, res.certificate = None, [], None
    res.slsqp_status = int(res.status)           # scipy's code; ``status`` is a Status like every result's
    res.status = Status.SUCCESS if res.success else Status.MAXITER if res.status == 9 else Status.NO_STEP
    return res


def verified_result(tr: CVPTranscription, res, low: Lowering, dense_dt, wall: float,
                    nlp_solver: str) -> CVPResult:
    """The result with its dense re-simulation, compared with the NLP's stop and objective (in
    the problem's units)."""
    ocp = low.ocp
    U, _ = tr.split(res.x)
    ev = tr.evaluate(res.x)
    ver = dense_verify(ocp, tr.control(res.x), dense_dt, x0=tr.initial_state(res.x))
    ver["t_transcription"] = ver["t"]
    ver["t"] = low.times(ver["t"], ver["x_f"])
    ver["t_f"] = ver["t_s"] = low.t_f(ver["x_f"], ver["t_f"])
    ver.update(compare_with_nlp(ocp, ver, tr.objective_value(res.x),
                                low.t_f(ev["x_f"], ev["t_s"])))
    return CVPResult(tr, res, np.asarray(res.x), tr.nodes, U, ev["t_s"], ver, wall, nlp_solver, lowering=low)

