"""``sqpglide sweep``: specs, errors, and a LocalCluster that loses a worker."""
import json
import os
import signal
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
    (SPEC.format(extra="[grid]\nk = [0.1]\n"), "grid: expected exactly"),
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


def test_a_killed_worker_neither_loses_nor_duplicates_a_task(tmp_path):
    from distributed import Client, LocalCluster
    ks = (0.089, 0.075, 0.06, 0.045)
    tasks = "".join(f"[[tasks]]\nk = {k}\nCD0 = 0.0\n" for k in ks)
    spec = _spec(tmp_path, SPEC.format(extra=tasks))
    out = tmp_path / "out"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        result = {}
        th = threading.Thread(target=lambda: result.update(
            doc=run_sweep(spec, out, scheduler=cluster.scheduler_address, progress=None)))
        th.start()
        records = out / "runs"
        t0 = time.time()
        while not (records.exists() and any(records.glob("*.json"))) and time.time() - t0 < 120:
            time.sleep(0.05)
        pids = list(client.run(os.getpid).values())
        os.kill(pids[0], signal.SIGKILL)          # a worker dies while the others are running
        th.join(timeout=300)
        assert not th.is_alive()
    doc = result["doc"]
    assert [t["status"] for t in doc["tasks"]] == ["done"] * len(ks)
    assert sorted(t["id"] for t in doc["tasks"]) == sorted({t["id"] for t in doc["tasks"]})
    files = sorted(p.name for p in (out / "runs").glob("*.json"))
    assert len(files) == len(ks)
    on_disk = json.loads((out / "sweep.json").read_text())
    assert on_disk["tasks"] == doc["tasks"]
    # --resume: nothing left to run, the records stay as they are
    before = {f: (out / "runs" / f).read_text() for f in files}
    run_sweep(spec, out, resume=True, workers=1, progress=None)
    assert {f: (out / "runs" / f).read_text() for f in files} == before
