"""Finite differences or exact sensitivities: what an SQP run sees.

    python studies/cvp_sensitivities.py [--runs NAMES] [--no-closure] [--jacobian-only]
                                        [--repeat 5] [--json FILE] [--figure FILE]

1. The Jacobian's wall time by forward differences and exactly (the tangent RK4,
   ``CVPOptions.sensitivities="exact"``) on the thesis grids N = 10, 15, 20 and on a gallery
   problem (the brachistochrone by complex step), best of ``--repeat`` calls at perturbed points,
   and the gap of each to central differences (relative to each row's largest entry).
2. The seven thesis CVP runs of ``sqpglide reproduce`` (their settings, ``--runs`` to choose) and
   the closure (``studies/ground_arc_cvp.py``'s default setup, its tolerance for each) solved
   with each: iterations, certificate, final stationarity, R_g, wall time; and each optimum
   handed to the other as its start (``exact@fd``, ``fd@exact``: does the certificate stand with
   the other derivatives, and does the SQP move?).
3. ``--figure``: the stationarity histories of each run with both side by side (PNG).

``--json`` writes every figure printed.
"""
import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.cvp.options import CVPOptions
from sqpglide.cvp.solve import solve_cvp
from sqpglide.cvp.transcription import CVPTranscription
from sqpglide.problems import GALLERY
from sqpglide.runs.config import RUN_NAMES, RunConfig
from sqpglide.runs.runners import run
from sqpglide.sugv.range_problem import SUGV_CVP, range_ocp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ground_arc_cvp import DEFAULT_TOL  # noqa: E402

DEG = np.pi / 180
CVP_RUNS = tuple(n for n in RUN_NAMES if n.startswith(("uniform", "nonuniform")))
KINDS = ("fd", "exact")


def jacobian_times(tr_fd, tr_ex, z, repeat: int) -> dict:
    """Best-of-``repeat`` wall time of one Jacobian by each transcription at points near z (the
    cache defeated), and each one's gap to central differences at z."""
    out = {}
    rng = np.random.default_rng(0)
    points = [z + 1e-7 * rng.standard_normal(z.size) for _ in range(repeat)]
    for kind, tr in (("fd", tr_fd), ("exact", tr_ex)):
        tr.jacobian(points[0])                 # compiled kernels, cached choices
        times = []
        for p in points[1:] + [z]:
            t0 = time.perf_counter()
            tr.jacobian(p)
            times.append(time.perf_counter() - t0)
        out[f"{kind}_s"] = min(times)
    ref = tr_fd.central_jacobian(z, 1e-6)
    for kind, tr in (("fd", tr_fd), ("exact", tr_ex)):
        g, Je, Ji = tr.jacobian(z)
        A = np.vstack([g, Je, Ji])
        scale = np.maximum(np.abs(ref).max(axis=1), 1e-3 * np.abs(ref).max())
        out[f"{kind}_gap"] = float(np.max(np.abs(A - ref).max(axis=1) / scale))
    return out


def jacobian_table(repeat: int) -> list:
    rows = []
    sc = sg.get_scenario("thesis")
    for N in (10, 15, 20):
        nodes = make_grid("uniform", 0.0, sc.t_max, N)
        ocp = range_ocp()
        opts = CVPOptions.of({**SUGV_CVP.as_dict(), "samples": "nodes"})
        tr_fd = CVPTranscription(ocp, nodes, opts)
        tr_ex = CVPTranscription(ocp, nodes, CVPOptions.of({**opts.as_dict(), "sensitivities": "exact"}))
        rng = np.random.default_rng(N)
        z = tr_fd.initial_guess((4.0 + rng.uniform(-1, 1, (N, 1))) * DEG)
        rows.append({"problem": f"SUGV range, uniform N = {N}", "n_var": tr_fd.n_var,
                     **jacobian_times(tr_fd, tr_ex, z, repeat)})
    g = GALLERY["brachistochrone"]
    ocp = g.make()
    from sqpglide.ocp.lowering import lower
    low = lower(ocp, normalize_time=True).ocp
    nodes = np.linspace(0.0, 1.0, 21)
    tr_fd = CVPTranscription(low, nodes, {})
    tr_ex = CVPTranscription(low, nodes, {"sensitivities": "exact"})
    z = tr_fd.initial_guess(np.full((21, 1), g.guess["u_guess"][0]))
    rows.append({"problem": "brachistochrone, N = 21 (complex step)", "n_var": tr_fd.n_var,
                 **jacobian_times(tr_fd, tr_ex, z, repeat)})
    return rows


#: the four solves of each thesis run: (sensitivities, label, whose optimum it starts from)
CROSSED = (("fd", "fd", None), ("exact", "exact", None),
           ("exact", "exact@fd", "fd"), ("fd", "fd@exact", "exact"))


