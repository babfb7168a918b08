"""Design of IA-SMC's unpublished parameters Xi (5.14) and beta (5.24) with our SQP, and what
limits the terminal accuracy of the range guidance (thesis Ch. 5, Tables 5.3/5.4).

    python studies/guidance_design.py [--airframe thesis_polar_k0089] [--robust 8] [--out results/]

Prints, for the airframe (default: the CD0 = 0 member, which reaches both cases):
1. the stability edge Xi_edge(beta) of IA-SMC (bisection) and the margin constraint;
2. the nominal design: the optimum (Xi, beta), its terminal errors, the SQP's KKT residuals;
3. the robust design over a fixed sample of perturbed airframes and release states;
4. PID-SMC with the published Table 5.1 gains and with (Kp, Ki, Kd) designed by the same procedure;
5. what limits the accuracy: dt, an actuator lag and rate limit (does anything reproduce the
   thesis' 281 m for PID-SMC?), and the glide command recomputed from the current position;
and writes the map of terminal error over (Xi, beta) (``fig_guidance_design_map.png``) and
``guidance_design.json``.  The objective never contains the thesis' numbers.
"""
import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from sqpglide.guidance import ControllerConfig, simulate_guidance
from sqpglide.guidance.design import (GAIN_MARGIN, Member, design, edge_fit, error_map,
                                      perturbed_members, stability_edge)
from sqpglide.sugv.vehicle import get_airframe

BETAS = (0.3, 1.0, 3.0, 10.0, 30.0)
#: a perturbed member enters the robust sample when the nominal design lands it within this
REACH_M = 100.0
XIS = tuple(np.geomspace(0.5, 24.0, 12))


def errors(cfg, controller, af, cases, **kw):
    return [simulate_guidance(R, controller, af, config=cfg, **kw).R_h - R for R in cases]



