"""``sqpglide sweep SPEC.toml``: a list or grid of tasks on Dask distributed, into a run store.

A task is one member of the airframe family (its (k, CD0), refitted to the thesis' uncontrolled
flight by :func:`sqpglide.sugv.calibration.family_member`) and the runs to fly with it (the runners of
``sqpglide reproduce``).  Tasks run on a ``LocalCluster`` of worker processes, or on an existing
cluster (``--scheduler ADDRESS``).  Workers return their record; the client writes it at once
and atomically (:class:`RunStore`, one record per task, named by the task id), so a task whose
worker was lost and that Dask therefore runs again still ends as exactly one record, and
``--resume`` runs only the tasks without a finished record of identical inputs.

The spec (TOML)::

    [sweep]
    name = "family_small"
    runs = ["max_de", "nonuniform_N10", "guidance"]   # run names of sqpglide reproduce
    scenario = "thesis"                                 # optional
    time_limit = 600                                    # optional: seconds per task
    [settings]                                          # optional, as the reproduce options
    maxiter = 200
    [grid]                                              # a grid: every combination ...
    k = [0.089, 0.12]
    CD0 = [0.0, 0.005]
    [[tasks]]                                           # ... and/or listed tasks
    k = 0.165
    CD0 = 0.014
"""
from __future__ import annotations

import itertools
import math
import re
import sys
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import InputError
from .config import RUN_NAMES, SWEEP_SETTINGS, RunConfig, setting_choices
from .processes import signals_deferred
from .runners import diagnosis
from .store import RunStore, check_writable, matches, now_utc

#: a member whose refit misses any of the seven published numbers by more than this (relative)
#: is reported as failed: it is not a member of the family
CALIBRATION_TOL = 1e-3
#: what a spec's [settings] may set: the run options of ``sqpglide reproduce`` marked for sweeps
SETTINGS = SWEEP_SETTINGS


@dataclass(frozen=True)
class Task:
    """One task: an airframe (a family member (k, CD0), refitted on the worker, or the spec's
    ``airframe`` when k and CD0 are None), the runs to fly, and its run settings (the spec's
    common [settings] with the task's own on top; ``own`` names the task's own)."""
    k: float | None
    CD0: float | None
    runs: tuple
    scenario: str = "thesis"
    settings: dict = field(default_factory=dict)
    airframe: str = "reference"
    own: tuple = ()

    @property
    def member(self) -> bool:
        return self.k is not None

    @property
    def id(self) -> str:
        parts = [f"k{self.k:.5g}_CD0{self.CD0:.5g}"] if self.member else []
        parts += [f"{key}-{_safe(self.settings[key])}" for key in sorted(self.own)]
        return "_".join(parts) or "task"

    def inputs(self) -> dict:
        out = {"k": self.k, "CD0": self.CD0, "runs": list(self.runs), "scenario": self.scenario,
               "settings": dict(sorted(self.settings.items())), "calibration_tol": CALIBRATION_TOL}
        if not self.member:
            out["airframe"] = self.airframe
        return out


def _safe(value) -> str:
    """A setting's value as part of a file name."""
    return re.sub(r"[^A-Za-z0-9.=+-]", "_", Path(str(value)).name if isinstance(value, str) else str(value))


def task_fields(task: Task) -> dict:
    """A task as JSON-able fields (:func:`task_from_fields` reads them back)."""
    return asdict(task)


def task_from_fields(fields: dict) -> Task:
    return Task(**{**fields, "runs": tuple(fields["runs"]), "own": tuple(fields["own"])})


@dataclass
class Spec:
    name: str
    tasks: list
    figure: str | None = None
    time_limit: float | None = None


#: the figures a spec may name (``[sweep] figure``), written beside sweep.csv
FIGURES = ("family_map", "multistart", "solver_matrix", "wind_range", "guidance_wind")


