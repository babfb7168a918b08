"""Does the collocation optimum bound the CVP optimum?  Collocation started from a CVP solution.

    python studies/collocation_from_cvp.py [--airframe thesis_polar_k0089] [--maxiter 300] \\
        [--starts cvp,default]

The PCHIP controls of a CVP grid are a subset of what the LG collocation can represent, so from
the CVP optimum's control the collocation can only gain (up to its discretization error).
This study solves the densely constrained CVP on the exponential grid with chi = 400
(``nonuniform_N20_chi400`` of ``sqpglide reproduce``), then the hp collocation of ``reproduce``
from the CVP control and stop time and from its default guess (the elevator held at 5 deg),
and prints objective, stop time and the dense check of each (``--starts`` picks the starts; on
``thesis_polar_k0089`` the default start ends in a poor local optimum whose dense-check rounds
take more than ten minutes each).  On an airframe with several local optima the default guess
can end in a poorer one; the CVP start shows whether the bound holds within the same basin.
"""
import argparse
import time

import numpy as np

from sqpglide.collocation.solve import solve_collocation
from sqpglide.cvp import make_grid
from sqpglide.cvp.solve import solve_cvp
from sqpglide.sugv.model import params as P
from sqpglide.sugv.range_problem import range_ocp
from sqpglide.runs.config import RunConfig
from sqpglide.runs.runners import collocation_options
from sqpglide.sugv.simulate import simulate
from sqpglide.sugv.vehicle import get_scenario
from sqpglide.ocp.verify import worst_violation

DEG = np.pi / 180


def _row(name, fun, t_f, ver, wall, ok):
    print(f"{name:34s}{-fun * 100:>11.4f}{ver['x_f'][P.R] / 1e3:>11.4f}{t_f:>10.2f}"
          f"{worst_violation(ver):>12.1e}{str(bool(ok)):>10s}{wall:>9.1f}", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--airframe", default="thesis_polar_k0089")
    ap.add_argument("--maxiter", type=int, default=300, help="SQP iterations of the CVP solve")
    ap.add_argument("--starts", default="cvp,default", help="collocation starts, in order: cvp, default")
    args = ap.parse_args()
    starts = [x.strip() for x in args.starts.split(",") if x.strip()]
    if not starts or any(x not in ("cvp", "default") for x in starts):
        ap.error("--starts: a comma-separated list of cvp, default")
    sc = get_scenario("thesis")
    ocp = range_ocp(args.airframe, sc)
    t0 = time.perf_counter()
    cvp = solve_cvp(ocp, make_grid("exponential", 0.0, sc.t_max, 20, 400.0),
                    {"samples": "dense", "sqp": {"maxiter": args.maxiter}}, u_guess=np.full(20, 4 * DEG))
    w_cvp = time.perf_counter() - t0
    runs = []
    guess = simulate(args.airframe, 5 * DEG, sc)
    options = {"default": ("collocation, default guess", [5 * DEG], float(guess.t_s)),
               "cvp": ("collocation, from the CVP control", cvp.control, float(cvp.t_s))}
    for name, u_guess, t_guess in (options[x] for x in starts):
        t0 = time.perf_counter()
        res = solve_collocation(
            ocp,
            collocation_options(RunConfig()),
            u_guess=u_guess,
            t_guess=t_guess,
            progress=lambda h: print(
                f"  {name}: mesh {h['refinement']}, {h['points']} points, "
                f"{h['iterations']} iterations, "
                f"R_aleph {-h['objective'] / 1e3:.4f} km",
                flush=True,
            ),
        )
        runs.append((name, res, time.perf_counter() - t0))
    print(f"\nairframe {args.airframe}")
    print(
        f"{'run':34s}{'R_g (km)':>11s}{'R_h (km)':>11s}{'t_s (s)':>10s}{'worst viol.':>12s}{'converged':>10s}"
        f"{'wall (s)':>9s}"
    )
    _row("CVP exponential N20 chi400 (dense)", cvp.nlp.fun, cvp.t_s, cvp.verification, w_cvp, cvp.nlp.success)
    for name, res, wall in runs:
        _row(name, res.nlp.fun, res.t_f, res.verification, wall, res.nlp.success)


if __name__ == "__main__":
    main()