def thesis_runs(names) -> tuple[list, dict]:
    """Each run with fd and with exact sensitivities from the run's start, and each from the
    other's optimum (``exact@fd``, ``fd@exact``: does the certificate stand with the other
    derivatives, and does the SQP move?)."""
    af, sc = sg.get_airframe("reference"), sg.get_scenario("thesis")
    rows, histories = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            for kind, label, origin in CROSSED:
                cfg = RunConfig(sensitivities=kind, names=(name,), figures=False, quiet=True,
                                start="default" if origin is None else f"{tmp}/{name}_{origin}.json")
                out = run(name, af, sc, cfg)
                s = out.results
                if origin is None:       # a crossed start: this optimum's nodal controls
                    with open(f"{tmp}/{name}_{label}.json", "w") as f:
                        json.dump({"de_nodes_deg": s["de_nodes_deg"]}, f)
                rows.append({"run": name, "sensitivities": label, "iterations": s["iterations"],
                             "certificate": s["certificate"],
                             "stationarity": (s["kkt"] or {}).get("stationarity"),
                             "R_g_km": s["R_g_km"], "wall_s": s["wall_time_s"]})
                if origin is None:
                    histories[(name, label)] = [r.get("stationarity") for r in out.extra["sqp_history"]]
                print(_line(rows[-1]), flush=True)
    return rows, histories


def closure(kind: str) -> tuple[dict, list]:
    af, sc = sg.get_airframe("reference"), sg.get_scenario("thesis")
    guess = sg.simulate(af, 5.0 * DEG, sc)
    ocp = range_ocp(af, sc, formulation="ground_arc")
    nodes = make_grid("exponential", 0.0, 1.0, 20, 400.0)
    t0 = time.perf_counter()
    res = solve_cvp(ocp, nodes, {"sample_dt": sc.t_max, "sqp": {"maxiter": 400, "tol": DEFAULT_TOL[kind]},
                                "sensitivities": kind},
                    u_guess=np.full(20, 4.0 * DEG), t_guess=float(guess.t_s))
    row = {"run": "closure (ground_arc, N = 20, chi = 400)", "sensitivities": kind, "iterations": res.nit,
           "certificate": res.certificate, "stationarity": (res.kkt or {}).get("stationarity"),
           "R_g_km": -res.objective / 1e3, "wall_s": time.perf_counter() - t0}
    return row, [r.get("stationarity") for r in res.nlp.history]


def _line(r: dict) -> str:
    st = "-" if r["stationarity"] is None else f"{r['stationarity']:.1e}"
    return (f"{r['run']:40s} {r['sensitivities']:8s} {r['iterations']:5d} {str(r['certificate']):10s} "
            f"{st:>8s} {r['R_g_km']:10.5f} {r['wall_s']:7.1f}")


def figure(histories: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(dict.fromkeys(n for n, _ in histories))
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.0 * len(names)), sharex=False, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        for kind, style in zip(KINDS, ("-", "--")):
            h = [v for v in histories.get((name, kind), []) if v is not None]
            ax.semilogy(h, style, label=kind)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("stationarity")
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("SQP iteration (over every piece and sample round)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", default=",".join(CVP_RUNS),
                    help="thesis CVP runs (comma separated; '' for none)")
    ap.add_argument("--no-closure", action="store_true", help="leave out the closure")
    ap.add_argument("--jacobian-only", action="store_true", help="only the Jacobian timings")
    ap.add_argument("--repeat", type=int, default=5, help="Jacobian calls timed (best of)")
    ap.add_argument("--json", help="write every figure to this file")
    ap.add_argument("--figure", help="write the stationarity histories to this PNG")
    args = ap.parse_args()
    names = [n.strip() for n in args.runs.split(",") if n.strip()]
    unknown = [n for n in names if n not in CVP_RUNS]
    if unknown:
        ap.error(f"--runs: unknown run(s) {', '.join(unknown)} (choose from {', '.join(CVP_RUNS)})")
    if args.repeat < 1:
        ap.error(f"--repeat: at least 1, got {args.repeat}")
    out = {"jacobian": jacobian_table(args.repeat)}
    print(f"{'Jacobian':40s} {'n_var':>5s} {'fd (ms)':>8s} {'exact (ms)':>10s} {'fd gap':>8s} "
          f"{'exact gap':>9s}")
    for r in out["jacobian"]:
        print(f"{r['problem']:40s} {r['n_var']:5d} {1e3 * r['fd_s']:8.2f} {1e3 * r['exact_s']:10.2f} "
              f"{r['fd_gap']:8.1e} {r['exact_gap']:9.1e}")
    histories = {}
    if not args.jacobian_only:
        print(f"\n{'run':40s} {'sens.':8s} {'its':>5s} {'cert.':10s} {'stat.':>8s} {'R_g (km)':>10s} "
              f"{'wall s':>7s}")
        out["runs"], histories = thesis_runs(names)
        if not args.no_closure:
            for kind in KINDS:
                row, hist = closure(kind)
                out["runs"].append(row)
                histories[(row["run"], kind)] = hist
                print(_line(row), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    if args.figure and histories:
        figure(histories, args.figure)


if __name__ == "__main__":
    main()
