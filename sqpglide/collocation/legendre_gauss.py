"""Legendre-Gauss points, weights and the differentiation matrix of Appendix A.2, Eqs. (7)-(12).

The state is approximated by the Lagrange polynomial through the N LG points tau_1..tau_N
(the roots of P_N) plus the initial point tau_0 = -1 (Eq. 7); D (N x (N+1)) holds the
derivatives of those N+1 basis polynomials at the N LG points (Eq. 10), so the dynamics become
sum_i D_ki X_i = (t_f - t_0)/2 f(X_k, U_k, tau_k) (Eq. 11), and integrals (and the final state)
use the Gauss weights (Eq. 12).  Pure functions; barycentric formulas for stability.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial.legendre import leggauss


def _points(N) -> int:
    """N as a number of LG points, or the one-line error."""
    if not (isinstance(N, (int, np.integer)) and N >= 1):
        raise ValueError(f"N: need a positive integer number of points, got {N!r}")
    return int(N)


def lg_nodes_weights(N: int) -> tuple[np.ndarray, np.ndarray]:
    """The N Legendre-Gauss points in (-1, 1) and their weights (exact to degree 2N - 1)."""
    return leggauss(_points(N))


def barycentric_weights(x: np.ndarray) -> np.ndarray:
    """Barycentric weights w_j = 1 / prod_{m != j} (x_j - x_m)."""
    x = np.asarray(x, dtype=float)
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    return 1.0 / np.prod(diff, axis=1)


def lagrange_interp_matrix(support: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """L (len(pts) x len(support)) with L_ki = l_i(pts_k): values of the Lagrange basis."""
    s = np.asarray(support, dtype=float)
    p = np.asarray(pts, dtype=float)
    w = barycentric_weights(s)
    diff = p[:, None] - s[None, :]
    exact = np.abs(diff) <= 1e-14          # np.isclose(diff, 0, atol=1e-14), without its overhead
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = w[None, :] / diff
        L = terms / terms.sum(axis=1, keepdims=True)
    rows = exact.any(axis=1)
    L[rows] = exact[rows].astype(float)
    return L


def lagrange_diff_matrix(support: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """D (len(pts) x len(support)) with D_ki = l_i'(pts_k), Eq. (10).

    Evaluation points may coincide with support points (as the LG points do) or not.
    """
    s = np.asarray(support, dtype=float)
    p = np.asarray(pts, dtype=float)
    w = barycentric_weights(s)
    n = s.size
    D = np.zeros((p.size, n))
    for k, x in enumerate(p):
        d = x - s
        hit = np.flatnonzero(np.isclose(d, 0.0, atol=1e-14))
        if hit.size:
            j = hit[0]
            others = np.arange(n) != j
            D[k, others] = (w[others] / w[j]) / (s[j] - s[others])
            D[k, j] = -D[k, others].sum()
        else:
            ell = np.prod(d)                      # l(x) = prod (x - s_m)
            li = ell * w / d                      # l_i(x)
            # l_i'(x) = l_i(x) * sum_{m != i} 1/(x - s_m)
            inv = 1.0 / d
            D[k] = li * (inv.sum() - inv)
    return D


def lg_collocation(N: int) -> dict:
    """Everything one LG mesh interval needs on tau in [-1, 1].

    ``tau`` (N,) LG points, ``w`` (N,) weights, ``support`` (N+1,) = (-1, tau),
    ``D`` (N, N+1) differentiation matrix (Eq. 10).  Computed once per N (a mesh has a few
    degrees and hundreds of intervals); every call gets its own copies.
    """
    return {k: v.copy() for k, v in _lg_collocation(_points(N)).items()}


@lru_cache(maxsize=None)
def _lg_collocation(N: int) -> dict:
    tau, w = lg_nodes_weights(N)
    support = np.r_[-1.0, tau]
    return {"tau": tau, "w": w, "support": support, "D": lagrange_diff_matrix(support, tau)}
