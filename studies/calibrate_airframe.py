"""Reconstruct the shipped airframes from the thesis' uncontrolled flight.

    python studies/calibrate_airframe.py [--write]

Fits CL_alpha, CL_de, CD_de, CM_alpha, CM_de, CM_Q to the seven numbers of the
``max_de`` column (Tables 4.4/4.5) for three members of the (k, CD0) family:

* ``reference``:          k = 0.165, CD0 = 0.014 (zero-lift drag in the polar)
* ``thesis_polar_k0089``: k = 0.089, CD0 = 0     (the polar of Eq. 3.34)
* ``thesis_polar_k0006``: k = 0.006, CD0 = 0

The reference is fitted from a generic physical guess.  The CD0 = 0 members
are reached by continuation: from the reference fit, CD0 is set to 0 at
k = 0.006 and refitted, then k is raised in steps to 0.089, refitting at each
step.  (A direct fit of a CD0 = 0 member from the generic guess stalls in a
local minimum with t_s 1.3 % off; the continuation avoids it.)

Held for all: m = 250 kg, Iy = 100 kg m^2, S = 1.08215 m^2, cbar = 0.35 m,
CL_Q = 0.  Prints the fitted values and relative residuals; ``--write``
rewrites the TOML files under ``sqpglide/data/airframes/``.
"""
import argparse
import sys
import time
from pathlib import Path

from sqpglide.sugv.calibration import TARGET_KEYS, fit_airframe, thesis_targets
from sqpglide.sugv.vehicle import Airframe, get_airframe

MEMBERS = {
    "reference": dict(k=0.165, CD0=0.014,
                      description="Reconstructed reference airframe: k = 0.165 and CD0 = 0.014 held, "
                                  "derivatives fitted to the thesis' uncontrolled 6-deg flight."),
    "thesis_polar_k0006": dict(k=0.006, CD0=0.0,
                               description="Alternative with the thesis polar (CD0 = 0), k = 0.006 held, "
                                           "derivatives fitted to the thesis' uncontrolled 6-deg flight."),
    "thesis_polar_k0089": dict(k=0.089, CD0=0.0,
                               description="Alternative with the thesis polar (CD0 = 0), k = 0.089 held, "
                                           "derivatives fitted to the thesis' uncontrolled 6-deg flight."),
}
START = dict(mass=250.0, Iy=100.0, S=1.08215, cbar=0.35, CL_alpha=5.0, CL_Q=0.0, CL_de=0.5,
             CD_de=0.0, CM_alpha=-0.35, CM_Q=-5.0, CM_de=0.16)

TEMPLATE = """# {name}: reconstructed airframe (the thesis does not publish its airframe).
# Written by studies/calibrate_airframe.py; see PROVENANCE.md beside this file.
# Held: mass, Iy, S, cbar, CL_Q, k, CD0.  Fitted: CL_alpha, CL_de, CD_de, CM_alpha, CM_de, CM_Q.
# Relative residuals of the fit (simulated - published)/|published|:
{resid}

[airframe]
name = "{name}"
description = "{description}"
mass = {mass!r}       # kg
Iy = {Iy!r}           # kg m^2
S = {S!r}             # m^2
cbar = {cbar!r}       # m
CL_alpha = {CL_alpha!r}   # 1/rad
CL_Q = {CL_Q!r}           # 1/rad (per unit Q cbar/(2V))
CL_de = {CL_de!r}         # 1/rad
CD_de = {CD_de!r}         # 1/rad
k = {k!r}                 # induced-drag factor of CD = CD0 + k CL^2 + CD_de de
CD0 = {CD0!r}             # zero-lift drag coefficient
CM_alpha = {CM_alpha!r}   # 1/rad
CM_Q = {CM_Q!r}           # 1/rad (per unit Q cbar/(2V))
CM_de = {CM_de!r}         # 1/rad
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite the shipped TOML files")
    ap.add_argument("--from-shipped", action="store_true",
                    help="start each fit from the shipped values instead of the generic guess")
    args = ap.parse_args(argv)
    targets = thesis_targets()
    out_dir = Path(__file__).resolve().parents[1] / "sqpglide" / "data" / "airframes"
    fitted = {}
    for name, member in MEMBERS.items():
        t0 = time.time()
        nfev = 0
        if args.from_shipped:
            start = get_airframe(name)
        elif name == "reference":
            start = Airframe(name=name, description=member["description"], k=member["k"],
                             CD0=member["CD0"], **START)
        elif name == "thesis_polar_k0006":
            start = fitted["reference"].with_(name=name, description=member["description"],
                                              k=member["k"], CD0=0.0)
        else:  # continuation in k from the k = 0.006 member
            start = fitted["thesis_polar_k0006"].with_(name=name, description=member["description"])
            for k in (0.02, 0.04, 0.06):
                step = fit_airframe(start.with_(k=k), targets)
                nfev += step.nfev
                start = step.airframe
            start = start.with_(k=member["k"])
        fit = fit_airframe(start, targets)
        fit.nfev += nfev
        af = fit.airframe
        fitted[name] = af
        print(f"== {name}: {fit.nfev} simulations, {time.time() - t0:.1f} s, success={fit.success}")
        for key in ("CL_alpha", "CL_de", "CD_de", "CM_alpha", "CM_de", "CM_Q"):
            print(f"   {key:9s} = {getattr(af, key): .6g}")
        for key, r in zip(TARGET_KEYS, fit.residuals):
            print(f"   {key:14s} published {targets[key]:10.4f}  residual {r: .2e}")
        if args.write:
            resid = "\n".join(f"#   {k:14s} {r: .2e}" for k, r in zip(TARGET_KEYS, fit.residuals))
            vals = af.to_dict()
            (out_dir / f"{name}.toml").write_text(TEMPLATE.format(
                name=name, description=member["description"], resid=resid, **vals))
            print(f"   wrote {out_dir / (name + '.toml')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
