"""The LG collocation NLP's layout: which variable and which row is what (Appendix A.2).

One :class:`LGLayout` per mesh, built by :class:`~.transcription.LGTranscription` and read by
everything that indexes its NLP: ``evaluate``, the sparse Jacobian and the block Hessian
(:mod:`.derivatives`), the multiplier transfer between meshes (:mod:`.mesh`) and the CasADi NLP
(:mod:`.ipopt`).  Arrays are per collocation point (M of them, interval by interval), per
interval (K), or per check point; row numbers are positions in ``evaluate``'s ``ceq``/``cin``.

Variables (scaled: x / x_scale, u / u_scale, t_f / t_max), interval by interval: the start state
(for the first interval only its free components, x0 being given), then the N_k LG states, then
the N_k LG controls; last, with a stopping manifold or a free final time, t_f.

Equality rows, interval by interval: the N_k x n_x collocation defects (Eq. 11, point-major),
then (not after the last interval) the n_x continuity rows x_start(k+1) - x_end(k) (Eq. 12); then,
with a stopping manifold, the stop Delta(x_f) = 0; then the boundary equalities
(:class:`sqpglide.ocp.lowering.BoundaryRows`); last the interior-time equalities.

Inequality rows, interval by interval: for each path constraint its lower-bound rows at the N_k
points, then its upper-bound rows (finite bounds only, Eq. 14); with a stopping manifold the N_k
rows Delta(x_i) >= 0.  After all intervals, the check-point rows of the checked intervals,
interval by interval, in the same per-constraint order; then the boundary inequalities; last
the interior-time inequalities.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def path_row_spec(ocp) -> tuple[np.ndarray, np.ndarray]:
    """For each inequality row a path constraint contributes at one point, in ``evaluate``'s
    order: the constraint's index and the sign (+1 for v - lower, -1 for upper - v)."""
    q, sign = [], []
    for i, pc in enumerate(ocp.path):
        if np.isfinite(pc.lower):
            q.append(i); sign.append(1.0)
        if np.isfinite(pc.upper):
            q.append(i); sign.append(-1.0)
    return np.array(q, dtype=int), np.array(sign)


@dataclass(frozen=True)
class LGLayout:
    """Index maps of one LG mesh's NLP (see the module docstring for the order).

    Per point (M): ``interval``, ``index`` (position in its interval), ``xcol`` (M, n_x) and
    ``ucol`` (M, n_u) columns, ``defect_rows`` (M, n_x), ``path_rows`` (M, n_prow) with
    ``path_q``/``path_sign`` (n_prow,) naming the constraint and side of each, ``stop_rows`` (M,)
    (or None).  Per interval (K): ``first_point``, ``degree``, ``start_cols`` (K, n_x; row 0 is
    -1 where x0 is fixed), ``continuity_rows`` (K - 1, n_x).  Check points (C, interval by interval):
    ``check_interval`` (C,), ``check_rows`` (C, n_prow).  Scalars: ``i_tf`` (or None),
    ``stop_row`` (the terminal stop's equality row, or None), ``n_var``, ``m_eq``, ``m_ineq``.
    Boundary rows: ``boundary_eq_rows`` and ``boundary_ineq_rows`` (in the order of
    :meth:`sqpglide.ocp.lowering.BoundaryRows.rows`); the interior-time constraints' rows
    ``interior_eq_rows`` and ``interior_ineq_rows`` (the same order).
    """
    n_x: int
    n_u: int
    degree: np.ndarray
    first_point: np.ndarray
    interval: np.ndarray
    index: np.ndarray
    xcol: np.ndarray
    ucol: np.ndarray
    start_cols: np.ndarray
    i_tf: int | None
    defect_rows: np.ndarray
    continuity_rows: np.ndarray
    stop_row: int | None
    path_q: np.ndarray
    path_sign: np.ndarray
    path_rows: np.ndarray
    stop_rows: np.ndarray | None
    check_interval: np.ndarray
    check_rows: np.ndarray
    n_var: int
    m_eq: int
    m_ineq: int
    boundary_eq_rows: np.ndarray
    boundary_ineq_rows: np.ndarray
    interior_eq_rows: np.ndarray
    interior_ineq_rows: np.ndarray

    @property
    def x0_cols(self) -> np.ndarray:
        """Columns of the free initial states (the first interval's start state where not -1)."""
        return self.start_cols[0][self.start_cols[0] >= 0]

    @property
    def x0_free(self) -> np.ndarray:
        """The state components of :attr:`x0_cols`."""
        return np.flatnonzero(self.start_cols[0] >= 0)

    @property
    def n_points(self) -> int:
        return int(self.interval.size)

    @property
    def n_intervals(self) -> int:
        return int(self.degree.size)

    def interval_points(self, k: int) -> np.ndarray:
        """The point numbers of interval k."""
        return np.arange(self.first_point[k], self.first_point[k] + self.degree[k])

    def support_cols(self, k: int) -> np.ndarray:
        """Columns of interval k's state support (start state, then the LG states), (N + 1, n_x);
        in the first interval's start row -1 where x0 is not a variable."""
        return np.vstack([self.start_cols[k][None], self.xcol[self.interval_points(k)]])

    def interval_check_rows(self, k: int) -> np.ndarray:
        """The check-point rows of interval k, (n_check_k, n_prow); empty when unchecked."""
        return self.check_rows[self.check_interval == k]


