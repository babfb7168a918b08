"""sqpglide's SQP (several QP backends) vs scipy SLSQP and trust-constr on known-optimum problems.

    python studies/bench_sqp.py [--backends osqp,clarabel,daqp,quadprog] [--json FILE]

Problem set: ``sqpglide.problems.PROBLEMS`` (Hock-Schittkowski problems and the
thesis' tank; equality-only, inequality-only, bounds-only, mixed, infeasible
starts, degenerate).  All solvers get the same inputs in scipy's convention,
finite-difference gradients where the problem has no analytic one.  A run
counts as solved when the reported point is feasible to 1e-5 and its
objective is within 1e-5 (relative) of the known optimum.
"""
import argparse
import json
import statistics
import time
import warnings

import numpy as np
from scipy.optimize import minimize as scipy_minimize

import sqpglide as sg
from sqpglide.problems import PROBLEMS


def maxcv(p, x):
    v = 0.0
    for c in p.constraints:
        val = np.atleast_1d(c["fun"](x))
        v = max(v, float(np.max(np.abs(val))) if c["type"] == "eq" else float(np.max(-val, initial=0.0)))
    if p.bounds:
        for xi, (lo, hi) in zip(x, p.bounds):
            if lo is not None:
                v = max(v, lo - xi)
            if hi is not None:
                v = max(v, xi - hi)
    return max(v, 0.0)


def run(solver, p):
    kw = p.kwargs()
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if solver.startswith("sqpglide:"):
            r = sg.minimize(**kw, qp_solver=solver.split(":")[1])
        elif solver == "slsqp":
            r = scipy_minimize(method="SLSQP", options={"maxiter": 500}, **kw)
        else:
            r = scipy_minimize(method="trust-constr", options={"maxiter": 3000}, **kw)
    dt = time.perf_counter() - t0
    ok = maxcv(p, r.x) <= 1e-5 and abs(r.fun - p.f_opt) <= 1e-5 * max(1.0, abs(p.f_opt))
    return {"problem": p.name, "category": p.category, "solver": solver, "solved": bool(ok),
            "success_flag": bool(r.success), "nit": int(getattr(r, "nit", 0)), "nfev": int(r.nfev),
            "time": dt, "fun": float(r.fun)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--backends",
        default="osqp,clarabel,daqp,quadprog",
        help="QP backends for sqpglide (osqp; clarabel = interior point; daqp/quadprog = active set)",
    )
    ap.add_argument("--json", default=None, help="also write all rows to this JSON file")
    args = ap.parse_args()
    solvers = [f"sqpglide:{b}" for b in args.backends.split(",")] + ["slsqp", "trust-constr"]
    rows = [run(s, p) for p in PROBLEMS for s in solvers]
    print(f"{len(PROBLEMS)} problems: " + ", ".join(f"{c} {sum(p.category == c for p in PROBLEMS)}"
                                               for c in sorted({p.category for p in PROBLEMS})))
    print(f"{'solver':22s} {'solved':>8s} {'median nit':>11s} {'median nfev':>12s} {'total time (s)':>15s}")
    for s in solvers:
        rs = [r for r in rows if r["solver"] == s]
        print(
            f"{s:22s} {sum(r['solved'] for r in rs):4d}/{len(rs):<3d} "
            f"{statistics.median(r['nit'] for r in rs):11.1f} "
            f"{statistics.median(r['nfev'] for r in rs):12.1f} {sum(r['time'] for r in rs):15.3f}"
        )
    ours = {r["problem"]: r for r in rows if r["solver"] == solvers[0]}
    sl = {r["problem"]: r for r in rows if r["solver"] == "slsqp"}
    ratios = [ours[k]["nfev"] / sl[k]["nfev"] for k in ours]
    ratio_of_medians = statistics.median(r["nfev"] for r in ours.values()) / statistics.median(
        r["nfev"] for r in sl.values()
    )
    print(
        f"\n{solvers[0]} vs slsqp: median nfev ratio {statistics.median(ratios):.2f} "
        f"(ratio of medians {ratio_of_medians:.2f})"
    )
    print("\nper problem (nfev; * = not solved)")
    print(
        f"{'problem':9s} {'category':17s} " + " ".join(f"{s.replace('sqpglide:', ''):>12s}" for s in solvers)
    )
    for p in PROBLEMS:
        cells = []
        for s in solvers:
            r = next(r for r in rows if r["solver"] == s and r["problem"] == p.name)
            cells.append(f"{r['nfev']:>11d}{'' if r['solved'] else '*'}{' ' if r['solved'] else ''}")
        print(f"{p.name:9s} {p.category:17s} " + " ".join(cells))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