def _number(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
        raise InputError(f"{where}: expected a finite number >= 0, got {v!r}")
    return float(v)


def load_spec(path) -> Spec:
    """Read and check a sweep spec; every problem is one InputError naming the field."""
    data = _read_toml(path)
    unknown = set(data) - {"sweep", "settings", "grid", "tasks"}
    if unknown:
        raise InputError(f"spec: unknown table(s) {', '.join(sorted(unknown))} "
                         "(allowed: sweep, settings, grid, tasks)")
    sw = _sweep_table(data.get("sweep"))
    common = _settings(data.get("settings", {}), "settings", sw)
    entries = _grid_entries(data.get("grid"), sw) + _listed_entries(data.get("tasks", []), sw)
    if not entries:
        raise InputError("spec: no tasks (give a [grid] or [[tasks]])")
    unique = {}
    for member, own in entries:
        k, c = member if member is not None else (None, None)
        t = Task(k, c, tuple(sw["runs"]), sw["scenario"], {**common, **own}, sw["airframe"],
                 tuple(sorted(own)))
        unique.setdefault(t.id, t)
    return Spec(str(sw.get("name", Path(path).stem)), list(unique.values()), sw.get("figure"),
                time_limit(sw.get("time_limit"), "sweep.time_limit"))


def time_limit(value, where: str) -> float | None:
    """A task's time limit in seconds: None, or a finite number > 0 (InputError naming ``where``)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value <= 0:
        raise InputError(f"{where}: expected a number of seconds > 0, got {value!r}")
    return float(value)


def _read_toml(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"spec: {path} is not a file")
    try:
        return tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"spec: {path} is not valid TOML ({exc})") from None


SWEEP_KEYS = ("name", "runs", "scenario", "airframe", "figure", "time_limit")


def _sweep_table(sw) -> dict:
    """The [sweep] table: run names, scenario, airframe, figure, checked."""
    if not isinstance(sw, dict):
        raise InputError("sweep: the spec needs a [sweep] table with 'runs'")
    bad = set(sw) - set(SWEEP_KEYS)
    if bad:
        raise InputError(f"sweep.{sorted(bad)[0]}: unknown key (allowed: {', '.join(SWEEP_KEYS)})")
    runs = sw.get("runs")
    if not isinstance(runs, list) or not runs or not all(isinstance(r, str) for r in runs):
        raise InputError("sweep.runs: expected a non-empty list of run names")
    for r in runs:
        if r not in RUN_NAMES:
            raise InputError(f"sweep.runs: unknown run name {r!r} (choose from {', '.join(RUN_NAMES)})")
    for key, default in (("scenario", "thesis"), ("airframe", "reference")):
        if not isinstance(sw.setdefault(key, default), str):
            raise InputError(f"sweep.{key}: expected a name or a file, got {sw[key]!r}")
    if sw.get("figure") is not None and sw["figure"] not in FIGURES:
        raise InputError(f"sweep.figure: {sw['figure']!r} is not a sweep figure "
                         f"(choose from {', '.join(FIGURES)})")
    return sw


def _settings(settings, where: str, sw) -> dict:
    """Run settings of a table, each checked by the same :meth:`RunConfig.validate` as
    ``reproduce``; errors name ``where.field``."""
    if not isinstance(settings, dict):
        raise InputError(f"{where}: expected a table")
    for key in settings:
        if key not in SETTINGS:
            raise InputError(f"{where}.{key}: unknown setting (allowed: {', '.join(SETTINGS)})")
    try:
        RunConfig(names=tuple(sw["runs"]), scenario=sw["scenario"], **settings).validate()
    except InputError as exc:
        option, _, rest = str(exc).partition(":")
        raise InputError(f"{where}.{option.lstrip('-').replace('-', '_')}:{rest}") from None
    return dict(settings)


def _member(entry: dict, where: str):
    """(k, CD0) of a grid point or a task, or None for the spec's airframe."""
    has = [key in entry for key in ("k", "CD0")]
    if any(has) and not all(has):
        raise InputError(f"{where}: a family member needs both 'k' and 'CD0'")
    if not all(has):
        return None
    return _number(entry["k"], f"{where}.k"), _number(entry["CD0"], f"{where}.CD0")


def grid_values(key: str, values) -> list:
    """A grid axis: a non-empty list; ``"all"`` for every choice of a setting (every installed
    QP backend, every Hessian, ...); an integer n for ``seed``: the seeds 0 .. n-1."""
    if values == "all" and key in SETTINGS:
        choices = setting_choices(key)
        if choices is None:
            raise InputError(f"grid.{key}: 'all' is only for a setting with choices")
        return list(choices)
    if key == "seed" and isinstance(values, int) and not isinstance(values, bool) and values >= 1:
        return list(range(values))
    if not isinstance(values, list) or not values:
        raise InputError(f"grid.{key}: expected a non-empty list" + (" or 'all'" if key in SETTINGS else ""))
    return values


def _grid_entries(grid, sw) -> list:
    """Every combination of a [grid] table's axes: (member or None, own settings)."""
    if grid is None:
        return []
    if not isinstance(grid, dict) or not grid:
        raise InputError("grid: expected a table of lists")
    for key in grid:
        if key not in ("k", "CD0") and key not in SETTINGS:
            raise InputError(f"grid.{key}: unknown setting (allowed: k, CD0, {', '.join(SETTINGS)})")
    axes = {key: grid_values(key, v) for key, v in grid.items()}
    out = []
    for combo in itertools.product(*axes.values()):
        entry = dict(zip(axes, combo))
        member = _member(entry, "grid")
        own = {k: v for k, v in entry.items() if k not in ("k", "CD0")}
        out.append((member, _settings(own, "grid", sw)))
    return out


def _listed_entries(tasks, sw) -> list:
    """Each [[tasks]] entry: (member or None, own settings)."""
    out = []
    for i, t in enumerate(tasks):
        if not isinstance(t, dict) or not t:
            raise InputError(f"tasks[{i}]: expected a table of k, CD0 and run settings")
        member = _member(t, f"tasks[{i}]")
        own = {k: v for k, v in t.items() if k not in ("k", "CD0")}
        out.append((member, _settings(own, f"tasks[{i}]", sw)))
    return out


def run_task(task: Task) -> dict:
    """One task on a worker: the refitted member and its runs.  Never raises: a failure is a
    record with ``status`` "failed" and the error line."""
    t0 = time.perf_counter()
    out = {"task": task.id, "k": task.k, "CD0": task.CD0, "settings": dict(task.settings)}
    try:
        from ..sugv.vehicle import get_airframe
        from .runners import run
        from .writers import BULKY
        af = _member_airframe(task, out) if task.member else get_airframe(task.airframe)
        cfg = RunConfig(names=task.runs, scenario=task.scenario, figures=False, quiet=True, **task.settings)
        sc = cfg.scenario_of()
        out["results"] = {}
        for name in task.runs:
            res = run(name, af, sc, cfg).results
            out["results"][name] = {k: v for k, v in res.items() if k not in BULKY}
        out["status"] = "done"
    except Exception as exc:          # the error line goes into the record
        out["status"] = "failed"
        out["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def execute_task(task: Task, limit: float | None) -> dict:
    """What a worker runs: the task in this process (no limit), or in a process of its own that
    its time limit can end (:func:`sqpglide.runs.processes.run_task_limited`)."""
    if limit is None:
        return run_task(task)
    from .processes import run_task_limited
    return run_task_limited(task, limit)


#: the statuses of the records ``--resume`` keeps, without and with ``--retry-failed``
KEPT_ON_RESUME = ("done", "time limit")
KEPT_ON_RETRY = ("done",)


def _member_airframe(task: Task, out: dict):
    """The family member (k, CD0) refitted to the thesis' uncontrolled flight; its residuals go
    into ``out``; a refit that misses is not a member (ValueError)."""
    from ..sugv.calibration import TARGET_KEYS, family_member
    fit = family_member(task.k, task.CD0)
    worst = int(abs(fit.residuals).argmax())
    out["calibration"] = {"residuals": dict(zip(TARGET_KEYS, map(float, fit.residuals))), "nfev": fit.nfev}
    out["airframe"] = fit.airframe.to_dict()
    if abs(fit.residuals[worst]) > CALIBRATION_TOL:
        raise ValueError(f"calibration: the refit misses {TARGET_KEYS[worst]} of the uncontrolled flight "
                         f"by {fit.residuals[worst]:+.1e} (relative): not a member of the family")
    return fit.airframe


def _bar(done: int, total: int, failed: int, t0: float, width: int = 30) -> str:
    filled = int(width * done / max(total, 1))
    return (f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} tasks"
            + (f", {failed} failed" if failed else "") + f", {time.perf_counter() - t0:.0f} s")


def connect(scheduler: str | None, workers: int):
    """A Dask client: on ``scheduler`` (one-line InputError when it cannot be reached) or on a new
    LocalCluster of ``workers`` single-threaded worker processes."""
    from distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout="5s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler: cannot reach {scheduler} ({type(exc).__name__})") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster), cluster


