"""``sqpglide reproduce``: regenerate the thesis tables (CSV/JSON), print them, plot.

Runs (by name):

* ``max_de``: the uncontrolled flight, elevator held at its upper bound;
* ``uniform_N10``, ``uniform_N15``, ``uniform_N20``: CVP on uniform grids (4.46-4.47);
* ``nonuniform_N10``, ``nonuniform_N15``, ``nonuniform_N20``: CVP on exponential
  grids (4.48-4.51) with the spacing factors of Table 4.1;
* ``nonuniform_N20_chi400`` (beyond the thesis): the exponential grid with
  chi = 400, whose 0.8 s first interval can shape the release transient;
* ``collocation``: the GPOPS stand-in (Tables 4.6/4.7): hp-adaptive LG collocation solved by
  the sparse SCP.  Initial mesh: 40 equal intervals (``--colloc-intervals``) with the first
  2 % of the horizon graded like the exponential CVP grid (chi = 1000), 4 LG points each;
  initial guess: the elevator held at 5 deg, states from that flight, t_f = its stop time
  (766 s); then ``--colloc-refinements`` hp refinements (default 1; each new mesh started from
  the previous control re-simulated) and up to 4 rounds of refinement of the intervals where the dense
  re-simulation still violates a bound by more than 2.5e-4 relative (``--colloc-splits``):
  a violating interval first gets check points (the bounds imposed between its LG points),
  one that has them and still violates is split;
* ``ground_arc`` (beyond the thesis): the range problem made well-posed, h >= 0 on the whole
  flight, h(t_f) = 0, t_f free (``range_ocp(formulation="ground_arc")``), by the collocation
  run's method and settings: the supremum of the first-crossing problem.

CVP runs: PCHIP controls (``--interp``), multiple shooting, our SQP (or SLSQP
with ``--nlp-solver slsqp``) on the identical NLP; initial guess: the elevator
held at 4 deg at every node with consistent shooting states; no continuation
or multi-start.  The thesis-grid runs impose the path constraints at the CVP
nodes (our reading of the thesis setup; with dense sampling these grids are
infeasible for the reconstructed airframe, see docs/reproduction.md); the
chi = 400 run imposes them densely (every 0.1 s in the first 20 s, every 1 s
after) and refines its samples where the dense check still finds a violation.  Every run is
verified on a dense grid (dt = 0.02 s) before it is reported.

Every run is written to the run store (``OUT/runs/<name>.json`` and ``.npz``, see
:mod:`sqpglide.runs.store`) the moment it finishes; the tables, ``reproduce.json`` and the
figures are then regenerated from the store.  ``--resume`` skips the runs whose record exists
with identical inputs.  ``--jobs N`` (default: one per core) runs N runs at a time in worker
processes, the longest first; the records do not depend on N.  SIGINT and SIGTERM stop the runs
in progress and their workers; every finished run stays.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

from ..sugv.range_problem import objective_of
from ..sugv.vehicle import get_airframe
from .config import RunConfig
from .processes import Terminated, end_with_parent, terminate_as_exception
from .report import write_report
from .runners import run
from .store import RunStore, matches
from .writers import run_summaries, write_figures, write_tables



class WorkerLost(Exception):
    """A worker process ended abruptly (killed, or out of memory): its run is lost."""


def run_inputs(name: str, af, sc, cfg: RunConfig) -> dict:
    """What decides the result of run ``name``: the airframe's parameters, the scenario, the
    solver settings (the identity of its record for ``--resume``)."""
    return {"run": name, "airframe": {"name": af.name, **af.to_dict()},
            "scenario": {"name": sc.name, "x0": [float(v) for v in sc.x0],
                         "alpha_bounds": list(sc.alpha_bounds), "Q_bounds": list(sc.Q_bounds),
                         "LF_max": sc.LF_max, "de_bounds": list(sc.de_bounds), "t_max": sc.t_max, "g": sc.g,
                         **({} if sc.wind.still else {"wind": list(sc.wind.spec)})},
            "settings": cfg.solver_inputs(name)}


#: the runs from the longest to the shortest (measured: docs/measurements.md); used only to start
#: the longest runs first when they are spread over worker processes
LONGEST_FIRST = ("ground_arc", "collocation", "nonuniform_N20_chi400", "uniform_N15", "nonuniform_N20",
                 "uniform_N20", "nonuniform_N15", "guidance", "nonuniform_N10", "uniform_N10", "max_de")


def default_jobs(n_runs: int) -> int:
    """One worker process per core this process may use, at most one per run."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:              # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, n_runs))