def build_layout(ocp, degrees, n_checks, free_time: bool, n_boundary=(0, 0), n_interior=(0, 0)) -> LGLayout:
    """The layout of a mesh with LG points per interval ``degrees`` and ``n_checks`` check
    points per interval (0 for an unchecked one); ``n_boundary``, ``n_interior``: the numbers of
    boundary and of interior-time equality and inequality rows."""
    nx, nu = ocp.n_x, ocp.n_u
    deg = np.asarray(degrees, dtype=int)
    K, M = deg.size, int(deg.sum())
    first = np.r_[0, np.cumsum(deg)[:-1]].astype(int)
    interval = np.repeat(np.arange(K), deg)
    index = np.arange(M) - first[interval]
    xcol, ucol = np.empty((M, nx), dtype=int), np.empty((M, nu), dtype=int)
    start_cols = np.full((K, nx), -1, dtype=int)
    defect_rows = np.empty((M, nx), dtype=int)
    continuity_rows = np.empty((max(K - 1, 0), nx), dtype=int)
    q, sign = path_row_spec(ocp)
    npr = q.size
    path_rows = np.empty((M, npr), dtype=int)
    has_stop = ocp.stop is not None
    stop_rows = np.empty(M, dtype=int) if has_stop else None
    col = row_e = row_i = 0
    for k in range(K):
        N, pts = int(deg[k]), np.arange(first[k], first[k] + deg[k])
        if k > 0:
            start_cols[k] = col + np.arange(nx); col += nx
        else:
            free = ocp.free_initial
            start_cols[0, free] = col + np.arange(free.size); col += free.size
        xcol[pts] = col + np.arange(N * nx).reshape(N, nx); col += N * nx
        ucol[pts] = col + np.arange(N * nu).reshape(N, nu); col += N * nu
        defect_rows[pts] = row_e + np.arange(N * nx).reshape(N, nx); row_e += N * nx
        if k + 1 < K:
            continuity_rows[k] = row_e + np.arange(nx); row_e += nx
        path_rows[pts] = row_i + np.arange(npr * N).reshape(npr, N).T; row_i += npr * N
        if has_stop:
            stop_rows[pts] = row_i + np.arange(N); row_i += N
    i_tf = col if free_time else None
    n_var = col + int(free_time)
    stop_row = None
    if has_stop:
        stop_row = row_e; row_e += 1
    bnd_eq = row_e + np.arange(int(n_boundary[0])); row_e += int(n_boundary[0])
    int_eq = row_e + np.arange(int(n_interior[0])); row_e += int(n_interior[0])
    n_checks = np.asarray(n_checks, dtype=int)
    check_interval = np.repeat(np.arange(K), n_checks)
    check_rows = np.empty((check_interval.size, npr), dtype=int)
    c0 = 0
    for k in np.flatnonzero(n_checks):
        n_c = int(n_checks[k])
        check_rows[c0:c0 + n_c] = row_i + np.arange(npr * n_c).reshape(npr, n_c).T
        row_i += npr * n_c
        c0 += n_c
    bnd_in = row_i + np.arange(int(n_boundary[1])); row_i += int(n_boundary[1])
    int_in = row_i + np.arange(int(n_interior[1])); row_i += int(n_interior[1])
    return LGLayout(nx, nu, deg, first, interval, index, xcol, ucol, start_cols, i_tf, defect_rows,
                    continuity_rows, stop_row, q, sign, path_rows, stop_rows, check_interval, check_rows,
                    n_var, row_e, row_i, bnd_eq, bnd_in, int_eq, int_in)
