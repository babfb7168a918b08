"""The airframe-family map: where the constrained optimum and the guidance reachability lie over
the (k, CD0) family that the thesis' uncontrolled flight leaves open, with the thesis marked.

    python studies/family_map.py [--spec sqpglide/data/sweeps/family_map.toml] [--out results/family_map]
        [--workers 2] [--scheduler ADDRESS] [--plot-only]

Runs the sweep (``sqpglide sweep``; ``--resume`` semantics: finished tasks are kept), then reads
the store and prints, per member: the refit residual, the exponential-grid CVP optimum (N = 10,
Table 4.1 spacing) R_h and t_s, and the reachable bands of both controllers; which members, if
any, match the thesis on both (R_h of Table 4.5 within 0.5 %, and 120 and 125 km inside the
reachable band); the measured cost per task and what a larger grid would take on a cluster.
Writes ``family_map.csv`` and (through the sweep) ``fig_family_map.png`` into ``--out``.
"""
import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from sqpglide.runs.tables import thesis_tables
from sqpglide.runs.store import RunStore
from sqpglide.runs.runners import diagnosis
from sqpglide.runs.sweep import load_spec, run_sweep, write_sweep

ROOT = Path(__file__).resolve().parents[1]
#: a member matches the thesis' optimum when its R_h is within this (relative) of Table 4.5
MATCH_REL = 0.005


def member_rows(store, spec) -> list[dict]:
    rows = []
    for t in spec.tasks:
        rec = store.get(t.id)
        row = {"id": t.id, "k": t.k, "CD0": t.CD0, "status": rec["status"] if rec else "missing"}
        if rec and rec["status"] == "done":
            res = rec["results"]
            cvp = res["results"]["nonuniform_N10"]
            g = res["results"]["guidance"]
            row.update(calib=max(abs(v) for v in res["calibration"]["residuals"].values()),
                       R_h_km=cvp["R_h_km"], t_s=cvp["t_s"], certificate=cvp.get("certificate"),
                       diagnosis=diagnosis(cvp), wall_s=res["wall_time_s"])
            for label, b in g["bands"].items():
                row[f"{label}_band"] = b["band_km"]
            for line in g["rows"]:
                row[f"{line['controller']}_{line['case']}_m"] = line["terminal_error_m"]
        elif rec:
            row["error"] = rec.get("error")
        rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "sqpglide" / "data" / "sweeps" / "family_map.toml"))
    ap.add_argument("--out", default="results/family_map")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--plot-only", action="store_true", help="read the store, run nothing")
    args = ap.parse_args(argv)
    spec = load_spec(args.spec)
    if not args.plot_only:
        run_sweep(args.spec, args.out, resume=True, workers=args.workers, scheduler=args.scheduler)
    store = RunStore(args.out)
    rows = member_rows(store, spec)
    th = thesis_tables()
    t45 = th["table_4_5_stopping_values"]
    i = t45["columns"].index("nonuniform_N10")
    R_th, t_th = t45["R_h"][i], t45["t_s"][i]
    print(f"{'member':22s} {'refit':>8s} {'R_h (km)':>9s} {'t_s (s)':>8s} {'cert':>9s} "
          f"{'IA band (km)':>13s} {'PID band (km)':>14s}  match")
    done = [r for r in rows if r["status"] == "done"]
    for r in rows:
        if r["status"] != "done":
            print(f"{r['id']:22s} {r['status']}: {r.get('error')}")
            continue
        ia, pid = r.get("IA_SMC_band"), r.get("PID_SMC_band")
        # reachability with the Table 5.1 PID-SMC (no designed parameter; IA-SMC's Xi, beta are
        # designed per shipped airframe only, so its band on a new member says more about Xi)
        reach = pid is not None and pid[0] <= 120 and pid[1] >= 125
        r["matches_optimum"] = abs(r["R_h_km"] - R_th) <= MATCH_REL * R_th
        r["reaches_cases"] = reach
        band = lambda b: f"{b[0]:g}-{b[1]:g}" if b else "none"
        print(
            f"{r['id']:22s} {r['calib']:8.1e} {r['R_h_km']:9.3f} {r['t_s']:8.1f} {str(r['certificate']):>9s} "
            f"{band(ia):>13s} {band(pid):>14s}  {'optimum' if r['matches_optimum'] else '-':7s} "
            f"{'cases' if reach else '-'}"
        )
    for r in done:
        if r.get("diagnosis"):
            print(f"{r['id']}: {r['diagnosis']}")
    both = [r["id"] for r in done if r["matches_optimum"] and r["reaches_cases"]]
    print(
        f"\nthesis (Table 4.5, non-uniform N = 10): R_h {R_th} km, t_s {t_th} s; cases 120 and 125 km reached"
    )
    print("members matching the thesis on both: " + (", ".join(both) if both else "none"))
    if done:
        cost = float(np.median([r["wall_s"] for r in done]))
        print(f"\nmeasured cost: median {cost:.0f} s per task on one worker process (2-core machine); "
              f"a grid of n members takes about n x {cost:.0f} s / workers, e.g. 400 members on a "
              f"64-worker cluster: {400 * cost / 64 / 60:.0f} min")
    out = Path(args.out)
    with open(out / "family_map.csv", "w", newline="") as fh:
        keys = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("id", "k", "CD0", "status"), k))
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows([{k: (json.dumps(v) if isinstance(v, list) else v) for k, v in r.items()} for r in rows])
    write_sweep(store, spec, out)       # sweep.csv and the spec's figure, fig_family_map.png
    print(f"wrote {out / 'family_map.csv'} and {out / 'fig_family_map.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
