"""Non-uniform CVP N = 20 solved by sqpglide's SQP and by scipy SLSQP on the identical NLP.

    python studies/bench_cvp.py [--chi 53.1] [--maxiter 150] [--qp-solver clarabel] [--hessian H]
                                [--sparse] [--json]

Prints objective (glide range), iterations, function evaluations, wall time, the certificate
and the dense-grid check for both; ``--json`` prints one JSON object with keys ``sqpglide`` and
``slsqp``, each with ``R_g_km``, ``nit``, ``nfev``, ``wall_s``, ``success``, ``certificate``
(null for SLSQP).  Targets (benchmark, not test): ours certified in at most 150 iterations, at
most 0.3 x SLSQP's wall time, the same optimum.
"""
import argparse
import json
import time

import numpy as np

from sqpglide.cvp import make_grid
from sqpglide.cvp.solve import solve_cvp
from sqpglide.sugv.range_problem import range_ocp
from sqpglide.ocp.verify import worst_violation

DEG = np.pi / 180


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=20)
    ap.add_argument("--chi", type=float, default=None, help="spacing factor (default: Table 4.1)")
    ap.add_argument("--maxiter", type=int, default=600)
    ap.add_argument("--qp-solver", default="clarabel")
    ap.add_argument("--airframe", default="reference")
    ap.add_argument(
        "--samples",
        default="nodes",
        choices=["nodes", "dense"],
        help="path-constraint samples (default: the CVP nodes, as in reproduce's thesis-grid runs)",
    )
    ap.add_argument("--hessian", default=None,
                    help="our SQP's Hessian (default: the CVP default of sqpglide.cvp.solve)")
    ap.add_argument("--sparse", action="store_true", help="sparse Jacobians and QPs in our SQP")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    ocp = range_ocp(args.airframe)
    nodes = make_grid("exponential", 0, ocp.t_max, args.N, args.chi)
    u0 = np.full(args.N, 4.0 * DEG)
    rows = []
    for solver in ("sqpglide", "slsqp"):
        t0 = time.perf_counter()
        opts = {"maxiter": args.maxiter}
        if solver == "sqpglide":
            opts.update({"sparse": args.sparse, **({"hessian": args.hessian} if args.hessian else {})})
        r = solve_cvp(ocp, nodes,
                      {"nlp_solver": solver, "qp_solver": args.qp_solver, "samples": args.samples,
                       "sqp": opts}, u_guess=u0)
        wall = time.perf_counter() - t0
        rows.append(
            (
                solver,
                -r.nlp.fun * ocp.objective_scale / 1e3,
                r.nlp.nit,
                r.nlp.nfev,
                wall,
                bool(r.nlp.success),
                float(getattr(r.nlp, "maxcv", np.nan)),
                worst_violation(r.verification),
                r.t_s,
                getattr(r.nlp, "certificate", None),
                getattr(r.nlp, "hessian", None),
            )
        )
    if args.json:
        print(json.dumps({s: {"R_g_km": f, "nit": int(nit), "nfev": int(nfev), "wall_s": wall, "success": ok,
                              "certificate": cert, "t_s": ts, "dense_violation_relative": dv,
                              "hessian": hess}
                          for s, f, nit, nfev, wall, ok, cv, dv, ts, cert, hess in rows}))
        return
    print(f"non-uniform CVP N={args.N}, chi={args.chi or 'Table 4.1'}, samples {args.samples}, airframe "
          f"{args.airframe}, maxiter {args.maxiter}, QP backend {args.qp_solver}")
    print(f"{'solver':10s} {'R_g (km)':>10s} {'t_s (s)':>9s} {'nit':>5s} {'nfev':>6s} {'wall (s)':>9s} "
          f"{'success':>8s} {'certificate':>12s} {'NLP maxcv':>10s} {'dense viol (rel)':>17s}")
    for s, f, nit, nfev, wall, ok, cv, dv, ts, cert, hess in rows:
        print(f"{s:10s} {f:10.4f} {ts:9.3f} {nit:5d} {nfev:6d} {wall:9.1f} {ok!s:>8s} {str(cert):>12s} "
              f"{cv:10.2e} {dv:17.2e}")
    a, b = rows
    print(f"relative objective difference {abs(a[1] - b[1]) / abs(b[1]):.2e} (target <= 1e-4); "
          f"wall-time ratio sqpglide/slsqp {a[4] / b[4]:.2f} (target <= 1)")


if __name__ == "__main__":
    main()
