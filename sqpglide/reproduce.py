"""``sqpglide reproduce``: regenerate the thesis tables (CSV/JSON), print them, plot.

Runs (by name):

* ``max_de``: the uncontrolled flight, elevator held at its upper bound;
* ``uniform_N10``, ``uniform_N15``, ``uniform_N20``: CVP on uniform grids (4.46-4.47);
* ``nonuniform_N10``, ``nonuniform_N15``, ``nonuniform_N20``: CVP on exponential
  grids (4.48-4.51) with the spacing factors of Table 4.1;
* ``nonuniform_N20_chi400`` (beyond the thesis): the exponential grid with
  chi = 400, whose 0.8 s first interval can shape the release transient.

CVP runs: PCHIP controls (``--interp``), multiple shooting, our SQP (or SLSQP
with ``--nlp-solver slsqp``) on the identical NLP; initial guess: the elevator
held at 4 deg at every node with consistent shooting states; no continuation
or multi-start.  The thesis-grid runs impose the path constraints at the CVP
nodes (our reading of the thesis setup; with dense sampling these grids are
infeasible for the reconstructed airframe, see docs/reproduction.md); the
chi = 400 run imposes them densely (every 0.1 s in the first 20 s, every 1 s
after).  Every run is verified on a dense grid (dt = 0.02 s) before it is
reported.
"""
from __future__ import annotations

import json
import math

import numpy as np
import sys
import time
from pathlib import Path

from .errors import InputError
from .reporting import T44_ROWS, T45_ROWS, comparison_table, format_table, thesis_tables, write_csv
from .simulate import simulate
from .verify import DENSE_DT
from .vehicle import get_airframe, get_scenario

DEG = math.pi / 180.0


def run_max_de(af, sc, **_) -> tuple[dict, object]:
    """The uncontrolled flight with the elevator held at its upper bound (Table 4.4/4.5 column 1)."""
    t0 = time.perf_counter()
    tr = simulate(af, sc.de_bounds[1], sc, dt=DENSE_DT)
    s = tr.summary()
    s.update(name="max_de", converged=True, kkt=None, iterations=0, nfev=1,
             wall_time_s=time.perf_counter() - t0, max_violation=None)
    return s, tr


def _cvp_runner(grid: str, N: int, chi: float | None = None, samples: str = "nodes"):
    def run(af, sc, args=None, progress=None) -> tuple[dict, object]:
        from .cvp import make_grid
        from .cvp.solve import solve_cvp
        from .range_problem import range_ocp
        from .simulate import Trajectory
        ocp = range_ocp(af, sc)
        nodes = make_grid(grid, 0.0, sc.t_max, N, chi)
        opts = {"maxiter": getattr(args, "maxiter", 600)}
        count = [0]

        def cb(xk):
            count[0] += 1
            if progress is not None and count[0] % 100 == 0:
                progress(f"      iteration {count[0]}")
        t0 = time.perf_counter()
        u0 = np.full(N, min(max(4.0 * DEG, sc.de_bounds[0]), sc.de_bounds[1]))
        solver = getattr(args, "nlp_solver", "sqpglide")
        res = solve_cvp(ocp, nodes, u_guess=u0, nlp_solver=solver, qp_solver=getattr(args, "qp_solver", "clarabel"),
                        kind=getattr(args, "interp", "pchip"), samples=samples, options=opts, callback=cb)
        wall = time.perf_counter() - t0
        ver = res.verification          # the dense re-simulation (dt = 0.02 s) of the optimal control
        tr = Trajectory(t=ver["t"], x=ver["X"], de=ver["u"][:, 0],
                        stop_reason="ground" if ver["stopped"] else "t_max", p=af.parameter_vector(sc.g))
        s = tr.summary()
        viol = {k: v["max_violation"] for k, v in ver["violations"].items()}
        rel = {k: v["relative"] for k, v in ver["violations"].items()}
        feasible = all(r <= 1e-3 for k, r in rel.items() if k != "LF") and viol.get("LF", 0.0) <= 1e-3
        s.update(name=f"{'uniform' if grid == 'uniform' else 'nonuniform'}_N{N}" + ("" if chi is None else f"_chi{chi:g}"),
                 grid=grid, N=N, chi=chi, nodes=nodes.tolist(), de_nodes_deg=(res.U[:, 0] / DEG).tolist(),
                 converged=bool(res.nlp.success), message=str(res.nlp.message),
                 kkt=getattr(res.nlp, "kkt", None), nlp_max_constraint_violation=float(getattr(res.nlp, "maxcv", np.nan)),
                 max_violation=viol, max_violation_relative=rel, feasible_dense=bool(feasible),
                 iterations=int(getattr(res.nlp, "nit", 0)), nfev=int(res.nlp.nfev), wall_time_s=wall,
                 t_s_nlp=res.t_s, nlp_solver=solver, constraint_samples=samples,
                 n_constraint_rows=res.transcription.m_ineq, interpolation=res.transcription.kind)
        return s, tr
    return run


