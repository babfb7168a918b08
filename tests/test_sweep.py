"""``sqpglide sweep``: specs, errors, and a LocalCluster that loses a worker."""
import io
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from sqpglide.cli import main
from sqpglide.errors import InputError
from sqpglide.runs.sweep import load_spec, run_sweep

SPEC = """
[sweep]
name = "t"
runs = ["max_de"]
{extra}
"""


def _spec(tmp_path, text):
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, msg", [
    ("[sweep\n", "not valid TOML"),
    (SPEC.format(extra="[grid]\nk = [0.1]\n"), "grid: a family member needs both 'k' and 'CD0'"),
    (SPEC.format(extra="[[tasks]]\nk = 0.1\nCD0 = -1.0\n"), r"tasks\[0\].CD0"),
    (SPEC.format(extra="[settings]\nmaxiter = 0\n[[tasks]]\nk = 0.1\nCD0 = 0.0\n"), "settings.maxiter"),
    (SPEC.format(extra="[settings]\nspeed = 1\n[[tasks]]\nk = 0.1\nCD0 = 0.0\n"), "settings.speed"),
    (SPEC.replace("max_de", "nope").format(extra="[[tasks]]\nk = 0.1\nCD0 = 0.0\n"), "sweep.runs"),
    (SPEC.format(extra=""), "no tasks"),
    ("[other]\n", "unknown table"),
])
def test_a_malformed_spec_names_the_field(tmp_path, text, msg):
    with pytest.raises(InputError, match=msg):
        load_spec(_spec(tmp_path, text))


def test_a_spec_sets_every_option_reproduce_accepts(tmp_path):
    """Every sweep setting is a RunConfig option; colloc_qp among them (a spec could not set it)."""
    from sqpglide.runs.config import SWEEP_SETTINGS
    assert {"colloc_qp", "maxiter", "hessian", "qp_solver", "interp"} <= set(SWEEP_SETTINGS)
    spec = load_spec(_spec(tmp_path, SPEC.format(
        extra='[settings]\ncolloc_qp = "clarabel"\n[[tasks]]\nk = 0.1\nCD0 = 0.0\n')))
    assert spec.tasks[0].settings == {"colloc_qp": "clarabel"}
    with pytest.raises(InputError, match=r"^settings\.colloc_qpp: unknown setting"):
        load_spec(_spec(tmp_path, SPEC.format(
            extra='[settings]\ncolloc_qpp = "clarabel"\n[[tasks]]\nk = 0.1\nCD0 = 0.0\n')))
    with pytest.raises(InputError, match=r"^settings\.colloc_qp: 'nosuch' is not available"):
        load_spec(_spec(tmp_path, SPEC.format(
            extra='[settings]\ncolloc_qp = "nosuch"\n[[tasks]]\nk = 0.1\nCD0 = 0.0\n')))


def test_bad_inputs_are_one_line_and_nothing_is_written(tmp_path, capsys):
    spec = _spec(tmp_path, SPEC.format(extra="[[tasks]]\nk = 0.089\nCD0 = 0.0\n"))
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--scheduler" in err and not out.exists()
    assert main(["sweep", str(tmp_path / "none.toml"), "--out", str(out)]) == 2
    assert "spec" in capsys.readouterr().err and not out.exists()
    (tmp_path / "file").write_text("x")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "file")]) == 2
    assert "--out" in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _start(args, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)


def _executing(client, worker: str) -> list:
    """The keys of the tasks worker ``worker`` (an address) is executing now."""
    return client.run(lambda dask_worker: [str(ts.key) for ts in dask_worker.state.executing],
                      workers=[worker])[worker]