def run_one(name: str, af, sc, cfg: RunConfig, say) -> tuple:
    """Run ``name``; returns its :class:`~sqpglide.runs.runners.Outcome` and wall time (s)."""
    t0 = time.perf_counter()
    outcome = run(name, af, sc, cfg, progress=say)
    return outcome, time.perf_counter() - t0


#: the thread counts of the compiled libraries (BLAS, OpenMP) a spawned worker reads at import
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def single_threaded_libraries():
    """Worker processes spawned inside get one BLAS/OpenMP thread each (unless the user set the
    variables): the runs share the cores, and a BLAS that starts a thread per core in every
    worker oversubscribes them (docs/measurements.md).  The results do not depend on it."""
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    for k, v in saved.items():
        if v is None:
            os.environ[k] = "1"
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)


def _worker_init(share_cores: bool = True) -> None:
    """A worker leaves Ctrl-C to the parent, which stops the workers, ends with its parent (Linux:
    a parent killed outright takes its workers along), and, when it shares the cores with other
    workers (``share_cores``), uses one thread of the batched integrator: the runs share the
    cores, not the threads (the records do not depend on the number of threads)."""
    import numba
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    end_with_parent()
    if share_cores:
        numba.set_num_threads(1)


def _worker(job: tuple) -> tuple:
    """One run in a worker process; its progress goes to stderr, labelled with the run's name."""
    label, name, af, sc, cfg = job

    def say(msg):
        if not cfg.quiet:
            print(f"      [{name}] {msg.strip()}", file=sys.stderr, flush=True)
    if not cfg.quiet:
        print(f"{label} {name} ...", file=sys.stderr, flush=True)
    return (name, *run_one(name, af, sc, cfg, say))


def pending_runs(store: RunStore, cfg: RunConfig, af, sc, resume: bool, say) -> list[tuple]:
    """``(label, name, inputs)`` of the runs to run now: all, or with ``resume`` those without a
    record of identical inputs (the others are reported as kept; a damaged record, truncated or
    changed by hand, is named and its run is run again)."""
    todo = []
    for i, name in enumerate(cfg.names, 1):
        label, inputs = f"[{i}/{len(cfg.names)}]", run_inputs(name, af, sc, cfg)
        rec, damaged = store.read(name) if resume else (None, None)
        if damaged:
            say(f"{label} {name}: {damaged}; it is run again")
        if matches(rec, inputs):
            say(f"{label} {name}: kept (finished {rec['finished_at']})")
        else:
            todo.append((label, name, inputs))
    return todo


def execute(store: RunStore, cfg: RunConfig, af, sc, resume: bool, say) -> list[str]:
    """Run what is missing (all, or without ``resume`` everything), writing each record as it
    finishes; returns the names run now.  The runs go to ``cfg.jobs`` worker processes (by
    default one per core, :func:`run_in_workers`), one worker too: this process only waits, so a
    signal stops it at once whatever a run is doing (a native call that holds the interpreter
    included), and it ends the workers."""
    todo = pending_runs(store, cfg, af, sc, resume, say)
    if not todo:
        return []
    jobs = min(cfg.jobs, len(todo)) if cfg.jobs is not None else default_jobs(len(todo))
    return run_in_workers(store, todo, jobs, cfg, af, sc, say)


def run_in_workers(store: RunStore, todo: list[tuple], jobs: int, cfg: RunConfig, af, sc, say) -> list[str]:
    """The runs ``todo`` (from :func:`pending_runs`) on ``jobs`` worker processes, the longest
    first (with one worker in their order); this process writes each record the moment its run
    returns.  On any exception (an interrupt, a lost worker) the workers are stopped before it
    propagates."""
    if jobs > 1:
        say(f"{len(todo)} runs on {jobs} worker processes, the longest first")
    inputs = {name: inp for _, name, inp in todo}
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    # one worker: the runs in their listed order, one after the other
    order = sorted(todo, key=lambda job: rank.get(job[1], len(rank))) if jobs > 1 else todo
    others = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(jobs > 1,))
    done_now = []
    try:
        with single_threaded_libraries():
            futures = [pool.submit(_worker, (label, name, af, sc, cfg)) for label, name, _ in order]
        for fut in as_completed(futures):
            try:
                name, outcome, seconds = fut.result()
            except BrokenProcessPool:
                raise WorkerLost() from None
            done_now.append(keep(store, name, inputs[name], outcome))
            say(f"      {name} done in {seconds:.1f} s{_flags(outcome.results)}")
    except BaseException:
        stop_workers(pool, others)
        raise
    pool.shutdown()
    return done_now


