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
  one that has them and still violates is split.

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
from .interpolation import min_node_step
from .model import params as P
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


def _verified_summary(ver: dict, af, sc):
    """Trajectory and summary of a dense re-simulation, the worst violations (absolute and
    relative) and the acceptance test: every bound within 1e-3 relative, LF within 0.001."""
    from .simulate import Trajectory
    tr = Trajectory(t=ver["t"], x=ver["X"], de=ver["u"][:, 0],
                    stop_reason="ground" if ver["stopped"] else "t_max", p=af.parameter_vector(sc.g))
    viol = {k: v["max_violation"] for k, v in ver["violations"].items()}
    rel = {k: v["relative"] for k, v in ver["violations"].items()}
    feasible = all(r <= 1e-3 for k, r in rel.items() if k != "LF") and viol.get("LF", 0.0) <= 1e-3
    return tr, tr.summary(), viol, rel, feasible


def _cvp_runner(grid: str, N: int, chi: float | None = None, samples: str = "nodes"):
    def run(af, sc, args=None, progress=None) -> tuple[dict, object]:
        from .cvp import make_grid
        from .cvp.solve import solve_cvp
        from .range_problem import range_ocp
        ocp = range_ocp(af, sc)
        nodes = make_grid(grid, 0.0, sc.t_max, N, chi)
        opts = {"maxiter": getattr(args, "maxiter", 600)}
        if getattr(args, "hessian", None):
            opts["hessian"] = args.hessian
        count = [0]

        def cb(xk):
            count[0] += 1
            if progress is not None and count[0] % 100 == 0:
                progress(f"      iteration {count[0]}")
        t0 = time.perf_counter()
        u0 = np.full(N, min(max(4.0 * DEG, sc.de_bounds[0]), sc.de_bounds[1]))
        solver = getattr(args, "nlp_solver", "sqpglide")
        res = solve_cvp(
            ocp,
            nodes,
            u_guess=u0,
            nlp_solver=solver,
            qp_solver=getattr(args, "qp_solver", "clarabel"),
            kind=getattr(args, "interp", "pchip"),
            samples=samples,
            options=opts,
            callback=cb,
        )
        wall = time.perf_counter() - t0
        # the dense re-simulation (dt = 0.02 s) of the optimal control
        tr, s, viol, rel, feasible = _verified_summary(res.verification, af, sc)
        s.update(
            name=f"{'uniform' if grid == 'uniform' else 'nonuniform'}_N{N}"
            + ("" if chi is None else f"_chi{chi:g}"),
            grid=grid,
            N=N,
            chi=chi,
            nodes=nodes.tolist(),
            de_nodes_deg=(res.U[:, 0] / DEG).tolist(),
            converged=bool(res.nlp.success and res.nlp.certificate is not None),
            certificate=res.nlp.certificate,
            pieces=getattr(res.nlp, "pieces", None),
            hessian=getattr(res.nlp, "hessian", None),
            message=str(res.nlp.message),
            kkt=getattr(res.nlp, "kkt", None),
            nlp_max_constraint_violation=float(getattr(res.nlp, "maxcv", np.nan)),
            max_violation=viol,
            max_violation_relative=rel,
            feasible_dense=bool(feasible),
            iterations=int(getattr(res.nlp, "nit", 0)),
            nfev=int(res.nlp.nfev),
            wall_time_s=wall,
            t_s_nlp=res.t_s,
            nlp_solver=solver,
            constraint_samples=samples,
            n_constraint_rows=res.transcription.m_ineq,
            interpolation=res.transcription.kind,
            de_min_node_step_deg=float(min_node_step(res.U[:, 0])[0] / DEG),
        )
        return s, tr
    return run


#: the collocation run's mesh settings (``--colloc-*`` override them); studies start from these
COLLOCATION = {"n_intervals": 40, "degrees": 4, "max_refinements": 1, "max_points": 8000,
               "feasibility_refinements": 4}