def test_a_real_cluster_that_loses_a_worker_neither_loses_nor_duplicates_a_task(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 (free ports); the sweep
    runs with --scheduler; one worker is killed with SIGKILL mid-sweep.  Every task ends "done"
    exactly once, and --resume recomputes nothing."""
    from distributed import Client
    ks = (0.089, 0.075, 0.06, 0.045)
    spec = _spec(tmp_path, SPEC.format(extra="".join(f"[[tasks]]\nk = {k}\nCD0 = 0.0\n" for k in ks)))
    out = tmp_path / "out"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
                     "--no-dashboard"])]
    worker = ["distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
              "--host", "127.0.0.1"]
    try:
        with Client(address, timeout="60s") as client:
            # the first worker holds every task it starts (SQPGLIDE_HOLD_RUNS) until it is killed: the
            # sweep is certainly in progress, with a task on that worker, when the kill comes
            procs.append(_start(worker, env={**os.environ, "SQPGLIDE_HOLD_RUNS": "max_de"}))
            client.wait_for_workers(1, timeout=120)
            held = next(iter(client.scheduler_info()["workers"]))
            free = {k: v for k, v in os.environ.items() if k != "SQPGLIDE_HOLD_RUNS"}
            procs.append(_start(worker, env=free))
            client.wait_for_workers(2, timeout=120)
            result = {}
            th = threading.Thread(target=lambda: result.update(
                doc=run_sweep(spec, out, scheduler=address, progress=None)))
            th.start()
            records = out / "runs"
            while not _executing(client, held) and th.is_alive():
                time.sleep(0.05)
            assert th.is_alive() and _executing(client, held)
            os.kill(procs[1].pid, signal.SIGKILL)       # a worker dies while the other one runs
            th.join(timeout=300)
            assert not th.is_alive()
            doc = result["doc"]
            assert [t["status"] for t in doc["tasks"]] == ["done"] * len(ks)
            files = sorted(p.name for p in records.glob("*.json"))
            assert len(files) == len(ks) == len({t["id"] for t in doc["tasks"]})
            assert json.loads((out / "sweep.json").read_text())["tasks"] == doc["tasks"]
            # --resume on the same (smaller) cluster: nothing left to run, the records stay
            before = {f: (records / f).read_text() for f in files}
            log = io.StringIO()
            run_sweep(spec, out, resume=True, scheduler=address, progress=log)
            assert f"{len(ks)} kept, 0 to run" in log.getvalue()
            assert {f: (records / f).read_text() for f in files} == before
    finally:
        for proc in procs:
            proc.kill()
            proc.wait(timeout=30)


def test_a_task_over_its_time_limit_is_stopped_and_kept_on_resume_on_a_real_cluster(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes whose runs never end (held): with
    ``time_limit = 5`` each task ends with status "time limit" and its diagnosis after its 5 s,
    the workers free again; --resume keeps those records, --retry-failed runs them again."""
    from distributed import Client
    spec = _spec(tmp_path, SPEC.replace('runs = ["max_de"]', 'runs = ["max_de"]\ntime_limit = 5').format(
        extra="".join(f"[[tasks]]\nk = {k}\nCD0 = 0.0\n" for k in (0.089, 0.075))))
    out = tmp_path / "out"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
                     "--no-dashboard"])]
    held = {**os.environ, "SQPGLIDE_HOLD_RUNS": "max_de"}
    try:
        with Client(address, timeout="60s") as client:
            procs += [_start(["distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
                              "--no-dashboard", "--host", "127.0.0.1"], env=held) for _ in range(2)]
            client.wait_for_workers(2, timeout=120)
            doc = run_sweep(spec, out, scheduler=address, progress=None)
            assert [t["status"] for t in doc["tasks"]] == ["time limit"] * 2
            assert all("did not finish in 5 s" in t["error"] for t in doc["tasks"])
            recs = [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]
            assert len(recs) == 2 and all(r["results"]["wall_time_s"] >= 5.0 for r in recs)
            log = io.StringIO()
            run_sweep(spec, out, resume=True, scheduler=address, progress=log)
            assert "2 kept, 0 to run" in log.getvalue()
            log = io.StringIO()
            again = run_sweep(spec, out, resume=True, retry_failed=True, scheduler=address, progress=log,
                              time_limit_s=2.5)
            assert "0 kept, 2 to run" in log.getvalue()
            assert all("did not finish in 2.5 s" in t["error"] for t in again["tasks"])
    finally:
        for proc in procs:
            proc.kill()
            proc.wait(timeout=30)


