"""Monte Carlo robustness of IA-SMC vs PID-SMC (beyond the thesis, which flies the nominal case only).

    python studies/guidance_monte_carlo.py [--runs 300] [--airframe thesis_polar_k0089]
        [--range-km 120] [--spread 0.10] [--out DIR]

The controllers are the package defaults: IA-SMC with its designed Xi, beta
(``studies/guidance_design.py``), PID-SMC with the gains of Table 5.1.

Each run perturbs the release speed, altitude and angle of attack and every aerodynamic derivative
(CL_alpha, CL_de, CD_de, k, CD0, CM_alpha, CM_Q, CM_de) by independent uniform factors in
[1 - spread, 1 + spread] (alpha: +-0.5 deg absolute), the same draws for both controllers.
Prints the terminal-error distribution and saves a histogram.  Run it where the cases are
reachable: ``--airframe thesis_polar_k0089`` at 120 or 125 km (case A, B), or the reference
airframe at 110 km (120 and 125 km are beyond its reach).
"""
import argparse
from pathlib import Path

import numpy as np

from sqpglide.guidance import simulate_guidance
from sqpglide.sugv.vehicle import get_airframe, get_scenario

AERO = ("CL_alpha", "CL_de", "CD_de", "k", "CD0", "CM_alpha", "CM_Q", "CM_de")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--range-km", type=float, default=120.0)
    ap.add_argument("--airframe", default="thesis_polar_k0089")
    ap.add_argument("--spread", type=float, default=0.10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="results")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    af0, sc0 = get_airframe(args.airframe), get_scenario("thesis")
    errs = {"ia-smc": [], "pid-smc": []}
    for i in range(args.runs):
        fac = rng.uniform(1 - args.spread, 1 + args.spread, size=len(AERO) + 2)
        af = af0.with_(**{k: getattr(af0, k) * f for k, f in zip(AERO, fac)})
        x0 = sc0.x0.copy()
        x0[0] *= fac[-2]
        x0[5] *= fac[-1]
        x0[1] = np.deg2rad(rng.uniform(-0.5, 0.5))
        for c in errs:
            errs[c].append(simulate_guidance(args.range_km * 1e3, c, af, sc0, x0=x0).terminal_error_m)
    print(f"{args.runs} runs, airframe {af0.name}, intended range {args.range_km:g} km, "
          f"spread +-{100 * args.spread:g} %")
    print(f"{'controller':10s} {'median (m)':>11s} {'p90 (m)':>9s} {'max (m)':>9s} {'< 100 m':>8s}")
    for c, e in errs.items():
        e = np.array(e)
        print(
            f"{c:10s} {np.median(e):11.1f} {np.percentile(e, 90):9.1f} {e.max():9.1f} {np.mean(e < 100):8.2%}"
        )
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    bins = np.logspace(-1, np.log10(max(max(v) for v in errs.values()) + 1), 40)
    for c, e in errs.items():
        ax.hist(e, bins=bins, alpha=0.6, label=c)
    ax.set_xscale("log")
    ax.set_xlabel("terminal error |R_h(t_s) - R_intended| (m)")
    ax.set_ylabel("runs")
    ax.legend()
    fig.tight_layout()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = f"guidance_monte_carlo_{af0.name}_{args.range_km:g}km.png"
    fig.savefig(out / name, dpi=110)
    print(f"wrote {out / name}")


if __name__ == "__main__":
    main()
