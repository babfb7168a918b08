"""``sqpglide reproduce`` end to end, one run after the other and one run per core.

    python studies/bench_reproduce.py [--jobs 1,2] [--only RUNS] [--no-figures] [--json]

Runs the command once per ``--jobs`` value (default ``1`` and the number of cores), each into
its own temporary directory, and prints the end-to-end wall time, the sum of the runs' own wall
times, the longest run, and whether every record agrees with those of the first ``--jobs`` value
apart from the times (all fields and arrays compared).  ``--json`` prints one JSON object with a
row per jobs value (``jobs``, ``wall_s``, ``runs_s``, ``longest``, ``longest_s``,
``same_records``).  Target (benchmark, not test): the full reproduction in at most 4 minutes on 2
cores.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from sqpglide.runs.store import RunStore, without_times


def records(store: RunStore) -> dict:
    """Every record of a run store (without times) and its arrays, by run name."""
    return {r["name"]: (without_times(r), store.arrays(r["name"])) for r in store.records()}


def same(a: dict, b: dict) -> bool:
    if sorted(a) != sorted(b):
        return False
    for name, (rec, arr) in a.items():
        rec2, arr2 = b[name]
        if rec != rec2 or sorted(arr) != sorted(arr2):
            return False
        if not all(np.array_equal(arr[k], arr2[k]) for k in arr):
            return False
    return True


def main():
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", default=f"1,{cores}", help=f"comma-separated --jobs values (default 1,{cores})")
    ap.add_argument("--only", default=None, help="run names, as for sqpglide reproduce (default: all)")
    ap.add_argument("--no-figures", action="store_true", help="skip the figures")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    try:
        jobs = [int(j) for j in args.jobs.split(",")]
    except ValueError:
        ap.error(f"--jobs: expected comma-separated integers, got {args.jobs!r}")
    if not jobs or min(jobs) < 1:
        ap.error(f"--jobs: every value must be at least 1, got {args.jobs!r}")
    rows, first = [], None
    with tempfile.TemporaryDirectory() as tmp:
        for j in jobs:
            out = Path(tmp) / f"jobs{j}"
            cmd = [sys.executable, "-m", "sqpglide.cli", "reproduce", "--out", str(out), "--jobs", str(j),
                   "--quiet"] + (["--only", args.only] if args.only else []) \
                + (["--no-figures"] if args.no_figures else [])
            t0 = time.perf_counter()
            r = subprocess.run(cmd, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if r.returncode != 0:
                sys.exit(f"bench_reproduce: --jobs {j} failed: {r.stderr.strip().splitlines()[-1]}")
            store = RunStore(out)
            got = records(store)
            times = {r["name"]: r["results"]["wall_time_s"] for r in store.records()}
            longest = max(times, key=times.get)
            first = got if first is None else first
            rows.append({"jobs": j, "wall_s": wall, "runs_s": sum(times.values()), "longest": longest,
                         "longest_s": times[longest], "same_records": same(first, got)})
            if not args.json:
                print(f"--jobs {j}: {wall:6.1f} s end to end; the runs' own times sum to "
                      f"{rows[-1]['runs_s']:.1f} s, the longest {longest} {times[longest]:.1f} s; records "
                      + ("the same as with --jobs %d" % jobs[0] if rows[-1]["same_records"] else "DIFFER"),
                      flush=True)
    if args.json:
        print(json.dumps({"rows": rows}, indent=2))


if __name__ == "__main__":
    main()
