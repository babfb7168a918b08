"""``sqpglide reproduce``: regenerate the thesis tables (CSV/JSON), print them, plot.

Runs (by name): ``max_de`` (uncontrolled flight, elevator held at its upper
bound).  Every run is verified on a dense grid (dt = 0.02 s) before it is
reported.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from .errors import InputError
from .reporting import T44_ROWS, T45_ROWS, comparison_table, format_table, thesis_tables, write_csv
from .simulate import simulate
from .vehicle import get_airframe, get_scenario

DEG = math.pi / 180.0
DENSE_DT = 0.02


def run_max_de(af, sc, **_) -> dict:
    """The uncontrolled flight with the elevator held at its upper bound (Table 4.4/4.5 column 1)."""
    t0 = time.perf_counter()
    tr = simulate(af, sc.de_bounds[1], sc, dt=DENSE_DT)
    s = tr.summary()
    s.update(name="max_de", converged=True, kkt=None, iterations=0, nfev=1,
             wall_time_s=time.perf_counter() - t0, max_violation=None)
    return s, tr


RUNS = {"max_de": run_max_de}


def _progress(quiet: bool, msg: str):
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def run_reproduce(args) -> int:
    af = get_airframe(args.airframe)
    sc = get_scenario(args.scenario)
    names = list(RUNS) if not args.only else [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in RUNS]
    if unknown or not names:
        raise InputError(f"--only: unknown run name(s) {', '.join(unknown) or '(none given)'} "
                         f"(choose from {', '.join(RUNS)})")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a directory")
    runs, trajs = [], {}
    for i, name in enumerate(names, 1):
        _progress(args.quiet, f"[{i}/{len(names)}] {name} ...")
        summary, tr = RUNS[name](af, sc, args=args)
        runs.append(summary)
        trajs[name] = tr
        _progress(args.quiet, f"      done in {summary['wall_time_s']:.1f} s: R_h = {summary['R_h_km']:.3f} km")
    thesis = thesis_tables()
    out.mkdir(parents=True, exist_ok=True)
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
