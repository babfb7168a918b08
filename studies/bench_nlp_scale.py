"""The SQP at scale, on two discretized NLPs with known optima:

* the hanging chain of COPS (Dolan, More & Munson 2004, problem 'chain') by the trapezoidal
  rule, n intervals: 4(n+1) variables, 3n+5 equalities, a linear objective; its continuous
  optimum is the catenary's potential (root-finding and quadrature here);
* a minimal surface (the area functional of COPS' and MINPACK-2's minimal-surface problems) on
  [-1, 1]^2 with the boundary values of Scherk's surface z = ln(cos y / cos x), piecewise
  linear on an m x m grid of triangles: (m-1)^2 variables, no constraints; its continuous
  optimum is the area of Scherk's surface over the square (quadrature, 5.69751221).

For each size: iterations, wall time and the gap to the continuous optimum of ``minimize`` with
the exact Hessian, the default dense BFGS, the partitioned BFGS over the chain's intervals
(its ``elements``; the surface's triangles are not stated as elements) and the limited-memory
BFGS (``lbfgs``), of SciPy's
SLSQP and trust-constr (exact Hessian), and of IPOPT (CasADi, exact Hessian) on the identical
NLP, with IPOPT's build time apart; and the growth exponent of each wall time in the number of
variables (least squares on log-log).

    python studies/bench_nlp_scale.py [--n 25,50,100,200,400,800] [--m 10,20,40,57]
        [--bfgs-max 100] [--lbfgs-max 400] [--partitioned-max 25] [--slsqp-max 50] [--trust-max 200]
        [--json FILE]

The minimize runs use Clarabel with sparse matrices; the quasi-Newton runs, SLSQP and
trust-constr are run only up to the given sizes (``--*-max``: chain n, or the minimal surface's
m times 5; their matrices or iterations grow with the size).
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

    def elements(self, z) -> list:
        """The chain as a partially separable NLP (``minimize``'s ``elements``): interval i's
        element has the variables (u_i, u_i+1, x1_i, x1_i+1) and the curved parts of its x2 and
        x3 rows (the linear parts carry no curvature and are left out)."""
        u, x1, _, _ = self.split(z)
        n, N, h = self.n, self.N, self.h
        s, ds = np.sqrt(1 + u ** 2), u / np.sqrt(1 + u ** 2)
        out = []
        for i in range(n):
            jac = -h / 2 * np.array([[x1[i] * ds[i], x1[i + 1] * ds[i + 1], s[i], s[i + 1]],
                                     [ds[i], ds[i + 1], 0.0, 0.0]])
            out.append(sg.sqp.hessian.Element(np.array([i, i + 1, N + i, N + i + 1]), np.zeros(4),
                                              np.array([n + i, 2 * n + i]), jac, np.zeros(0, dtype=int),
                                              np.zeros((0, 4))))
        return out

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


#: Scherk's surface over [-1, 1]^2: its area (scipy's dblquad of sqrt(1 + tan^2 x + tan^2 y))
SCHERK_AREA = 5.697512211587057


class MinimalSurface:
    """The area of the piecewise-linear surface over an m x m grid on [-1, 1]^2 (two triangles per
    cell), the boundary values Scherk's; z = the interior values, (m-1)^2 of them."""

    def __init__(self, m: int):
        self.m, self.h = m, 2.0 / m
        t = np.linspace(-1.0, 1.0, m + 1)
        X, Y = np.meshgrid(t, t, indexing="ij")
        self.full = np.log(np.cos(Y) / np.cos(X))
        self.full[1:-1, 1:-1] = 0.0
        idx = -np.ones((m + 1, m + 1), dtype=int)
        idx[1:-1, 1:-1] = np.arange((m - 1) ** 2).reshape(m - 1, m - 1)
        i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
        i, j = i.ravel(), j.ravel()
        # each triangle's corners (origin, x-neighbour, y-neighbour of the difference quotients)
        lower = (np.c_[i, j], np.c_[i + 1, j], np.c_[i, j + 1])
        upper = (np.c_[i + 1, j + 1], np.c_[i, j + 1], np.c_[i + 1, j])
        self.tri = [np.concatenate([lo, up]) for lo, up in zip(lower, upper)]
        self.sign = np.r_[np.ones(m * m), -np.ones(m * m)]         # upper triangles look back
        self.idx = idx
        self.n = (m - 1) ** 2

    def x0(self) -> np.ndarray:
        return np.zeros(self.n)

    def surface(self, z):
        v = self.full.copy()
        v[1:-1, 1:-1] = z.reshape(self.m - 1, self.m - 1)
        return v

    def slopes(self, z):
        v = self.surface(z)
        o, px, py = (v[c[:, 0], c[:, 1]] for c in self.tri)
        return self.sign * (px - o) / self.h, self.sign * (py - o) / self.h

    def objective(self, z) -> float:
        a, b = self.slopes(z)
        return float(self.h ** 2 / 2 * np.sum(np.sqrt(1 + a ** 2 + b ** 2)))

    def _corners(self):
        return [self.idx[c[:, 0], c[:, 1]] for c in self.tri]

    def gradient(self, z) -> np.ndarray:
        a, b = self.slopes(z)
        f = np.sqrt(1 + a ** 2 + b ** 2)
        w = self.h / 2 * self.sign          # d(area)/d(corner) = h^2/2 (f_a da + f_b db), da = sign/h
        o, px, py = self._corners()
        g = np.zeros(self.n)
        for k, coef in ((o, -(a + b) / f), (px, a / f), (py, b / f)):
            keep = k >= 0
            np.add.at(g, k[keep], (w * coef)[keep])
        return g

    def hessian(self, z, l_eq=None, l_ineq=None) -> sp.csr_matrix:
        a, b = self.slopes(z)
        f3 = np.sqrt(1 + a ** 2 + b ** 2) ** 3
        faa, fab, fbb = (1 + b ** 2) / f3, -a * b / f3, (1 + a ** 2) / f3
        o, px, py = self._corners()
        # the slopes' gradients over (o, px, py): a = s (px - o)/h, b = s (py - o)/h; s^2 = 1
        da, db = np.array([-1.0, 1.0, 0.0]), np.array([-1.0, 0.0, 1.0])
        corners = (o, px, py)
        rows, cols, vals = [], [], []
        for p in range(3):
            for q in range(3):
                v = 0.5 * (faa * da[p] * da[q] + fab * (da[p] * db[q] + db[p] * da[q]) + fbb * db[p] * db[q])
                keep = (corners[p] >= 0) & (corners[q] >= 0)
                rows.append(corners[p][keep]), cols.append(corners[q][keep]), vals.append(v[keep])
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(self.n, self.n))


