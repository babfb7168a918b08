"""The closure of the range problem by CVP with a free final time.

    python studies/ground_arc_cvp.py [--N 20] [--chi 400] [--sample-dt S] [--maxiter 400] [--threads T]
                                     [--sensitivities fd|exact] [--kind pchip|linear] [--tol T]
                                     [--newton] [--json FILE]

Solves ``range_ocp(formulation="ground_arc")`` (h >= 0 on the whole flight, h(t_f) = 0, t_f free
up to t_m) by CVP: PCHIP controls on N exponentially spaced nodes of the normalized horizon
s = t / t_f (Eqs. 4.27-4.28, 4.46-4.51), multiple shooting, our SQP, the path constraints
(alpha, Q, LF and h) sampled every 0.1 s in the problem's 20 s dense window after the release
and every ``--sample-dt`` seconds after it (default t_m: none), the rest left to sample
refinement (the dense check's violation peaks become samples), and verifies the optimum
densely.  It prints the certificate, R_g, t_f, h(t_f), the lowest altitude before the final
descent, the dense check and the sample rounds; docs/reproduction.md compares them with the
closure's collocation optimum (the ``ground_arc`` run of ``sqpglide reproduce``) and with the
first-crossing CVP on fixed nodes (``nonuniform_N20_chi400``).  The dense samples of the
release transient need a grid fine at the start (``studies/transient_feasibility.py``): with
N = 10 and chi = 100 the SQP ended without a feasible point.  ``--threads`` sets the batched
integrator's threads (default: numba's, one per core); the run repeats exactly with any number
of them (docs/runs.md, "Repeatable records").  ``--sensitivities exact`` takes the NLP's first
derivatives from the tangent RK4 instead of forward differences (``CVPOptions.sensitivities``);
the final stationarity is printed with the certificate.  ``--kind linear`` makes the controls
linear between the nodes (the smooth NLP) instead of the thesis' PCHIP; ``--tol`` is the SQP's
stationarity tolerance, by default what each derivative supports (DEFAULT_TOL): 1e-6 with
forward differences, whose truncation and rounding errors put a floor of a few 1e-7 under the
stationarity (docs/reproduction.md, "Finite differences or exact sensitivities"), and 1e-8 with
exact sensitivities.  ``--newton`` gives the SQP the Hessian of the Lagrangian by coloured
forward differences of the element gradients at every iterate, its QPs on the working set's KKT
system with the inertia corrected (``sqp`` options ``hessian="fd"``, ``convexify="inertia"``): a
Newton-type SQP, whose differences are accurate with ``--sensitivities exact``.
"""
import argparse
import json
import time

import numba
import numpy as np

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.cvp.solve import path_feasible, solve_cvp
from sqpglide.errors import InputError
from sqpglide.runs.runners import closest_approach
from sqpglide.sugv.model import params as P
from sqpglide.sugv.range_problem import range_ocp

