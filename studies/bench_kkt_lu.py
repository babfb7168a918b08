"""The interior point's primal-dual LU on a large collocation NLP with a free final time: the
t_f column bordered (``sqpglide.collocation.kkt_lu``) against the LU of the whole matrix.

    python studies/bench_kkt_lu.py [--formulation ground_arc] [--intervals 300] [--iterations 5]

Builds the SUGV range problem's LG transcription (``--intervals`` intervals of degree 4, the
guess of a constant 5 deg elevator), forms the interior point's primal-dual matrix at its start,
and prints for both ways its size, the dense columns, the fill of the factors and the time of one
factorization, and the agreement of the two solutions; then runs ``--iterations`` iterations of
the interior point each way and prints the wall time per iteration.
"""
import argparse
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from sqpglide import get_airframe, get_scenario
from sqpglide.collocation import kkt_lu
from sqpglide.collocation.ipm import IPMOptions, InteriorPoint, ipm
from sqpglide.collocation.solve import solve_collocation
from sqpglide.sugv.range_problem import range_ocp
from sqpglide.sugv.simulate import simulate

DEG = np.pi / 180.0


class Unsolved:
    """A 'solve' that returns its start: the pipeline's transcription and first guess."""
    def __init__(self, z):
        self.x, self.fun, self.success, self.nit = z, 0.0, False, 0


def first_mesh(formulation: str, intervals: int):
    af, sc = get_airframe("reference"), get_scenario("thesis")
    guess = simulate(af, 5.0 * DEG, sc)
    col = solve_collocation(range_ocp(af, sc, formulation=formulation),
                            {"n_intervals": intervals, "n_graded": 0, "degrees": 4, "max_refinements": 0,
                             "feasibility_refinements": 0},
                            u_guess=[5.0 * DEG], t_guess=float(guess.t_s), solve=lambda tr, z: Unsolved(z))
    return col.transcription, col.z


def primal_dual_matrix(run: InteriorPoint):
    H = run.lagrangian_hessian() + sp.diags(run.sigma())
    return sp.bmat([[H, run.A.T], [run.A, None]], format="csc")


def timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--formulation", default="ground_arc")
    ap.add_argument("--intervals", type=int, default=300)
    ap.add_argument("--iterations", type=int, default=5)
    args = ap.parse_args()
    tr, z0 = first_mesh(args.formulation, args.intervals)
    M = primal_dual_matrix(InteriorPoint(tr, z0, IPMOptions()))
    dense = kkt_lu.dense_columns(M)
    print(f"{args.formulation}, {args.intervals} intervals of degree 4: {tr.n_var} NLP variables; "
          f"primal-dual matrix {M.shape[0]} x {M.shape[0]}, {M.nnz} nonzeros, dense columns {dense.size} "
          f"({', '.join(str(int(np.diff(M.indptr)[j])) for j in dense)} nonzeros)")
    rhs = np.random.default_rng(0).normal(size=M.shape[0])
    border, t_border = timed(kkt_lu.factorization, M)
    whole, t_whole = timed(spla.splu, M)
    x_b, x_w = border.solve(rhs), whole.solve(rhs)
    print(f"  bordered LU: {t_border:.3f} s, factors {border.lu.L.nnz + border.lu.U.nnz} nonzeros")
    print(f"  whole LU:    {t_whole:.3f} s, factors {whole.L.nnz + whole.U.nnz} nonzeros")
    print(f"  solutions agree to {np.linalg.norm(x_b - x_w) / np.linalg.norm(x_w):.1e} (relative)")
    default = kkt_lu.DENSE_LEAST
    for label, least in (("bordered", default), ("whole", M.shape[0] + 1)):
        kkt_lu.DENSE_LEAST = least           # above the matrix' size: no column is bordered
        res, wall = timed(lambda: ipm(tr, z0, maxiter=args.iterations))
        per = wall / max(res.nit, 1)
        print(f"  interior point, {label}: {res.nit} iterations, {per:.2f} s per iteration, "
              f"objective {res.fun:.8f}")
    kkt_lu.DENSE_LEAST = default


if __name__ == "__main__":
    main()
