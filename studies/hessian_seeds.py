"""How the partitioned SR1 Hessian starts, on one CVP NLP: iterations, evaluations, wall time.

    python studies/hessian_seeds.py [--interp linear] [--N 20] [--grid exponential] [--json]

Solves non-uniform N = 20 (Table 4.1 spacing, node-constrained, initial guess 4 deg) with the
partitioned SR1 update over the shooting intervals started from the identity, seeded by
finite-difference element Hessians (``hessian_seed``), and seeded and re-seeded where it crawls
(``hessian_reseed``, the CVP default).  With ``--interp linear`` the NLP is smooth and the
iteration counts compare the starts alone.  The comparison of the Hessian kinds themselves
(and of the QP backends) is the shipped sweep ``sqpglide/data/sweeps/solver_matrix.toml``.
"""
import argparse
import json
import time

import numpy as np

from sqpglide.cvp import make_grid
from sqpglide.cvp.solve import solve_cvp
from sqpglide.sugv.range_problem import range_ocp

DEG = np.pi / 180
CHOICES = (
    ("identity start", {"hessian": "partitioned-sr1", "hessian_seed": None}),
    ("fd seed, no re-seed", {"hessian": "partitioned-sr1", "hessian_seed": "fd", "hessian_reseed": None}),
    ("fd seed and re-seed (default)", {"hessian": "partitioned-sr1"}),
)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--interp", default="linear", choices=["linear", "pchip"])
    ap.add_argument("--N", type=int, default=20)
    ap.add_argument("--grid", default="exponential", choices=["exponential", "uniform"])
    ap.add_argument("--maxiter", type=int, default=600)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    ocp = range_ocp("reference", "thesis")
    nodes = make_grid(args.grid, 0.0, ocp.t_max, args.N)
    rows = []
    for name, opts in CHOICES:
        t0 = time.perf_counter()
        r = solve_cvp(ocp, nodes,
                      {"kind": args.interp, "samples": "nodes", "qp_solver": "clarabel",
                       "sqp": {"maxiter": args.maxiter, **opts}}, u_guess=np.full(args.N, 4.0 * DEG))
        rows.append({"hessian": name, "nit": int(r.nlp.nit), "nfev": int(r.nlp.nfev),
                     "wall_s": time.perf_counter() - t0, "R_g_km": -r.objective / 1e3,
                     "certificate": r.nlp.certificate,
                     "stationarity": float(r.nlp.kkt["stationarity"])})
    if args.json:
        print(json.dumps(rows))
        return
    print(f"{args.grid} N={args.N}, {args.interp} controls, node-constrained, 2 cores")
    print(f"{'partitioned SR1 start':36s} {'nit':>5s} {'nfev':>6s} {'wall (s)':>9s} {'R_g (km)':>10s} "
          f"{'certificate':>12s}")
    for r in rows:
        print(f"{r['hessian']:36s} {r['nit']:5d} {r['nfev']:6d} {r['wall_s']:9.1f} {r['R_g_km']:10.4f} "
              f"{str(r['certificate']):>12s}")


if __name__ == "__main__":
    main()