def run_sweep(spec_path, out, resume: bool = False, workers: int = 2, scheduler: str | None = None,
              progress=sys.stderr, time_limit_s: float | None = None, retry_failed: bool = False) -> dict:
    """Run the spec's tasks (with ``resume`` those without a record of identical inputs that is
    "done" or, unless ``retry_failed``, "time limit"); write every record as it arrives and
    ``DIR/sweep.json`` at the end.  ``time_limit_s`` (seconds per task) overrides the spec's
    ``time_limit``.  Returns the sweep.json content."""
    spec = load_spec(spec_path)
    limit = time_limit(time_limit_s, "--time-limit") if time_limit_s is not None else spec.time_limit
    if not (isinstance(workers, int) and workers >= 1):
        raise InputError(f"--workers: must be at least 1, got {workers}")
    out = check_writable(out, create=False)      # nothing is written before the scheduler answers
    client, cluster = connect(scheduler, workers)
    try:
        store = RunStore(out)
        kept = KEPT_ON_RETRY if retry_failed else KEPT_ON_RESUME
        found = {t.id: store.read(t.id) if resume else (None, None) for t in spec.tasks}
        todo = [t for t in spec.tasks if not matches(found[t.id][0], t.inputs(), kept)]
        if progress is not None:
            for t in todo:
                if found[t.id][1]:
                    progress.write(f"{found[t.id][1]}; the task is run again\n")
        t0 = time.perf_counter()
        failed = 0
        if progress is not None:
            progress.write(f"sweep {spec.name}: {len(spec.tasks)} tasks, {len(spec.tasks) - len(todo)} kept, "
                           f"{len(todo)} to run on {len(client.scheduler_info()['workers'])} worker(s)\n")
        from distributed import as_completed
        with signals_deferred():
            futures = {client.submit(execute_task, t, limit, key=f"sqpglide-task-{t.id}-{time.time_ns()}",
                                     pure=False): t for t in todo}
        for i, fut in enumerate(as_completed(futures), 1):
            task = futures[fut]
            try:
                rec = fut.result()
            except Exception as exc:            # e.g. KilledWorker: the task lost its worker too often
                rec = {"task": task.id, "k": task.k, "CD0": task.CD0, "status": "failed",
                       "error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
            failed += rec["status"] != "done"
            store.put(task.id, task.inputs(), rec, status=rec["status"], error=rec.get("error"))
            if progress is not None:
                progress.write(_bar(i, len(todo), failed, t0))
                progress.flush()
        if progress is not None and todo:
            progress.write("\n")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return write_sweep(store, spec, out)


def finished_tasks(out) -> int:
    """How many task records an interrupted sweep left in ``out`` (0 when it wrote none)."""
    runs = Path(out) / "runs"
    return len(list(runs.glob("*.json"))) if runs.is_dir() else 0


def write_sweep(store: RunStore, spec: Spec, out: Path) -> dict:
    """``sweep.json`` (every task with its status), ``sweep.csv`` (a row per task: its airframe,
    its own settings, the results of its runs) and the spec's figure (:mod:`.sweep_reports`)."""
    import csv
    import json

    from .sweep_reports import write_report
    rows, tasks = [], []
    for t in spec.tasks:
        rec = store.get(t.id)
        status = rec["status"] if rec else "missing"
        res = rec["results"] if rec else {}
        tasks.append({"id": t.id, "k": t.k, "CD0": t.CD0, "settings": {k: t.settings[k] for k in t.own},
                      "status": status, "error": rec.get("error") if rec else None,
                      "finished_at": rec["finished_at"] if rec else None})
        rows.append(task_row(t, res if status == "done" else {}, status))
    written = write_report(spec.figure, [r for r in rows if r["status"] == "done"], spec.tasks[0].runs, out)
    doc = {"name": spec.name, "finished_at": now_utc(), "store": str(store.dir), "tasks": tasks,
           "figure": spec.figure, "written": [p.name for p in written]}
    (out / "sweep.json").write_text(json.dumps(doc, indent=2))
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / "sweep.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    return doc


#: the columns of a CVP or collocation run in sweep.csv
RUN_COLUMNS = ("R_h_km", "R_g_km", "t_s", "certificate", "converged", "feasible_dense", "iterations", "nfev",
               "wall_time_s")


def task_row(task: Task, rec: dict, status: str = "done") -> dict:
    """One line of the sweep table: the task (member, own settings), its status and the results
    of its runs."""
    row = {"id": task.id, "k": task.k, "CD0": task.CD0, **{k: task.settings[k] for k in task.own},
           "status": status}
    for name, r in (rec.get("results") or {}).items():
        if name == "guidance":
            for label, b in r["bands"].items():
                band = b["band_km"]
                row[f"{label}_band_lo_km"], row[f"{label}_band_hi_km"] = (band or [None, None])
            for line in r["rows"]:
                row[f"{line['controller']}_{line['case']}_error_m"] = line["terminal_error_m"]
                row[f"{line['controller']}_{line['case']}_ISV"] = line["ISV"]
        else:
            for key in RUN_COLUMNS:
                if key in r:
                    row[f"{name}_{key}"] = r[key]
            if "certificate" in r:
                row[f"{name}_diagnosis"] = diagnosis(r) or ""
    return row