def run_minimize(problem, hessian: str) -> dict:
    """minimize with ``hessian`` "exact", "bfgs", "lbfgs" or "partitioned-bfgs" (the chain's
    elements; Clarabel, sparse matrices)."""
    cons = ({"type": "eq", "fun": problem.constraints, "jac": problem.jacobian}
            if isinstance(problem, Chain) else ())
    kw = {"hess": problem.hessian} if hessian == "exact" else {}
    opts = {"maxiter": 300, "sparse": True, **({"hessian": hessian} if hessian != "exact" else {})}
    if hessian == "partitioned-bfgs":
        opts["elements"] = problem.elements
    t0 = time.perf_counter()
    res = sg.minimize(problem.objective, problem.x0(), jac=problem.gradient, constraints=cons,
                      qp_solver="clarabel", options=opts, **kw)
    return _row(res, t0)


def _row(res, t0: float) -> dict:
    return {"nit": int(res.nit), "wall_s": time.perf_counter() - t0, "f": float(res.fun),
            "success": bool(res.success)}


def run_slsqp(problem) -> dict:
    cons = ({"type": "eq", "fun": problem.constraints, "jac": lambda z: problem.jacobian(z).toarray()}
            if isinstance(problem, Chain) else ())
    t0 = time.perf_counter()
    res = scipy_minimize(problem.objective, problem.x0(), jac=problem.gradient, constraints=cons,
                         method="SLSQP", options={"maxiter": 300, "ftol": 1e-10})
    return _row(res, t0)


