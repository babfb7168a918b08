"""The command line: JSON contracts and one-line errors with exit status 2."""
import json
import subprocess
import sys

import pytest

from sqpglide.sugv.calibration import thesis_targets
from sqpglide.cli import main

SIM_KEYS = {"t_s", "R_g_km", "R_h_km", "alpha_max_deg", "Q_min_deg_s", "Q_max_deg_s", "LF_max",
            "de_max_deg", "stop_reason"}
AF_KEYS = {"mass", "Iy", "S", "cbar", "CL_alpha", "CL_Q", "CL_de", "CD_de", "k", "CD0",
           "CM_alpha", "CM_Q", "CM_de"}


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("airframe", ["reference", "thesis_polar_k0089", "thesis_polar_k0006"])
def test_simulate_reproduces_max_de_column(capsys, airframe):
    rc, out, err = run(capsys, "simulate", "--elevator-deg", "6", "--airframe", airframe, "--json")
    assert rc == 0 and err == ""
    s = json.loads(out)
    assert SIM_KEYS <= set(s)
    tgt = thesis_targets()
    for key in ("t_s", "R_g_km", "R_h_km"):
        assert s[key] == pytest.approx(tgt[key], rel=1e-3)
    for key in ("alpha_max_deg", "Q_min_deg_s", "Q_max_deg_s", "LF_max"):
        assert s[key] == pytest.approx(tgt[key], rel=5e-3)
    assert s["stop_reason"] == "ground"


def test_airframe_json(capsys, tmp_path):
    rc, out, _ = run(capsys, "airframe", "--json")
    d = json.loads(out)
    assert rc == 0 and set(d) == AF_KEYS
    # a file path gives the same model back
    from sqpglide.sugv.vehicle import data_dir

    rc, out2, _ = run(
        capsys, "airframe", "--airframe", str(data_dir("airframes") / "reference.toml"), "--json"
    )
    assert json.loads(out2) == d


def test_human_readable_output(capsys):
    rc, out, _ = run(capsys, "simulate")
    assert rc == 0 and "t_s" in out and "R_h" in out
    rc, out, _ = run(capsys, "airframe")
    assert rc == 0 and "CM_alpha" in out


@pytest.mark.parametrize("argv, msg", [
    (["simulate", "--elevator-deg", "7"], "outside the scenario bounds"),
    (["simulate", "--elevator-deg", "-1"], "outside the scenario bounds"),
    (["simulate", "--elevator-deg", "nan"], "outside the scenario bounds"),
    (["simulate", "--airframe", "/no/such.toml"], "no such file"),
    (["simulate", "--scenario", "/no/such.toml"], "no such file"),
    (["simulate", "--dt", "0"], "--dt"),
    (["simulate", "--elevator-deg", "abc"], "invalid float"),
    (["airframe", "--airframe", "nonexistent"], "neither a file nor a shipped airframe"),
    (["frobnicate"], "invalid choice"),
])
def test_cli_errors_one_line_exit_2(capsys, argv, msg):
    rc, out, err = run(capsys, *argv)
    assert rc == 2
    assert msg in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_malformed_file_via_subprocess(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[airframe]\nmass = -3\n")
    r = subprocess.run([sys.executable, "-m", "sqpglide.cli", "simulate", "--airframe", str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.startswith("sqpglide: error:") and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_reproduce_uncontrolled_row(capsys, tmp_path):
    rc, out, err = run(
        capsys, "reproduce", "--only", "max_de", "--out", str(tmp_path), "--no-figures", "--quiet"
    )
    assert rc == 0
    data = json.loads((tmp_path / "reproduce.json").read_text())
    (row,) = data["runs"]
    for key in ("name", "t_s", "R_g_km", "R_h_km", "alpha_max_deg", "Q_min_deg_s", "Q_max_deg_s", "LF_max",
                "de_max_deg", "converged", "kkt", "max_violation", "iterations", "nfev", "wall_time_s"):
        assert key in row
    assert row["name"] == "max_de" and row["t_s"] == pytest.approx(839.351, abs=0.05)
    assert (tmp_path / "table_4_4.csv").read_text().startswith("quantity,max_de_thesis,max_de_ours")
    assert "Table 4.5" in out and "thesis" in out


def test_reproduce_collocation_writes_tables_4_6_and_4_7(capsys, tmp_path):
    """A coarse collocation run (no refinement) through the whole reporting path."""
    pytest.importorskip("casadi")
    rc, out, err = run(capsys, "reproduce", "--only", "max_de,collocation", "--colloc-intervals", "40",
                       "--colloc-refinements", "0", "--colloc-splits", "0", "--out", str(tmp_path),
                       "--no-figures", "--quiet")
    assert rc == 0
    data = json.loads((tmp_path / "reproduce.json").read_text())
    row = {r["name"]: r for r in data["runs"]}["collocation"]
    for key in (
        "t_s",
        "R_g_km",
        "R_h_km",
        "converged",
        "kkt",
        "max_violation",
        "mesh_intervals",
        "mesh_points",
        "scp_iterations",
        "mesh_history",
        "feasible_dense",
    ):
        assert key in row
    # 40 equal intervals, the first graded for the release transient; 4 LG points each
    assert row["certificate"] == "kkt" and row["mesh_intervals"] > 40
    assert row["mesh_points"] == 4 * row["mesh_intervals"]
    # no refinement allowed: the NLP is certified, the mesh is not within the hp tolerance, so
    # the run is not converged (the result contract's word, which the record copies)
    assert not row["hp_converged"] and not row["converged"]
    assert set(row["max_violation"]) == {"alpha", "Q", "LF"}
    # the re-simulated flight ends where the NLP's does (within the coarse mesh's error)
    assert row["t_s"] == pytest.approx(row["t_s_nlp"], rel=0.02)
    head = (tmp_path / "table_4_7.csv").read_text().splitlines()[0]
    assert head == "quantity,collocation_thesis,collocation_ours"
    assert "Table 4.6" in out and "Table 4.7" in out


@pytest.mark.parametrize("argv, msg", [
    (["reproduce", "--only", "bogus"], "unknown run name"),
    (["reproduce", "--colloc-intervals", "0", "--only", "collocation"], "--colloc-intervals"),
    (["reproduce", "--maxiter", "0"], "--maxiter"),
    (["reproduce", "--jobs", "0", "--only", "max_de"], "--jobs"),
    (["reproduce", "--qp-solver", "nope", "--only", "max_de"], "not available"),
    (["reproduce", "--airframe", "nonexistent"], "neither a file nor a shipped airframe"),
])
def test_reproduce_errors(capsys, tmp_path, argv, msg):
    rc, out, err = run(capsys, *argv, "--out", str(tmp_path / "o"))
    assert rc == 2 and msg in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()          # nothing written half-way


def test_guidance_cli_json(capsys):
    rc, out, err = run(capsys, "guidance", "--range-km", "110", "--controller", "pid-smc", "--json")
    assert rc == 0
    s = json.loads(out)
    for key in ("terminal_error_m", "R_h_km", "t_s", "ISV", "RMSE", "saturated_fraction"):
        assert key in s
    assert s["terminal_error_m"] < 100


@pytest.mark.parametrize("argv, msg", [
    (["guidance", "--range-km", "-5"], "--range-km"),
    (["guidance", "--range-km", "120", "--controller", "lqr"], "invalid choice"),
    (["guidance"], "required"),
])
def test_guidance_cli_errors(capsys, argv, msg):
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and msg in err and "Traceback" not in err