def run_collocation(af, sc, args=None, progress=None) -> tuple[dict, object]:
    """hp LG collocation (the GPOPS comparator of Tables 4.6/4.7), verified densely."""
    from .collocation.solve import solve_collocation
    from .range_problem import range_ocp
    ocp = range_ocp(af, sc)
    de0 = min(max(5.0 * DEG, sc.de_bounds[0]), sc.de_bounds[1])
    guess = simulate(af, de0, sc)
    t_guess = float(guess.t_s) if guess.stop_reason == "ground" else 0.9 * sc.t_max

    def mesh_row(h):
        if progress is not None:
            progress(f"      mesh {h['refinement']}: {h['intervals']} intervals, {h['points']} LG points, "
                     f"{h['iterations']} SCP iterations, R_aleph = {-h['objective'] * 100:.4f} km, "
                     f"max interval error {h['max_error']:.1e}")

    def it_row(h):
        if progress is not None and h["iter"] % 10 == 0:
            progress(f"        SCP iteration {h['iter']}: violation {h['cv']:.1e}, step {h['step']:.1e}")
    t0 = time.perf_counter()
    settings = dict(
        COLLOCATION,
        n_intervals=getattr(args, "colloc_intervals", COLLOCATION["n_intervals"]),
        max_refinements=getattr(args, "colloc_refinements", COLLOCATION["max_refinements"]),
        feasibility_refinements=getattr(args, "colloc_splits", COLLOCATION["feasibility_refinements"]),
    )
    res = solve_collocation(ocp, u_guess=[de0], t_guess=t_guess, **settings,
                            scp_options={"qp_solver": getattr(args, "qp_solver", "clarabel")},
                            progress=mesh_row, callback=it_row)
    wall = time.perf_counter() - t0
    tr, s, viol, rel, feasible = _verified_summary(res.verification, af, sc)
    ev = res.transcription.evaluate(res.z)
    xf = ev["x_f"]
    s.update(
        name="collocation",
        converged=bool(res.nlp.success),
        message=str(res.nlp.message),
        kkt=res.nlp.kkt,
        nlp_max_constraint_violation=float(res.nlp.maxcv),
        max_violation=viol,
        max_violation_relative=rel,
        feasible_dense=bool(feasible),
        iterations=int(sum(h["iterations"] for h in res.history)),
        scp_iterations=int(res.nlp.nit),
        nfev=int(res.nlp.nfev),
        wall_time_s=wall,
        t_s_nlp=float(res.t_f),
        R_g_km_nlp=float(xf[P.ALEPH] / 1e3),
        R_h_km_nlp=float(xf[P.R] / 1e3),
        mesh_intervals=len(res.degrees),
        mesh_points=res.n_points,
        n_variables=int(res.transcription.n_var),
        mesh_max_error=float(np.max(res.errors)),
        mesh_history=res.history,
        mesh_degrees_histogram={int(k): int(v) for k, v in zip(*np.unique(res.degrees, return_counts=True))},
        nlp_solver="scp_sparse",
        checked_intervals=res.n_checked_intervals,
        constraint_samples=f"LG points; check points in {res.n_checked_intervals} of "
        f"{len(res.degrees)} intervals",
    )
    return s, tr


RUNS = {"max_de": run_max_de,
        "uniform_N10": _cvp_runner("uniform", 10), "uniform_N15": _cvp_runner("uniform", 15),
        "uniform_N20": _cvp_runner("uniform", 20),
        "nonuniform_N10": _cvp_runner("exponential", 10), "nonuniform_N15": _cvp_runner("exponential", 15),
        "nonuniform_N20": _cvp_runner("exponential", 20),
        "nonuniform_N20_chi400": _cvp_runner("exponential", 20, 400.0, samples="dense"),
        "collocation": run_collocation}


