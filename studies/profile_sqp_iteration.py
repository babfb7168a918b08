"""Where an SQP iteration's time goes: a profile (cProfile) of ``minimize`` on the hanging chain
(studies/bench_nlp_scale.py) at about 400 and 1600 variables, and on Rosenbrock's function in
a disk (2 variables), split into the backend's own call (setup and solve), our conversion of the
problem for it, the answer check, the QP's assembly, the convexification of the Hessian, the
KKT solves of the exact Hessian, the Hessian update, the evaluations of the functions and
derivatives, and the rest; per iteration, for each backend and Hessian.

    python studies/profile_sqp_iteration.py [--n 100,400] [--backends osqp,clarabel,piqp]
                                            [--iterations 8] [--json FILE]

``ratio`` is the wall time per iteration over the backend's own time per iteration (setup and
solve): how much of an iteration is not the QP's own cost.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time
from pathlib import Path
import sys

import numpy as np

import sqpglide as sg

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_nlp_scale import Chain  # noqa: E402

#: the categories: (label, (module path ending, function name) whose cumulative time it is)
PARTS = (("backend", ("qp/solve.py", "_solve_problem")),
         ("convert", ("qp/solve.py", "attempt")),
         ("check", ("qp/problem.py", "check")),
         ("assembly", ("sqp/subproblem.py", "qp_problem")),
         ("convexify", ("sqp/subproblem.py", "qp_hessian")),
         ("kkt_ldl", ("qp/ldl.py", "solve_on_working_set_kkt")),
         ("hessian", ("sqp/solver.py", "accept")),
         ("evaluate", ("sqp/iterate.py", "evaluate")),
         ("derivatives", ("sqp/iterate.py", "with_derivatives")))


def cumulative(stats: pstats.Stats) -> dict:
    """Cumulative seconds of each category's function (summed over its entries)."""
    out = {label: 0.0 for label, _ in PARTS}
    for (path, _, name), (_, _, _, ct, _) in stats.stats.items():
        for label, (end, fn) in PARTS:
            if name == fn and path.replace("\\", "/").endswith(end):
                out[label] += ct
    out["convert"] -= out["backend"]            # attempt() includes the backend's call
    out["hessian"] -= out["derivatives"]        # accept() takes the new point's derivatives
    return out


def profile(label: str, run) -> dict:
    """Run ``run()`` (-> OptimizeResult) under cProfile: the categories per iteration."""
    pr = cProfile.Profile()
    t0 = time.perf_counter()
    pr.enable()
    res = run()
    pr.disable()
    wall = time.perf_counter() - t0
    parts = cumulative(pstats.Stats(pr))
    rows = max(len(res.history), 1)
    per = {k: v / rows for k, v in parts.items()}
    per["other"] = wall / rows - sum(per.values())
    backend = per["backend"]
    return {"case": label, "iterations": rows, "wall_s": wall, "per_iteration_s": wall / rows,
            "ratio": (wall / rows) / backend if backend > 0 else None, "parts_s": per,
            "f": float(res.fun)}


def chain_run(n: int, backend: str, hessian: str, iterations: int):
    chain = Chain(n)
    cons = {"type": "eq", "fun": chain.constraints, "jac": chain.jacobian}
    kw = {"hess": chain.hessian} if hessian == "exact" else {}
    opts = {"maxiter": iterations, "sparse": True, **({"hessian": hessian} if hessian != "exact" else {})}
    return lambda: sg.minimize(chain.objective, chain.x0(), jac=chain.gradient, constraints=cons,
                               qp_solver=backend, options=opts, **kw)


def disk_run(backend: str):
    """Rosenbrock's function in the disk x'x <= 2 from (-1.2, 1) (minimum at (1, 1))."""
    f = lambda x: 100.0 * (x[1] - x[0] ** 2) ** 2 + (1 - x[0]) ** 2
    g = lambda x: np.array([-400.0 * x[0] * (x[1] - x[0] ** 2) - 2 * (1 - x[0]), 200.0 * (x[1] - x[0] ** 2)])
    cons = {"type": "ineq", "fun": lambda x: np.array([2.0 - x @ x]), "jac": lambda x: -2.0 * x[None, :]}
    return lambda: sg.minimize(f, [-1.2, 1.0], jac=g, constraints=cons, qp_solver=backend)


def show(row: dict) -> None:
    p = row["parts_s"]
    ms = lambda v: f"{1e3 * v:8.2f}"
    ratio = f"{row['ratio']:5.2f}" if row["ratio"] is not None else "    -"
    print(f"{row['case']:34s} {row['iterations']:4d} {ms(row['per_iteration_s'])} {ratio} "
          + " ".join(ms(p[k]) for k in ("backend", "convert", "check", "assembly", "convexify", "kkt_ldl",
                                        "hessian", "evaluate", "derivatives", "other")))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="100,400", help="chain interval counts (4(n+1) variables)")
    ap.add_argument("--backends", default="osqp,clarabel,piqp", help="QP backends, comma-separated")
    ap.add_argument("--iterations", type=int, default=8, help="SQP iterations profiled per BFGS run")
    ap.add_argument("--json", help="write the rows to this file")
    args = ap.parse_args()
    try:
        sizes = [int(v) for v in args.n.split(",") if v.strip()]
    except ValueError:
        ap.error("--n: a comma-separated list of integers")
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    for b in backends:
        if b not in sg.qp.available():
            ap.error(f"--backends: {b!r} is not available (available: {', '.join(sg.qp.available())})")
    print("per iteration, ms: wall, ratio = wall / backend, then the parts")
    print(f"{'case':34s} {'its':>4s} {'wall':>8s} {'ratio':>5s} " + " ".join(
        f"{k:>8s}" for k in ("backend", "convert", "check", "assembly", "convexify", "kkt_ldl", "hessian",
                             "evaluate", "derivs", "other")))
    rows = []
    for b in backends:
        rows.append(profile(f"disk (2 vars) bfgs {b}", disk_run(b)))
        show(rows[-1])
    for n in sizes:
        size = f"chain ({4 * (n + 1)} vars)"
        for b in backends:
            rows.append(profile(f"{size} bfgs {b}", chain_run(n, b, "bfgs", args.iterations)))
            show(rows[-1])
        lbfgs = chain_run(n, backends[0], "lbfgs", args.iterations)
        rows.append(profile(f"{size} lbfgs {backends[0]}", lbfgs))
        show(rows[-1])
        rows.append(profile(f"{size} exact", chain_run(n, backends[0], "exact", 300)))
        show(rows[-1])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
