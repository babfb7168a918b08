"""The SQP at scale: the hanging chain of COPS (Dolan, More & Munson 2004, problem 'chain')
discretized by the trapezoidal rule, n intervals: 4(n+1) variables, 3n+5 equalities, a linear
objective.  For each n: iterations, wall time and the gap to the continuous optimum (the catenary,
solved here by root-finding and quadrature) of ``minimize`` with the exact Hessian and with the
default BFGS, of SciPy's SLSQP and of IPOPT (CasADi, exact Hessian) on the identical NLP; and the
growth exponent of each wall time in n (least squares on log-log).

    python studies/bench_nlp_scale.py [--n 50,100,200,400] [--bfgs-max 200] [--slsqp-max 100] [--json FILE]

The minimize runs use Clarabel with sparse matrices; BFGS and SLSQP are run only up to the given
sizes (their dense matrices grow as n^2 and their iterations with n).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import scipy.sparse as sp
from scipy.integrate import quad
from scipy.optimize import fsolve
from scipy.optimize import minimize as scipy_minimize

import sqpglide as sg

A, B, L = 1.0, 3.0, 4.0          # the chain's ends x(0) = a, x(1) = b and its length


def catenary_optimum(a: float = A, b: float = B, length: float = L) -> float:
    """min int_0^1 x sqrt(1 + x'^2) dt subject to int sqrt(1 + x'^2) = length: the catenary
    x = C cosh((t - D) / C) + E through both ends with that length, and its potential."""
    def equations(p):
        C, D, E = p
        return [C * np.cosh(-D / C) + E - a, C * np.cosh((1 - D) / C) + E - b,
                C * (np.sinh((1 - D) / C) - np.sinh(-D / C)) - length]
    C, D, E = fsolve(equations, [0.3, 0.2, -1.0], xtol=1e-12)
    return quad(lambda t: (C * np.cosh((t - D) / C) + E) * np.cosh((t - D) / C), 0.0, 1.0, epsabs=1e-14)[0]


class Chain:
    """The discretized chain: z = (u, x1, x2, x3), each (n+1,); its derivatives, exact."""

    def __init__(self, n: int):
        self.n, self.h = n, 1.0 / n
        self.N = n + 1
        i = np.arange(n)
        self.i = i

    def split(self, z):
        N = self.N
        return z[:N], z[N:2 * N], z[2 * N:3 * N], z[3 * N:]

    def x0(self) -> np.ndarray:
        """COPS' start: u = 4 |b - a| (t - t_min), t_min = 1/4 (b > a), and the states it gives."""
        t = np.linspace(0.0, 1.0, self.N)
        u = 4.0 * abs(B - A) * (t - (0.25 if B > A else 0.75))
        x1 = A + np.r_[0.0, np.cumsum(self.h / 2 * (u[:-1] + u[1:]))]
        s = np.sqrt(1 + u ** 2)
        x3 = np.r_[0.0, np.cumsum(self.h / 2 * (s[:-1] + s[1:]))]
        x2 = np.r_[0.0, np.cumsum(self.h / 2 * (x1[:-1] * s[:-1] + x1[1:] * s[1:]))]
        return np.r_[u, x1, x2, x3]

    def objective(self, z) -> float:
        return float(z[-1 - self.N])                          # x2 at t = 1

    def gradient(self, z) -> np.ndarray:
        g = np.zeros(4 * self.N)
        g[3 * self.N - 1] = 1.0
        return g

    def constraints(self, z) -> np.ndarray:
        u, x1, x2, x3 = self.split(z)
        s, h = np.sqrt(1 + u ** 2), self.h
        return np.r_[x1[1:] - x1[:-1] - h / 2 * (u[:-1] + u[1:]),
                     x2[1:] - x2[:-1] - h / 2 * (x1[:-1] * s[:-1] + x1[1:] * s[1:]),
                     x3[1:] - x3[:-1] - h / 2 * (s[:-1] + s[1:]),
                     [x1[0] - A, x1[-1] - B, x2[0], x3[0], x3[-1] - L]]

    def jacobian(self, z) -> sp.csr_matrix:
        u, x1, _, _ = self.split(z)
        n, N, h, i = self.n, self.N, self.h, self.i
        s, ds = np.sqrt(1 + u ** 2), u / np.sqrt(1 + u ** 2)
        rows, cols, vals = [], [], []

        def put(r, c, v):
            rows.append(r)
            cols.append(c)
            vals.append(np.broadcast_to(v, np.shape(r)).astype(float))
        U, X1, X2, X3 = 0, N, 2 * N, 3 * N
        put(i, X1 + i + 1, 1.0), put(i, X1 + i, -1.0), put(i, U + i, -h / 2), put(i, U + i + 1, -h / 2)
        r = n + i
        put(r, X2 + i + 1, 1.0), put(r, X2 + i, -1.0)
        put(r, X1 + i, -h / 2 * s[:-1]), put(r, X1 + i + 1, -h / 2 * s[1:])
        put(r, U + i, -h / 2 * x1[:-1] * ds[:-1]), put(r, U + i + 1, -h / 2 * x1[1:] * ds[1:])
        r = 2 * n + i
        put(r, X3 + i + 1, 1.0), put(r, X3 + i, -1.0)
        put(r, U + i, -h / 2 * ds[:-1]), put(r, U + i + 1, -h / 2 * ds[1:])
        b = 3 * n + np.arange(5)
        put(b, np.array([X1, X1 + n, X2, X3, X3 + n]), 1.0)
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(3 * n + 5, 4 * N))

    def hessian(self, z, l_eq, l_ineq=None) -> sp.csr_matrix:
        """The Hessian of f - l_eq' c (f is linear): only the x2 and x3 rows are curved."""
        u, x1, _, _ = self.split(z)
        n, N, h = self.n, self.N, self.h
        lam2, lam3 = l_eq[n:2 * n], l_eq[2 * n:3 * n]
        w2 = np.zeros(N)               # each point's weight h/2 summed over the intervals it ends
        w3 = np.zeros(N)
        w2[:-1] += h / 2 * lam2
        w2[1:] += h / 2 * lam2
        w3[:-1] += h / 2 * lam3
        w3[1:] += h / 2 * lam3
        s = np.sqrt(1 + u ** 2)
        d2s, ds = 1 / s ** 3, u / s
        # -l' c'' with c = -h/2 (x1 s(u) + ...) and -h/2 s(u): + w (x1 s)'' and + w3 s''
        uu = w2 * x1 * d2s + w3 * d2s
        ux = w2 * ds
        idx = np.arange(N)
        rows = np.r_[idx, idx, N + idx]
        cols = np.r_[idx, N + idx, idx]
        return sp.csr_matrix((np.r_[uu, ux, ux], (rows, cols)), shape=(4 * N, 4 * N))