def keep(store: RunStore, name: str, inputs: dict, outcome) -> str:
    """Write the record of a finished run; returns its name."""
    store.put(name, inputs, {**outcome.results, **outcome.extra}, outcome.arrays)
    return name


def stop_workers(pool: ProcessPoolExecutor, others: set) -> None:
    """Cancel the runs not started and end the runs in progress: the child processes started
    since ``others`` (the children there were before the pool) were taken, the pool's."""
    pool.shutdown(wait=False, cancel_futures=True)
    workers = [p for p in multiprocessing.active_children() if p not in others]
    for proc in workers:
        proc.terminate()
    for proc in workers:
        proc.join(5.0)


def _flags(s: dict) -> str:
    if s.get("name") in ("max_de", "guidance") or "R_h_km" not in s:
        return ""
    cert = s.get("certificate")
    if s["converged"]:
        state = f"converged ({cert})" if cert else "converged"
    elif cert and s.get("hp_converged") is False:
        state = f"certified ({cert}) on a mesh above the hp tolerance"
    else:
        state = "NOT converged"
    dense = "feasible" if s.get("feasible_dense") else "INFEASIBLE"
    return f": R_h = {s['R_h_km']:.3f} km, {state}, {dense} on the dense grid"


def draw_figures(store: RunStore, records: list[dict], cfg: RunConfig, af, sc) -> list:
    """The figures of the records (:func:`~sqpglide.runs.writers.write_figures`), drawn on as many
    worker processes as the runs had (one: in this process)."""
    jobs = cfg.jobs if cfg.jobs is not None else default_jobs(len(records))
    if jobs <= 1:
        return write_figures(store, records, store.root, af, sc)
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_worker_init) as pool:
        return write_figures(store, records, store.root, af, sc, pool=pool)


def run_reproduce(args) -> int:
    cfg = RunConfig.from_args(args)
    af, sc = get_airframe(cfg.airframe), cfg.scenario_of()
    store = RunStore(args.out)           # --out is checked before anything runs

    def say(msg):
        if not cfg.quiet:
            print(msg, file=sys.stderr, flush=True)
    try:
        with terminate_as_exception():
            execute(store, cfg, af, sc, getattr(args, "resume", False), say)
    except (KeyboardInterrupt, Terminated, WorkerLost) as exc:
        kept = [r["name"] for r in store.records() if r["name"] in cfg.names and r["status"] == "done"]
        what = ("error: a worker process ended abruptly (killed, or out of memory)"
                if isinstance(exc, WorkerLost) else "interrupted")
        print(f"sqpglide: {what}; {len(kept)} finished run(s) kept in {store.dir}"
              + (f" ({', '.join(kept)})" if kept else "")
              + "; rerun with --resume to complete the rest", file=sys.stderr)
        return {Terminated: 143, WorkerLost: 1}.get(type(exc), 130)
    records = [r for r in (store.get(n) for n in cfg.names) if r is not None]
    meta = {"airframe": af.name, "airframe_parameters": af.to_dict(), "scenario": sc.name,
            "nlp_solver": cfg.nlp_solver, "qp_solver": cfg.qp_solver, "store": str(store.dir)}
    if not sc.wind.still:           # still air: the thesis' tables, keys unchanged
        meta.update(wind=sc.wind.describe(), range_objective=objective_of(sc, None))
    written, texts = write_tables(records, store.root, meta)
    print("\n\n".join(texts))
    if cfg.figures:
        written += draw_figures(store, records, cfg, af, sc)
    written.append(write_report(records, store.root, meta, run_summaries(records)))
    say("wrote " + ", ".join(str(p) for p in written))
    return 0