def fmt(e):
    return " / ".join(f"{v:+.2f}" for v in e) + " m"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--airframe", default="thesis_polar_k0089")
    ap.add_argument("--robust", type=int, default=8, help="members of the robust sample (0: skip)")
    ap.add_argument("--out", default="results")
    ap.add_argument("--cases-km", default="120,125",
                    help="intended ranges of the design (default: cases A and B of Table 5.3)")
    ap.add_argument(
        "--write",
        action="store_true",
        help="store the nominal design as this airframe's default in sqpglide/data/guidance_design.json",
    )
    args = ap.parse_args(argv)
    cases = tuple(float(v) * 1e3 for v in args.cases_km.split(","))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    af = get_airframe(args.airframe)
    nominal = [Member(af)]
    t0 = time.perf_counter()
    report = {"airframe": af.name, "cases_m": list(cases), "gain_margin": GAIN_MARGIN}

    base = ControllerConfig(Xi=1.0, beta=1.0)     # the Table 5.1 gains; Xi, beta to be designed
    edges = {b: stability_edge(replace(base, beta=b), nominal, cases=cases) for b in BETAS}
    report["xi_edge"] = edges
    print(f"airframe {af.name}: IA-SMC stability edge Xi_edge(beta) (1/s): "
          + ", ".join(f"beta {b:g}: {x:.2f}" for b, x in edges.items()))
    print(f"margin constraint: Xi <= Xi_edge(beta) / {GAIN_MARGIN:g}")

    mp = error_map("ia-smc", {"Xi": XIS, "beta": BETAS}, nominal, base=base, cases=cases)
    J = np.mean(mp["errors"] ** 2, axis=2)
    edge = edge_fit(edges)
    ok = np.array([[math.log(x) <= edge(math.log(b)) - math.log(GAIN_MARGIN) for b in BETAS] for x in XIS])
    i, j = np.unravel_index(np.argmin(np.where(ok, J, np.inf)), J.shape)
    start = replace(base, Xi=XIS[i], beta=BETAS[j])
    bounds = {"Xi": (0.1, 64.0), "beta": (0.1, 30.0)}
    nom = design("ia-smc", ("Xi", "beta"), nominal, bounds, start=start, xi_edges=edges, cases=cases)
    report["nominal_design"] = nom.summary()
    print(f"\nIA-SMC nominal design (SQP from the best admissible map point Xi {start.Xi:.2f}, "
          f"beta {start.beta:g}): Xi = {nom.values['Xi']:.3f} 1/s, beta = {nom.values['beta']:.3f} 1/deg")
    print(
        f"  terminal errors ({' / '.join(f'{c / 1e3:g}' for c in cases)} km): {fmt(nom.errors_m)};  "
        f"{nom.nit} iterations, "
        f"success {nom.success}, KKT: stationarity {nom.kkt['stationarity']:.1e}, "
        f"feasibility {nom.kkt['feasibility']:.1e}, "
        f"complementarity {nom.kkt['complementarity']:.1e}"
    )
    above = errors(replace(nom.config, Xi=nom.values["Xi"] * GAIN_MARGIN), "ia-smc", af, cases)
    print(f"  stable at Xi x {GAIN_MARGIN:g}: {max(abs(e) for e in above):.2f} m worst error there")

    if args.robust > 1:
        # members that cannot reach a case at all would dominate the mean: keep reachable ones
        cands = perturbed_members(af, "thesis", 4 * args.robust)
        sample = [m for m in cands
                  if max(abs(e) for e in errors(nom.config, "ia-smc", m.airframe, cases, x0=m.x0)) <= REACH_M]
        sample = sample[:args.robust]
        rob = design("ia-smc", ("Xi", "beta"), sample, bounds, start=nom.config, xi_edges=edges, cases=cases)
        e_nom = errors(rob.config, "ia-smc", af, cases)
        report["robust_design"] = dict(rob.summary(), nominal_errors_m=e_nom, members=len(sample),
                                       drawn=len(cands), reach_m=REACH_M)
        rms = math.sqrt(rob.objective)
        print(
            f"\nIA-SMC robust design over {len(sample)} members (+-5 % aerodynamics and release, "
            f"fixed seed, "
            f"those of {len(cands)} drawn that the nominal design brings within {REACH_M:g} m): "
            f"Xi = {rob.values['Xi']:.3f}, beta = {rob.values['beta']:.3f}; "
            f"RMS error over the sample {rms:.2f} m, "
            f"nominal {fmt(e_nom)}; success {rob.success}, stationarity {rob.kkt['stationarity']:.1e}"
        )

    pub = replace(base, beta=nom.values["beta"])    # Table 5.1 gains, the designed beta (5.24)
    e_pub = errors(pub, "pid-smc", af, cases)
    pid_bounds = {n: (getattr(pub, n) / 4, getattr(pub, n) * 4) for n in ("Kp", "Ki", "Kd")}
    pid = design("pid-smc", ("Kp", "Ki", "Kd"), nominal, pid_bounds, start=pub, cases=cases)
    report["pid_published_errors_m"] = e_pub
    report["pid_design"] = pid.summary()
    print(f"\nPID-SMC, Table 5.1 gains: {fmt(e_pub)}")
    print("PID-SMC, gains designed the same way (within x4 of Table 5.1): "
          + ", ".join(f"{n} = {v:.4f}" for n, v in pid.values.items())
          + f": {fmt(pid.errors_m)}; success {pid.success}, stationarity {pid.kkt['stationarity']:.1e}")

    print("\nwhat limits the accuracy (designed IA-SMC / Table 5.1 PID-SMC):")
    limits = {}
    for label, kw in [
        ("thesis loop, dt 0.01 s", {}),
        ("dt 0.002 s", {"dt": 0.002}),
        ("actuator lag 0.1 s", {"actuator_tau": 0.1}),
        ("rate limit 5 deg/s", {"rate_limit": math.radians(5.0)}),
        ("lag 0.2 s and rate limit 5 deg/s", {"actuator_tau": 0.2, "rate_limit": math.radians(5.0)}),
        ("command from the current position", {"retarget": True}),
    ]:
        ia_e, pid_e = errors(nom.config, "ia-smc", af, cases, **kw), errors(pub, "pid-smc", af, cases, **kw)
        limits[label] = {"ia_smc_m": ia_e, "pid_smc_m": pid_e}
        print(f"  {label:36s} IA-SMC {fmt(ia_e):22s} PID-SMC {fmt(pid_e)}")
    report["limits"] = limits

    fig_path = out / "fig_guidance_design_map.png"
    _plot_map(mp, edges, nom, fig_path, af.name)
    report["map"] = {"Xi": mp["values"][0], "beta": mp["values"][1], "errors_m": mp["errors"].tolist()}
    (out / "guidance_design.json").write_text(json.dumps(report, indent=2, default=float))
    if args.write:
        store = Path(__file__).resolve().parents[1] / "sqpglide" / "data" / "guidance_design.json"
        table = json.loads(store.read_text()) if store.exists() else {}
        table[af.name] = {"Xi": round(nom.values["Xi"], 2), "beta": round(nom.values["beta"], 2),
                          "cases_km": [c / 1e3 for c in cases], "errors_m": nom.errors_m,
                          "kkt": nom.kkt, "gain_margin": GAIN_MARGIN,
                          "xi_edge": {str(k): v for k, v in edges.items()},
                          "command": f"python studies/guidance_design.py --airframe {af.name} "
                                     f"--cases-km {args.cases_km} --write"}
        store.write_text(json.dumps(table, indent=2, sort_keys=True) + "\n")
        print(f"stored the design of {af.name} in {store}")
    print(f"\nwrote {fig_path} and {out / 'guidance_design.json'} ({time.perf_counter() - t0:.0f} s)")
    return 0


def _plot_map(mp, edges, nom, path, name):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    xi, beta = np.array(mp["values"][0]), np.array(mp["values"][1])
    worst = np.max(np.abs(mp["errors"]), axis=2)
    fig, ax = plt.subplots(figsize=(7, 5))
    c = ax.contourf(beta, xi, np.log10(worst), levels=20, cmap="viridis")
    fig.colorbar(c, ax=ax, label="log10 worst terminal error of the design cases (m)")
    bb = np.geomspace(beta.min(), beta.max(), 50)
    fit = edge_fit(edges)
    ax.plot(bb, [math.exp(fit(math.log(b))) for b in bb], "r-", label="stability edge Xi_edge(beta)")
    ax.plot(bb, [math.exp(fit(math.log(b))) / GAIN_MARGIN for b in bb], "r--",
            label=f"design limit Xi_edge / {GAIN_MARGIN:g}")
    ax.plot(list(edges), list(edges.values()), "r.", ms=8)
    ax.plot(nom.values["beta"], nom.values["Xi"], "w*", ms=14, label="SQP optimum")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("beta (1/deg)")
    ax.set_ylabel("Xi (1/s)")
    ax.set_title(f"IA-SMC terminal error over (Xi, beta), airframe {name}", fontsize=10)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