def run_trust_constr(problem) -> dict:
    """SciPy's trust-constr with the exact Hessians (of the objective, and of the constraints as
    sum_i v_i c_i'')."""
    from scipy.optimize import NonlinearConstraint
    cons = ()
    if isinstance(problem, Chain):
        cons = NonlinearConstraint(problem.constraints, 0.0, 0.0, jac=problem.jacobian,
                                   hess=lambda z, v: problem.hessian(z, -v))
        hess = lambda z: sp.csr_matrix((z.size, z.size))         # the chain's objective is linear
    else:
        hess = problem.hessian
    t0 = time.perf_counter()
    res = scipy_minimize(problem.objective, problem.x0(), jac=problem.gradient, hess=hess, constraints=cons,
                         method="trust-constr", options={"maxiter": 1000, "gtol": 1e-8, "xtol": 1e-12})
    return {"nit": int(res.nit), "wall_s": time.perf_counter() - t0, "f": float(res.fun),
            "success": bool(res.status in (1, 2))}


def run_ipopt(problem) -> dict | None:
    try:
        import casadi as ca
    except ImportError:
        return None
    z, f, g = (chain_casadi if isinstance(problem, Chain) else surface_casadi)(ca, problem)
    t0 = time.perf_counter()
    solver = ca.nlpsol("nlp", "ipopt", {"x": z, "f": f, "g": g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10})
    built = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = solver(x0=problem.x0(), lbg=0, ubg=0)
    stats = solver.stats()
    return {"nit": int(stats["iter_count"]), "wall_s": time.perf_counter() - t0, "build_s": built,
            "f": float(out["f"]), "success": bool(stats["success"])}


def chain_casadi(ca, chain: Chain):
    n, N, h = chain.n, chain.N, chain.h
    z = ca.SX.sym("z", 4 * N)
    u, x1, x2, x3 = z[:N], z[N:2 * N], z[2 * N:3 * N], z[3 * N:]
    s = ca.sqrt(1 + u ** 2)
    g = ca.vertcat(x1[1:] - x1[:-1] - h / 2 * (u[:-1] + u[1:]),
                   x2[1:] - x2[:-1] - h / 2 * (x1[:-1] * s[:-1] + x1[1:] * s[1:]),
                   x3[1:] - x3[:-1] - h / 2 * (s[:-1] + s[1:]),
                   x1[0] - A, x1[n] - B, x2[0], x3[0], x3[n] - L)
    return z, x2[n], g


def surface_casadi(ca, surf: MinimalSurface):
    m, h = surf.m, surf.h
    z = ca.SX.sym("z", surf.n)
    cell = {}
    for i in range(m + 1):
        for j in range(m + 1):
            k = surf.idx[i, j]
            cell[i, j] = z[int(k)] if k >= 0 else float(surf.full[i, j])
    terms = []
    for i in range(m):
        for j in range(m):
            a, b = (cell[i + 1, j] - cell[i, j]) / h, (cell[i, j + 1] - cell[i, j]) / h
            c, d = (cell[i + 1, j + 1] - cell[i, j + 1]) / h, (cell[i + 1, j + 1] - cell[i + 1, j]) / h
            terms += [ca.sqrt(1 + a ** 2 + b ** 2), ca.sqrt(1 + c ** 2 + d ** 2)]
    return z, h ** 2 / 2 * ca.sum1(ca.vertcat(*terms)), ca.SX(0, 1)


def growth(rows: list[dict], method: str) -> float | None:
    pts = [(r["n_var"], r[method]["wall_s"]) for r in rows if r.get(method) and r[method]["success"]]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


METHODS = ("exact", "bfgs", "partitioned", "lbfgs", "slsqp", "trust-constr", "ipopt")


