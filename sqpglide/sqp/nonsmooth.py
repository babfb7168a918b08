"""The certificate of a stationary point on a kink of a piecewise-smooth NLP.

Where an NLP is smooth on each of a set of polyhedral *pieces* {G x >= 0} but not across their
boundaries (the CVP NLP with PCHIP controls, Eq. 4.52, see :mod:`sqpglide.cvp.pieces`), a
solution of the smooth problem restricted to one piece that lies on the piece's boundary
(boundary rows a_k'x = 0 with a positive multiplier) is a stationary point of the whole NLP
when no direction leaving the piece across those rows descends to first order:

    L'(x; d) >= -ns_tol max(1, ||grad f||_inf)

for the Lagrangian L = f - l_eq'c_eq - l_in'c_in of the problem's own constraints (the
multipliers of the restricted solve; the piece rows and the bounds are left out), and
d = +-a_k and +-e_i for i in the support of a_k, each where 2h d stays inside the bounds.
The restricted KKT conditions give L'(x; d) >= 0 for every d inside the piece; the test adds
the directions across its boundary, where L has other one-sided derivatives.  One-sided
derivatives come from forward differences with Richardson extrapolation (steps h and 2h).
"""
from __future__ import annotations

import numpy as np

#: relative tolerance of the one-sided derivatives (descent below -NS_TOL max(1, |g|) fails)
NS_TOL = 1e-5
#: forward-difference step of the one-sided derivatives
NS_STEP = 1e-6


def bound_arrays(bounds, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds as (lb, ub) arrays with infinities (scipy pair convention or None)."""
    lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
    if bounds is not None:
        for i, (lo, hi) in enumerate(bounds):
            lb[i] = -np.inf if lo is None else lo
            ub[i] = np.inf if hi is None else hi
    return lb, ub


def off_piece_directions(a: np.ndarray, x, lb, ub, h: float = NS_STEP) -> list[np.ndarray]:
    """Unit directions across the boundary a'x = 0 (and along the coordinates it involves)
    that keep x + 2h d inside the bounds."""
    na = np.linalg.norm(a)
    cands = [a / na, -a / na]
    for i in np.flatnonzero(a):
        e = np.zeros(a.size)
        e[i] = 1.0
        cands += [e, -e]
    return [d for d in cands if np.all(x + 2 * h * d <= ub) and np.all(x + 2 * h * d >= lb)]


def lagrangian(fun, constraints, mult_eq, mult_in):
    """L(x) = f(x) - l_eq'c_eq(x) - l_in'c_in(x) for fixed multipliers (scipy constraint dicts,
    multipliers stacked in the order of the dicts)."""
    def L(x):
        val = float(fun(x))
        ie = ii = 0
        for c in constraints:
            v = np.atleast_1d(np.asarray(c["fun"](x, *c.get("args", ())), dtype=float))
            if c["type"] == "eq":
                val -= float(mult_eq[ie:ie + v.size] @ v); ie += v.size
            else:
                val -= float(mult_in[ii:ii + v.size] @ v); ii += v.size
        return val
    return L


def one_sided_derivative(L, x, d, h: float = NS_STEP, L0: float | None = None) -> float:
    """L'(x; d) by forward differences with Richardson extrapolation: 2 D(h) - D(2h)."""
    L0 = L(x) if L0 is None else L0
    D1 = (L(x + h * d) - L0) / h
    D2 = (L(x + 2 * h * d) - L0) / (2 * h)
    return 2.0 * D1 - D2


def certify_off_pieces(L, x, grad_f, rows, bounds, ns_tol: float = NS_TOL, h: float = NS_STEP) -> dict:
    """The one-sided test of the module docstring at x for the boundary ``rows`` (k, n).

    Returns ``{"rows": [{"worst", "passes", "direction", "n_directions"}, ...], "holds",
    "ns_tol", "worst"}`` with derivatives scaled by max(1, ||grad f||_inf).
    """
    x = np.asarray(x, dtype=float)
    lb, ub = bound_arrays(bounds, x.size)
    L0 = L(x)
    gscale = max(1.0, float(np.max(np.abs(grad_f), initial=0.0)))
    out = []
    for a in np.atleast_2d(rows):
        ds = off_piece_directions(a, x, lb, ub, h)
        vals = [one_sided_derivative(L, x, d, h, L0) / gscale for d in ds]
        k = int(np.argmin(vals)) if vals else -1
        out.append({"worst": float(vals[k]) if vals else 0.0, "passes": bool(not vals or vals[k] >= -ns_tol),
                    "direction": ds[k] if vals else None, "n_directions": len(ds)})
    return {"rows": out, "holds": all(r["passes"] for r in out), "ns_tol": ns_tol,
            "worst": min((r["worst"] for r in out), default=0.0)}