def test_a_bad_time_limit_is_one_line(tmp_path, capsys):
    spec = _spec(tmp_path, SPEC.replace('runs = ["max_de"]', 'runs = ["max_de"]\ntime_limit = -1').format(
        extra="[[tasks]]\nk = 0.089\nCD0 = 0.0\n"))
    with pytest.raises(InputError, match=r"^sweep\.time_limit: expected a number of seconds > 0"):
        load_spec(spec)
    ok = _spec(tmp_path, SPEC.format(extra="[[tasks]]\nk = 0.089\nCD0 = 0.0\n"))
    out = tmp_path / "out"
    assert main(["sweep", str(ok), "--out", str(out), "--time-limit", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--time-limit" in err and not out.exists()


def test_a_grid_spans_any_run_setting(tmp_path):
    """'all' is every choice of a setting, an integer n for seed the seeds 0 .. n-1; every task
    carries its own settings and an id of them; the common settings apply to all."""
    from sqpglide.cvp.options import CVP_HESSIANS as HESSIANS       # those the CVP runs can use
    from sqpglide.qp.backends import available
    text = SPEC.format(extra='[settings]\nmaxiter = 50\n[grid]\nqp_solver = "all"\nhessian = "all"\n')
    spec = load_spec(_spec(tmp_path, text))
    assert len(spec.tasks) == len(available()) * len(HESSIANS)      # the QP layer's backends, cvxpy too
    assert {(t.settings["qp_solver"], t.settings["hessian"]) for t in spec.tasks} == {
        (q, h) for q in available() for h in HESSIANS}
    assert all(t.settings["maxiter"] == 50 and not t.member for t in spec.tasks)
    assert len({t.id for t in spec.tasks}) == len(spec.tasks)
    seeds = load_spec(_spec(tmp_path, SPEC.format(extra="[grid]\nseed = 3\nk = [0.1]\nCD0 = [0.0]\n")))
    assert [t.settings["seed"] for t in seeds.tasks] == [0, 1, 2] and all(t.member for t in seeds.tasks)
    with pytest.raises(InputError, match=r"^grid\.hessian: 'newton' is not available"):
        load_spec(_spec(tmp_path, SPEC.format(extra='[grid]\nhessian = ["bfgs", "newton"]\n')))
    with pytest.raises(InputError, match=r"^tasks\[0\]\.start: 'nowhere'"):
        load_spec(_spec(tmp_path, SPEC.format(extra='[[tasks]]\nstart = "nowhere"\n')))
    with pytest.raises(InputError, match=r"^grid\.maxiter: 'all' is only for a setting with choices"):
        load_spec(_spec(tmp_path, SPEC.format(extra='[grid]\nmaxiter = "all"\n')))


def test_seeded_starts_are_drawn_in_the_box_and_repeat(tmp_path):
    import numpy as np
    from sqpglide import get_scenario
    from sqpglide.runs.config import RunConfig
    from sqpglide.runs.runners import initial_control
    sc = get_scenario("thesis")
    a, b = (initial_control(RunConfig(seed=7), sc, 20) for _ in range(2))
    assert np.array_equal(a, b) and np.all((a >= sc.de_bounds[0]) & (a <= sc.de_bounds[1]))
    assert not np.array_equal(a, initial_control(RunConfig(seed=8), sc, 20))
    assert np.all(initial_control(RunConfig(start="max_de"), sc, 5) == sc.de_bounds[1])
    f = tmp_path / "start.json"
    f.write_text(json.dumps({"results": {"de_nodes_deg": [1.0, 2.0, 3.0]}}))
    np.testing.assert_allclose(np.rad2deg(initial_control(RunConfig(start=str(f)), sc, 3)), [1, 2, 3])
    with pytest.raises(InputError, match="has no list 'de_nodes_deg' of 4 numbers"):
        initial_control(RunConfig(start=str(f)), sc, 4)


def test_distinct_optima_group_starts_within_a_metre():
    from sqpglide.runs.sweep_reports import distinct_optima
    rows = [{"seed": i, "r_R_g_km": R, "r_R_h_km": R - 0.4, "r_t_s": 800.0, "r_certificate": c,
             "r_iterations": 10 + i} for i, (R, c) in enumerate(
        [(119.3401, "kkt"), (119.3405, "nonsmooth"), (119.2, "kkt"), (119.9, None), (119.3396, "kkt")])]
    optima = distinct_optima(rows, "r")
    assert [(round(o["R_g_km"], 3), o["starts"]) for o in optima] == [(119.340, 3), (119.2, 1)]
    assert optima[0]["certificates"] == ["kkt", "nonsmooth"] and optima[0]["iterations_max"] == 14
    assert optima[0]["start_ids"] == ["seed 1", "seed 0", "seed 4"]


def test_a_solver_matrix_sweep_writes_its_table_and_figure(tmp_path):
    """Two QP backends x two Hessians on one CVP NLP: one row each, with iterations, evaluations,
    wall time, optimum and certificate, the same optimum whichever pair certified it, and the
    heat table beside sweep.csv."""
    import csv
    text = ('[sweep]\nname = "m"\nruns = ["nonuniform_N10"]\nfigure = "solver_matrix"\n[settings]\n'
            'maxiter = 200\n[grid]\nqp_solver = ["clarabel", "daqp"]\n'
            'hessian = ["bfgs", "partitioned-sr1"]\n')
    out = tmp_path / "out"
    doc = run_sweep(_spec(tmp_path, text), out, workers=2, progress=None)
    assert [t["status"] for t in doc["tasks"]] == ["done"] * 4 and doc["written"] == ["fig_solver_matrix.png"]
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert {(r["qp_solver"], r["hessian"]) for r in rows} == {
        (q, h) for q in ("clarabel", "daqp") for h in ("bfgs", "partitioned-sr1")}
    for key in ("iterations", "nfev", "wall_time_s", "R_g_km"):
        assert all(r[f"nonuniform_N10_{key}"] != "" for r in rows)
    # every pair is certified or says why not
    assert all(bool(r["nonuniform_N10_certificate"]) != bool(r["nonuniform_N10_diagnosis"]) for r in rows)
    certified = [float(r["nonuniform_N10_R_g_km"]) for r in rows if r["nonuniform_N10_certificate"]]
    assert certified and max(certified) - min(certified) < 1e-3
    assert (out / "fig_solver_matrix.png").stat().st_size > 10_000


def test_an_uncertified_run_carries_its_diagnosis():
    from sqpglide.runs.runners import diagnosis
    assert diagnosis({"name": "uniform_N10", "certificate": "kkt"}) is None
    d = diagnosis({"name": "uniform_N20", "certificate": None, "message": "Line search failed",
                   "kkt": {"stationarity": 4.4e-4, "feasibility": 2e-3}, "resimulation_agrees": False,
                   "t_s_nlp": 806.4, "t_s": 783.0})
    assert d.startswith("no certificate: Line search failed (stationarity 4.4e-04, violation 2.0e-03)")
    assert "stops 23.4 s before the NLP (a ground touch)" in d


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_a_sweep_whose_tasks_are_running_and_says_what_is_kept(tmp_path, sig, code,
                                                                              group_ended):
    """The tasks never end (held); once the sweep has said what it runs, the signal stops it: one
    line, the exit status of the signal, no traceback, and no worker left behind."""
    tasks = "".join(f"[[tasks]]\nk = {k}\nCD0 = 0.0\n" for k in (0.089, 0.075))
    spec = _spec(tmp_path, SPEC.format(extra=tasks))
    out = tmp_path / "out"
    env = {**os.environ, "SQPGLIDE_HOLD_RUNS": "max_de"}
    p = subprocess.Popen([sys.executable, "-m", "sqpglide.cli", "sweep", str(spec), "--out", str(out),
                          "--workers", "2", "--time-limit", "600"], stderr=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=env, start_new_session=True)
    line = ""
    while "to run" not in line and p.poll() is None:      # the sweep's first line (Dask may warn first)
        line = p.stderr.readline()
    assert "2 to run" in line, line
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == code, err
    assert "interrupted; 0 finished task record(s) kept" in err and "Traceback" not in err
    assert group_ended(p.pid), "worker processes outlived the interrupted sweep"


def test_a_deferred_signal_waits_for_the_block_even_when_another_thread_receives_it():
    """SIGTERM sent while the submission block runs by a thread that was started before it (as
    Dask's event loop is, so the kernel may hand the signal to it): the handler does not run
    inside the block, and runs once after it."""
    from sqpglide.runs.processes import signals_deferred
    handled, go, sent = [], threading.Event(), threading.Event()

    def sender():
        go.wait(timeout=60)
        os.kill(os.getpid(), signal.SIGTERM)
        sent.set()
    old = signal.signal(signal.SIGTERM, lambda signum, frame: handled.append(signum))
    thread = threading.Thread(target=sender)
    thread.start()
    try:
        with signals_deferred():
            go.set()
            assert sent.wait(timeout=60)
            thread.join()
            inside = sum(range(1000)) and list(handled)      # bytecode runs: a pending handler would
        assert inside == [] and handled == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, old)