def _progress(quiet: bool, msg: str):
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def run_reproduce(args) -> int:
    af = get_airframe(args.airframe)
    sc = get_scenario(args.scenario)
    names = (
        list(RUNS) + ["guidance"] if not args.only else [n.strip() for n in args.only.split(",") if n.strip()]
    )
    unknown = [n for n in names if n not in RUNS and n != "guidance"]
    if unknown or not names:
        raise InputError(f"--only: unknown run name(s) {', '.join(unknown) or '(none given)'} "
                         f"(choose from {', '.join(list(RUNS) + ['guidance'])})")
    with_guidance = "guidance" in names
    names = [n for n in names if n != "guidance"]
    if getattr(args, "colloc_intervals", 40) < 1:
        raise InputError(f"--colloc-intervals: must be at least 1, got {args.colloc_intervals}")
    if getattr(args, "colloc_splits", 4) < 0:
        raise InputError(f"--colloc-splits: must be at least 0, got {args.colloc_splits}")
    if getattr(args, "colloc_refinements", 1) < 0:
        raise InputError(f"--colloc-refinements: must be at least 0, got {args.colloc_refinements}")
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
        _progress(
            args.quiet,
            f"      done in {summary['wall_time_s']:.1f} s: R_h = {summary['R_h_km']:.3f} km{flag}",
        )
    thesis = thesis_tables()
    if with_guidance:
        from .guidance.report import format_guidance, run_guidance

        _progress(
            args.quiet, "guidance: IA-SMC and PID-SMC, cases A (120 km) and B (125 km), reachable bands ..."
        )
        g = run_guidance(af, sc, out, figures=not args.no_figures)
        print(format_guidance(g))
        print()
    if not names:
        _progress(
            args.quiet, f"wrote {out / 'table_5_3.csv'}, {out / 'table_5_4.csv'}, {out / 'guidance.json'}"
        )
        return 0
    t44 = comparison_table(runs, thesis["table_4_4_constraint_maxima"], T44_ROWS)
    t45 = comparison_table(runs, thesis["table_4_5_stopping_values"], T45_ROWS)
    write_csv(out / "table_4_4.csv", *t44)
    write_csv(out / "table_4_5.csv", *t45)
    meta = {"airframe": af.name, "airframe_parameters": af.to_dict(), "scenario": sc.name,
            "nlp_solver": args.nlp_solver, "qp_solver": args.qp_solver, "runs": runs}
    by_name = {r["name"]: r for r in runs}
    gpops_vs_cvp = []
    if "collocation" in by_name:
        # Tables 4.6/4.7: the thesis' GPOPS column against our collocation, its CVP column
        # (non-uniform N = 20) against ours, and our densely constrained CVP beside them
        cmp_runs = [
            by_name[n] for n in ("collocation", "nonuniform_N20", "nonuniform_N20_chi400") if n in by_name
        ]
        t46 = dict(thesis["table_4_6_gpops_vs_cvp_constraints"], columns=["collocation", "nonuniform_N20"])
        t47 = dict(thesis["table_4_7_gpops_vs_cvp_stopping"], columns=["collocation", "nonuniform_N20"])
        write_csv(out / "table_4_6.csv", *comparison_table(cmp_runs, t46, T44_ROWS))
        write_csv(out / "table_4_7.csv", *comparison_table(cmp_runs, t47, T45_ROWS))
        gpops_vs_cvp = [(t46, t47, cmp_runs)]
    (out / "reproduce.json").write_text(json.dumps(meta, indent=2, default=float))
    print(format_table(f"Table 4.4 (constraint maxima), airframe '{af.name}'", runs,
                       thesis["table_4_4_constraint_maxima"], T44_ROWS))
    print()
    print(format_table(f"Table 4.5 (stopping values), airframe '{af.name}'", runs,
                       thesis["table_4_5_stopping_values"], T45_ROWS))
    for t46, t47, cmp_runs in gpops_vs_cvp:
        print()
        print(format_table("Table 4.6 (GPOPS vs CVP: constraint maxima; thesis GPOPS beside our collocation)",
                           cmp_runs, t46, T44_ROWS))
        print()
        print(format_table("Table 4.7 (GPOPS vs CVP: stopping values)", cmp_runs, t47, T45_ROWS))
    if not args.no_figures:
        from .plotting import plot_runs
        for f in plot_runs({k: v for k, v in trajs.items() if k != "collocation"}, sc, out):
            _progress(args.quiet, f"wrote {f}")
        if "collocation" in trajs:
            pick = [n for n in ("collocation", "nonuniform_N20", "nonuniform_N20_chi400") if n in trajs]
            for f in plot_runs({n: trajs[n] for n in pick}, sc, out, prefix="fig_gpops_vs_cvp"):
                _progress(args.quiet, f"wrote {f}")
    written = ["table_4_4.csv", "table_4_5.csv"] + (
        ["table_4_6.csv", "table_4_7.csv"] if gpops_vs_cvp else []
    )
    _progress(args.quiet, "wrote " + ", ".join(str(out / w) for w in written + ["reproduce.json"]))
    return 0
