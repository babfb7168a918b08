"""Can a CVP grid keep the release transient inside the Table 4.3 bounds?

    python studies/transient_feasibility.py [--airframe reference]

The release state (alpha = Q = 0, V = 216 m/s, h = 10 km) starts a short-period
transient (period ~2 s).  Only the first few CVP nodes act on it.  For each
grid this study maximizes, over the first four nodal controls (the rest held),
the worst margin over the first 25 s of

    min(Q + 1 deg/s, 1 deg/s - Q, 100 (1.007 - LF))

(Nelder-Mead from four starts, dense dt = 0.02 s).  A negative best margin
means the grid cannot satisfy the bounds through the transient: its CVP NLP
with densely checked constraints is infeasible.
"""
import argparse

import numpy as np
from scipy.optimize import minimize

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.cvp.interpolation import NodalControl

GRIDS = [(10, "exponential", None), (15, "exponential", None), (20, "exponential", None),
         (10, "uniform", None), (20, "uniform", None), (20, "exponential", 400.0)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--airframe", default="reference")
    args = ap.parse_args()
    af = sg.get_airframe(args.airframe)
    print(f"airframe {af.name}: best worst-margin over the first 25 s (>= 0: the bounds can be met)")
    print(
        f"{'grid':12s} {'N':>3s} {'chi':>6s} {'first interval (s)':>19s} "
        f"{'margin':>8s} {'Q_min':>7s} {'Q_max':>7s} {'LF_max':>7s}"
    )
    for N, kind, chi in GRIDS:
        nodes = make_grid(kind, 0, 850, N, chi)

        def flight(u):
            U = np.r_[np.clip(u, 0, 6), np.full(N - len(u), np.clip(u[-1], 0, 6))]
            return sg.simulate(
                af, NodalControl(nodes, np.deg2rad(U)), t_max=25.0, dt=0.02, stop_on_ground=False
            )

        def worst(u):
            tr = flight(u)
            q = np.rad2deg(tr.x[:, 2])
            return -min(q.min() + 1.0, 1.0 - q.max(), (1.007 - tr.LF.max()) * 100)

        best = min(
            (
                minimize(
                    worst, s, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 800}
                )
                for s in ([0.5, 3, 4, 4], [0, 2, 4, 4], [1, 4, 4, 4], [0, 1, 3, 4])
            ),
            key=lambda r: r.fun,
        )
        tr = flight(best.x)
        q = np.rad2deg(tr.x[:, 2])
        print(
            f"{kind:12s} {N:3d} {chi or '':>6} {nodes[1]:19.2f} "
            f"{-best.fun:8.3f} {q.min():7.3f} {q.max():7.3f} {tr.LF.max():7.4f}"
        )


if __name__ == "__main__":
    main()