DEG = np.pi / 180
#: the SQP's default stationarity tolerance by sensitivities: what each one's precision supports
DEFAULT_TOL = {"fd": 1e-6, "exact": 1e-8}
#: the SQP options of ``--newton``
NEWTON = {"hessian": "fd", "convexify": "inertia"}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--airframe", default="reference")
    ap.add_argument("--N", type=int, default=20, help="PCHIP nodes")
    ap.add_argument("--chi", type=float, default=400.0, help="the exponential grid's chi (Eq. 4.49)")
    ap.add_argument("--sample-dt", type=float, default=None,
                    help="path samples every this many seconds after the dense window (default t_m)")
    ap.add_argument("--maxiter", type=int, default=400)
    ap.add_argument("--threads", type=int, default=None,
                    help="threads of the batched integrator (default: one per core)")
    ap.add_argument("--sensitivities", choices=("fd", "exact"), default="fd",
                    help="the NLP's first derivatives (default fd: forward differences)")
    ap.add_argument("--kind", choices=("pchip", "linear"), default="pchip",
                    help="control interpolation (default pchip, the thesis' Eqs. 4.52-4.57)")
    ap.add_argument("--tol", type=float, default=None,
                    help="the SQP's stationarity tolerance (default 1e-6 with fd, 1e-8 with exact)")
    ap.add_argument("--newton", action="store_true",
                    help="the Hessian of the Lagrangian by coloured differences of the element gradients, "
                         "QPs convexified as 'inertia' (default: the partitioned SR1)")
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args()
    if args.N < 2:
        ap.error(f"--N: at least 2 nodes, got {args.N}")
    if args.threads is not None and args.threads < 1:
        ap.error(f"--threads: at least 1, got {args.threads}")
    numba.set_num_threads(min(args.threads or numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_NUM_THREADS))
    args.tol = DEFAULT_TOL[args.sensitivities] if args.tol is None else args.tol
    if not args.tol > 0.0:
        ap.error(f"--tol: must be positive, got {args.tol}")
    if args.sample_dt is not None and not args.sample_dt > 0.0:
        ap.error(f"--sample-dt: must be positive seconds, got {args.sample_dt}")
    try:
        af, sc = sg.get_airframe(args.airframe), sg.get_scenario("thesis")
    except InputError as exc:
        ap.error(str(exc))
    guess = sg.simulate(af, 5.0 * DEG, sc)
    t_guess = float(guess.t_s)
    ocp = range_ocp(af, sc, formulation="ground_arc")
    nodes = make_grid("exponential", 0.0, 1.0, args.N, args.chi)
    sample_dt = sc.t_max if args.sample_dt is None else args.sample_dt
    t0 = time.perf_counter()
    sqp = {"maxiter": args.maxiter, "tol": args.tol, **(NEWTON if args.newton else {})}
    res = solve_cvp(ocp, nodes, {"sample_dt": sample_dt, "sqp": sqp,
                                 "sensitivities": args.sensitivities, "kind": args.kind},
                    u_guess=np.full(args.N, 4.0 * DEG), t_guess=t_guess,
                    progress=lambda line: print(line, flush=True))
    wall = time.perf_counter() - t0
    ver = res.verification
    h = ver["X"][:, P.H]
    out = {
        "N": args.N, "chi": args.chi, "sample_dt_s": sample_dt,
        "converged": bool(res.converged), "certificate": res.nlp.get("certificate"),
        "message": str(res.nlp.message), "sensitivities": args.sensitivities, "kind": args.kind,
        "hessian": res.nlp.get("hessian"), "convexify": sqp.get("convexify", "eigen"),
        "stationarity": float((res.kkt or {}).get("stationarity", np.nan)),
        "iterations": int(res.nlp.nit), "wall_s": wall,
        "R_g_km": float(ver["X"][-1, P.ALEPH] / 1000.0),
        "R_h_km": float(ver["X"][-1, P.R] / 1000.0),
        "t_f_s": float(res.t_f),
        "h_min_before_descent_m": closest_approach({"t": ver["t"], "x": ver["X"]})["h_min_before_descent_m"],
        "worst_path_violation_relative": max(v["relative"] for n, v in ver["violations"].items()
                                             if not n.startswith("boundary:")),
        "dense_feasible": path_feasible(ver),
        "h_final_m": float(h[-1]),
        "sample_rounds": res.extra.get("sample_rounds", []),
    }
    print(f"closure by CVP (exponential N = {args.N}, chi = {args.chi:g}, free t_f, {args.kind} controls, "
          f"{args.sensitivities} sensitivities, {out['hessian']} Hessian): certificate {out['certificate']}, "
          f"stationarity {out['stationarity']:.1e}, {out['iterations']} iterations, {wall:.1f} s "
          f"({out['message']})")
    print(f"  R_g {out['R_g_km']:.5f} km (R_h {out['R_h_km']:.3f} km), t_f {out['t_f_s']:.2f} s, "
          f"h(t_f) {out['h_final_m'] * 1000:.1f} mm, "
          f"lowest altitude before the final descent {out['h_min_before_descent_m']:.1f} m")
    print(f"  worst dense path violation {out['worst_path_violation_relative']:.1e} (relative); "
          f"dense-feasible: {out['dense_feasible']}")
    for row in out["sample_rounds"]:
        print(f"  round {row['round']}: {row['samples_added']} samples added, {row['constraint_rows']} rows, "
              f"{row['iterations']} iterations, violation {row['max_violation_relative']:.1e}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