RUNS = {"max_de": run_max_de,
        "uniform_N10": _cvp_runner("uniform", 10), "uniform_N15": _cvp_runner("uniform", 15),
        "uniform_N20": _cvp_runner("uniform", 20),
        "nonuniform_N10": _cvp_runner("exponential", 10), "nonuniform_N15": _cvp_runner("exponential", 15),
        "nonuniform_N20": _cvp_runner("exponential", 20),
        "nonuniform_N20_chi400": _cvp_runner("exponential", 20, 400.0, samples="dense")}


def _progress(quiet: bool, msg: str):
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def run_reproduce(args) -> int:
    af = get_airframe(args.airframe)
    sc = get_scenario(args.scenario)
    names = list(RUNS) + ["guidance"] if not args.only else [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in RUNS and n != "guidance"]
    if unknown or not names:
        raise InputError(f"--only: unknown run name(s) {', '.join(unknown) or '(none given)'} "
                         f"(choose from {', '.join(list(RUNS) + ['guidance'])})")
    with_guidance = "guidance" in names
    names = [n for n in names if n != "guidance"]
    if args.maxiter < 1:
        raise InputError(f"--maxiter: must be at least 1, got {args.maxiter}")
    import qpsolvers
    if args.qp_solver not in qpsolvers.available_solvers:
        raise InputError(f"--qp-solver: '{args.qp_solver}' is not available "
                         f"(installed: {', '.join(qpsolvers.available_solvers)})")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a directory")
    runs, trajs = [], {}
    out.mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(names, 1):
        _progress(args.quiet, f"[{i}/{len(names)}] {name} ...")
        summary, tr = RUNS[name](af, sc, args=args, progress=lambda m: _progress(args.quiet, m))
        runs.append(summary)
        trajs[name] = tr
        flag = "" if name == "max_de" else (
            f", {'converged' if summary['converged'] else 'NOT converged'}, "
            f"{'feasible' if summary['feasible_dense'] else 'INFEASIBLE'} on the dense grid")
        _progress(args.quiet, f"      done in {summary['wall_time_s']:.1f} s: R_h = {summary['R_h_km']:.3f} km{flag}")
    thesis = thesis_tables()
    if with_guidance:
        from .guidance.report import format_guidance, run_guidance
        _progress(args.quiet, "guidance: IA-SMC and PID-SMC, cases A (120 km) and B (125 km), reachable bands ...")
        g = run_guidance(af, sc, out, figures=not args.no_figures)
        print(format_guidance(g))
        print()
    if not names:
        _progress(args.quiet, f"wrote {out / 'table_5_3.csv'}, {out / 'table_5_4.csv'}, {out / 'guidance.json'}")
        return 0
    t44 = comparison_table(runs, thesis["table_4_4_constraint_maxima"], T44_ROWS)
    t45 = comparison_table(runs, thesis["table_4_5_stopping_values"], T45_ROWS)
    write_csv(out / "table_4_4.csv", *t44)
    write_csv(out / "table_4_5.csv", *t45)
    meta = {"airframe": af.name, "airframe_parameters": af.to_dict(), "scenario": sc.name,
            "nlp_solver": args.nlp_solver, "qp_solver": args.qp_solver, "runs": runs}
    (out / "reproduce.json").write_text(json.dumps(meta, indent=2, default=float))
    print(format_table(f"Table 4.4 (constraint maxima), airframe '{af.name}'", runs,
                       thesis["table_4_4_constraint_maxima"], T44_ROWS))
    print()
    print(format_table(f"Table 4.5 (stopping values), airframe '{af.name}'", runs,
                       thesis["table_4_5_stopping_values"], T45_ROWS))
    if not args.no_figures:
        from .plotting import plot_runs
        for f in plot_runs(trajs, sc, out):
            _progress(args.quiet, f"wrote {f}")
    _progress(args.quiet, f"wrote {out / 'table_4_4.csv'}, {out / 'table_4_5.csv'}, {out / 'reproduce.json'}")
    return 0