def sizes_of(text: str, name: str, ap) -> list[int]:
    try:
        sizes = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        ap.error(f"--{name}: a comma-separated list of integers")
    if min(sizes, default=2) < 2:
        ap.error(f"--{name}: sizes of at least 2")
    return sizes


def run_all(problem, size: int, limits: dict) -> dict:
    """Every method on one problem; a method above its size limit is left out (None)."""
    row = {"size": size, "n_var": problem.x0().size}
    row["exact"] = run_minimize(problem, "exact")
    row["bfgs"] = run_minimize(problem, "bfgs") if size <= limits["bfgs"] else None
    row["partitioned"] = (run_minimize(problem, "partitioned-bfgs")
                          if isinstance(problem, Chain) and size <= limits["partitioned"] else None)
    row["lbfgs"] = run_minimize(problem, "lbfgs") if size <= limits["lbfgs"] else None
    row["slsqp"] = run_slsqp(problem) if size <= limits["slsqp"] else None
    row["trust-constr"] = run_trust_constr(problem) if size <= limits["trust"] else None
    row["ipopt"] = run_ipopt(problem)
    return row


def report(name: str, rows: list[dict], f_star: float) -> None:
    for row in rows:
        for method in METHODS:
            r = row[method]
            if r is None:
                continue
            gap = abs(r["f"] - f_star) / abs(f_star)
            flag = "" if r["success"] else "  (not converged)"
            build = f"  (build {r['build_s']:.2f} s)" if "build_s" in r else ""
            print(f"{name:8s} {row['size']:5d} {row['n_var']:6d} {method:>13s} {r['nit']:5d} "
                  f"{r['wall_s']:9.3f} {r['f']:12.8f} {gap:9.1e}{flag}{build}")
    for method in METHODS:
        e = growth(rows, method)
        if e is not None:
            print(f"{name}: wall-time growth of {method}: n_var^{e:.2f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="25,50,100,200,400,800", help="chain interval counts, comma-separated")
    ap.add_argument("--m", default="10,20,40,57", help="minimal-surface grid sizes, comma-separated")
    ap.add_argument("--bfgs-max", type=int, default=100, help="largest chain n for the dense BFGS run")
    ap.add_argument("--lbfgs-max", type=int, default=400, help="largest chain n for the lbfgs run")
    ap.add_argument("--partitioned-max", type=int, default=25,
                    help="largest chain n for the partitioned BFGS (its elastic QPs grow slow, see the docs)")
    ap.add_argument("--slsqp-max", type=int, default=50, help="largest chain n for SLSQP")
    ap.add_argument("--trust-max", type=int, default=200, help="largest chain n for trust-constr")
    ap.add_argument("--json", help="write the rows to this file")
    args = ap.parse_args()
    chains, grids = sizes_of(args.n, "n", ap), sizes_of(args.m, "m", ap)
    limits = {"bfgs": args.bfgs_max, "lbfgs": args.lbfgs_max, "slsqp": args.slsqp_max,
              "trust": args.trust_max, "partitioned": args.partitioned_max}
    f_chain = catenary_optimum()
    print(f"hanging chain (COPS), a = {A}, b = {B}, L = {L}: continuous optimum {f_chain:.8f}; "
          f"minimal surface (Scherk's boundary values): continuous optimum {SCHERK_AREA:.8f}")
    print(f"{'problem':8s} {'size':>5s} {'vars':>6s} {'method':>13s} {'iter':>5s} {'wall (s)':>9s} "
          f"{'objective':>12s} {'gap':>9s}")
    chain_rows = [run_all(Chain(n), n, limits) for n in chains]
    report("chain", chain_rows, f_chain)
    surf_limits = {k: v / 5 for k, v in limits.items()}       # m x 5 against the chain's n
    surf_rows = [run_all(MinimalSurface(m), m, surf_limits) for m in grids]
    report("surface", surf_rows, SCHERK_AREA)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"chain": {"optimum": f_chain, "rows": chain_rows},
                       "surface": {"optimum": SCHERK_AREA, "rows": surf_rows}}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
