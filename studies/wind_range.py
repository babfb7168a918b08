"""Range in a moving air mass, and the speed to fly.

    python studies/wind_range.py [--winds -20,-10,0,10,20] [--shear] [--json FILE] [--figure FILE]

For each constant horizontal wind (m/s, positive: a tailwind) the collocation run of
``sqpglide reproduce`` maximizes the ground range R_h (``objective = "R_h"``, the same objective
in still air), and its optimal airspeed at mid-glide (t = t_s / 2) is compared with the
quasi-steady speed to fly at the same altitude (:func:`sqpglide.sugv.speed_to_fly.speed_to_fly`:
the tangent from (-W, 0) to the trimmed polar, within the scenario's alpha and elevator bounds).
``--shear`` adds a headwind that grows with altitude (W = -2 m/s - 2e-3 h: -22 m/s at the
release, -2 m/s at the ground), where the speed to fly is taken with the wind at the mid-glide
altitude.  ``--figure``: the airspeed profiles against time, each with the speed to fly along
its own altitude (PNG).
"""
import argparse
import json
import time

import numpy as np

import sqpglide as sg
from sqpglide.runs.config import RunConfig
from sqpglide.runs.runners import run
from sqpglide.sugv.model import params as P
from sqpglide.sugv.speed_to_fly import speed_to_fly

#: the shear case as an inline wind spec (sqpglide.sugv.wind.inline_spec)
SHEAR = "shear:speed=-2,gradient=-0.002"


def solve(label: str, wind_arg: str, af, sc) -> dict:
    cfg = RunConfig(names=("collocation",), figures=False, quiet=True, objective="R_h", wind=wind_arg)
    t0 = time.perf_counter()
    out = run("collocation", af, cfg.scenario_of(), cfg)
    s, a = out.results, out.arrays
    t, x = a["t"], a["x"]
    sc_w = cfg.scenario_of()
    p = af.parameter_vector(sc.g)
    i = int(np.argmin(np.abs(t - 0.5 * t[-1])))
    W_mid = float(sc_w.wind.horizontal(x[i, P.H], t[i]))
    stf = speed_to_fly(p, x[i, P.H], W_mid, sc.alpha_bounds, sc.de_bounds)
    return {"case": label, "R_h_km": s["R_h_km"], "R_g_km": s["R_g_km"], "t_s": s["t_s"],
            "certificate": s["certificate"], "feasible_dense": s["feasible_dense"],
            "h_mid_m": float(x[i, P.H]), "W_mid": W_mid, "V_mid": float(x[i, P.V]), "V_speed_to_fly": stf.V,
            "gap_percent": 100.0 * (x[i, P.V] / stf.V - 1.0), "wall_s": time.perf_counter() - t0,
            "profile": {"t": t.tolist(), "V": x[:, P.V].tolist(), "h": x[:, P.H].tolist()}, "wind": wind_arg}


def figure(rows, af, sc, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    p = af.parameter_vector(sc.g)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for r in rows:
        t, V, h = (np.array(r["profile"][k]) for k in ("t", "V", "h"))
        wind = RunConfig(wind=r["wind"]).scenario_of().wind
        every = max(1, t.size // 40)
        stf = [speed_to_fly(p, hh, float(wind.horizontal(hh, tt)), sc.alpha_bounds, sc.de_bounds).V
               for tt, hh in zip(t[::every], h[::every])]
        line = ax.plot(t, V, label=f"{r['case']}: R_h {r['R_h_km']:.2f} km")
        ax.plot(t[::every], stf, ":", color=line[0].get_color())
    ax.set_xlabel("t (s)")
    ax.set_ylabel("airspeed V (m/s)")
    ax.set_title("optimal airspeed (solid) and the quasi-steady speed to fly at its altitude (dotted)",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--winds", default="-20,-10,0,10,20", help="constant winds (m/s, comma separated)")
    ap.add_argument("--shear", action="store_true", help="add the headwind growing with altitude")
    ap.add_argument("--json", help="write the figures to this file")
    ap.add_argument("--figure", help="write the airspeed profiles to this PNG")
    args = ap.parse_args()
    try:
        winds = [float(w) for w in args.winds.split(",") if w.strip()]
    except ValueError:
        ap.error(f"--winds: expected numbers separated by commas, got {args.winds!r}")
    af, sc = sg.get_airframe("reference"), sg.get_scenario("thesis")
    cases = [(f"W = {w:+g} m/s", f"{w:g}") for w in winds]
    rows = []
    print(f"{'case':28s} {'R_h (km)':>9s} {'R_g (km)':>9s} {'t_s (s)':>8s} {'cert.':6s} {'h_mid (m)':>9s} "
          f"{'V_mid':>7s} {'V_stf':>7s} {'gap %':>6s} {'wall s':>6s}")
    if args.shear:
        cases.append(("shear: W = -2 - 0.002 h m/s", SHEAR))
    for label, spec in cases:
        r = solve(label, spec, af, sc)
        rows.append(r)
        print(f"{r['case']:28s} {r['R_h_km']:9.3f} {r['R_g_km']:9.3f} {r['t_s']:8.1f} "
              f"{str(r['certificate']):6s} "
              f"{r['h_mid_m']:9.0f} {r['V_mid']:7.2f} {r['V_speed_to_fly']:7.2f} {r['gap_percent']:+6.2f} "
              f"{r['wall_s']:6.1f}", flush=True)
    if args.figure:
        figure(rows, af, sc, args.figure)
    if args.json:
        with open(args.json, "w") as f:
            json.dump([{k: v for k, v in r.items() if k != "profile"} for r in rows], f, indent=1)


if __name__ == "__main__":
    main()