def run_minimize(chain: Chain, exact: bool) -> dict:
    cons = {"type": "eq", "fun": chain.constraints, "jac": chain.jacobian}
    t0 = time.perf_counter()
    res = sg.minimize(chain.objective, chain.x0(), jac=chain.gradient, constraints=cons, qp_solver="clarabel",
                      options={"maxiter": 300, "sparse": True}, **({"hess": chain.hessian} if exact else {}))
    return _row(res, t0)


def _row(res, t0: float) -> dict:
    return {"nit": int(res.nit), "wall_s": time.perf_counter() - t0, "f": float(res.fun),
            "success": bool(res.success)}


def run_slsqp(chain: Chain) -> dict:
    cons = {"type": "eq", "fun": chain.constraints, "jac": lambda z: chain.jacobian(z).toarray()}
    t0 = time.perf_counter()
    res = scipy_minimize(chain.objective, chain.x0(), jac=chain.gradient, constraints=cons, method="SLSQP",
                         options={"maxiter": 300, "ftol": 1e-10})
    return _row(res, t0)


def run_ipopt(chain: Chain) -> dict | None:
    try:
        import casadi as ca
    except ImportError:
        return None
    n, N, h = chain.n, chain.N, chain.h
    z = ca.SX.sym("z", 4 * N)
    u, x1, x2, x3 = z[:N], z[N:2 * N], z[2 * N:3 * N], z[3 * N:]
    s = ca.sqrt(1 + u ** 2)
    g = ca.vertcat(x1[1:] - x1[:-1] - h / 2 * (u[:-1] + u[1:]),
                   x2[1:] - x2[:-1] - h / 2 * (x1[:-1] * s[:-1] + x1[1:] * s[1:]),
                   x3[1:] - x3[:-1] - h / 2 * (s[:-1] + s[1:]),
                   x1[0] - A, x1[n] - B, x2[0], x3[0], x3[n] - L)
    t0 = time.perf_counter()
    solver = ca.nlpsol("chain", "ipopt", {"x": z, "f": x2[n], "g": g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10})
    built = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = solver(x0=chain.x0(), lbg=0, ubg=0)
    stats = solver.stats()
    return {"nit": int(stats["iter_count"]), "wall_s": time.perf_counter() - t0, "build_s": built,
            "f": float(out["f"]), "success": bool(stats["success"])}


def growth(rows: list[dict], method: str) -> float | None:
    pts = [(r["n_var"], r[method]["wall_s"]) for r in rows if r.get(method) and r[method]["success"]]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="50,100,200,400", help="interval counts, comma-separated")
    ap.add_argument("--bfgs-max", type=int, default=200, help="largest n for the BFGS run")
    ap.add_argument("--slsqp-max", type=int, default=100, help="largest n for SLSQP")
    ap.add_argument("--json", help="write the rows to this file")
    args = ap.parse_args()
    try:
        sizes = [int(v) for v in args.n.split(",") if v.strip()]
    except ValueError:
        ap.error("--n: a comma-separated list of integers")
    if not sizes or min(sizes) < 2:
        ap.error("--n: interval counts of at least 2")
    f_star = catenary_optimum()
    print(f"hanging chain (COPS), a = {A}, b = {B}, L = {L}; continuous optimum {f_star:.8f}")
    print(f"{'n':>5s} {'vars':>6s} {'method':>14s} {'iter':>5s} {'wall (s)':>9s} {'objective':>12s} "
          f"{'gap':>9s}")
    rows = []
    for n in sizes:
        chain = Chain(n)
        row = {"n": n, "n_var": 4 * (n + 1), "exact": run_minimize(chain, True),
               "bfgs": run_minimize(chain, False) if n <= args.bfgs_max else None,
               "slsqp": run_slsqp(chain) if n <= args.slsqp_max else None, "ipopt": run_ipopt(chain)}
        rows.append(row)
        for method in ("exact", "bfgs", "slsqp", "ipopt"):
            r = row[method]
            if r is None:
                continue
            gap = abs(r["f"] - f_star) / abs(f_star)
            flag = "" if r["success"] else "  (not converged)"
            print(f"{n:5d} {row['n_var']:6d} {method:>14s} {r['nit']:5d} {r['wall_s']:9.3f} {r['f']:12.8f} "
                  f"{gap:9.1e}{flag}")
    for method in ("exact", "bfgs", "slsqp", "ipopt"):
        e = growth(rows, method)
        if e is not None:
            print(f"wall-time growth of {method}: n^{e:.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"optimum": f_star, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
