"""The CVP NLP's layout: which variable and which row is what (Eqs. 4.46-4.51 transcribed).

One :class:`CVPLayout` per transcription, built by :func:`build_layout` and read by everything
that indexes the NLP: the transcription's ``split``/``join``, its Jacobian and elements, the
Hessian blocks, the PCHIP piece rows and the solve on pieces.  Row numbers are positions in
``evaluate``'s ``ceq``/``cin``.

Variables (scaled: u / u_scale, x / x_scale), in this order: the nodal controls, node-major
(node i, control c); the dynamic states at the interior shooting nodes, interval by interval
(the start state of intervals 1 .. M-1); the free initial states.

Equality rows: the continuity rows S_{j+1} - x_end(j) of the dynamic states, interval by
interval (M - 1 of them), then the boundary equalities, then the interior-time equalities.
Inequality rows: the path-constraint samples, interval by interval (per sample, per constraint
its lower then its upper row, finite bounds only); with a stopping manifold one row asking for
the stop within the horizon; then the boundary inequalities; last the interior-time
inequalities.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CVPLayout:
    """Index maps of one CVP transcription's NLP (see the module docstring for the order).

    Columns: ``ucol`` (N, n_u) of the nodal controls; ``scol`` (M, n_dyn) of the shooting state
    at the start of each interval (row 0 is -1: the first interval starts at x0); ``x0_cols``
    of the free initial states; ``interval_cols`` (per interval) the variables its integration
    depends on (the nodal controls its interpolant reaches, its shooting state, for the first
    one the free initial states).  Rows: ``continuity_rows`` (M - 1, n_dyn),
    ``boundary_eq_rows``; ``path_row_start`` (M + 1,) the first path row of each interval (and
    the end), ``stop_row`` (or None), ``boundary_ineq_rows``; ``interior_eq_rows`` and
    ``interior_ineq_rows`` of the interior-time constraints.  Sizes: ``n_var``, ``m_eq``,
    ``m_ineq``.
    """
    n_u: int
    ucol: np.ndarray
    scol: np.ndarray
    x0_cols: np.ndarray
    interval_cols: tuple
    continuity_rows: np.ndarray
    boundary_eq_rows: np.ndarray
    path_row_start: np.ndarray
    stop_row: int | None
    boundary_ineq_rows: np.ndarray
    n_var: int
    m_eq: int
    m_ineq: int
    interior_eq_rows: np.ndarray
    interior_ineq_rows: np.ndarray

    @property
    def n_controls(self) -> int:
        """How many nodal-control variables there are (they come first)."""
        return int(self.ucol.size)

    @property
    def n_intervals(self) -> int:
        return int(self.scol.shape[0])

    @property
    def m_continuity(self) -> int:
        return int(self.continuity_rows.size)

    def control_of(self, col: int) -> tuple[int, int] | None:
        """(node, control) of a nodal-control column, None for any other column."""
        if col >= self.n_controls:
            return None
        return divmod(int(col), self.n_u)

    def interval_path_rows(self, j: int) -> slice:
        """The path-sample rows of interval j."""
        return slice(int(self.path_row_start[j]), int(self.path_row_start[j + 1]))


def build_layout(n_nodes: int, n_u: int, n_dyn: int, n_free0: int, deps, path_rows, has_stop: bool,
                 m_beq: int, m_bineq: int, m_ieq: int = 0, m_iineq: int = 0) -> CVPLayout:
    """The layout of a CVP transcription with ``n_nodes`` nodes and M = len(deps) shooting
    intervals; ``deps[j]``: the nodes interval j's interpolant depends on; ``path_rows[j]``: the
    rows of its path samples; ``m_beq``/``m_bineq`` and ``m_ieq``/``m_iineq``: the boundary and
    the interior-time constraints' equality and inequality rows."""
    M = len(deps)
    ucol = np.arange(n_nodes * n_u).reshape(n_nodes, n_u)
    scol = np.full((M, n_dyn), -1, dtype=int)
    if M > 1:
        scol[1:] = ucol.size + np.arange((M - 1) * n_dyn).reshape(M - 1, n_dyn)
    x0_cols = ucol.size + (M - 1) * n_dyn + np.arange(n_free0)
    n_var = ucol.size + (M - 1) * n_dyn + n_free0
    interval_cols = []
    for j, nodes in enumerate(deps):
        cols = list(ucol[np.asarray(nodes, dtype=int)].ravel())
        cols += list(scol[j]) if j > 0 else list(x0_cols)
        interval_cols.append(np.array(cols, dtype=int))
    m_cont = (M - 1) * n_dyn
    path_row_start = np.cumsum([0] + [int(k) for k in path_rows])
    n_path = int(path_row_start[-1])
    stop_row = n_path if has_stop else None
    i_bineq = n_path + (1 if has_stop else 0)
    return CVPLayout(n_u=n_u, ucol=ucol, scol=scol, x0_cols=x0_cols, interval_cols=tuple(interval_cols),
                     continuity_rows=np.arange(m_cont).reshape(max(M - 1, 0), n_dyn),
                     boundary_eq_rows=m_cont + np.arange(m_beq), path_row_start=path_row_start,
                     stop_row=stop_row, boundary_ineq_rows=i_bineq + np.arange(m_bineq),
                     n_var=n_var, m_eq=m_cont + m_beq + m_ieq, m_ineq=i_bineq + m_bineq + m_iineq,
                     interior_eq_rows=m_cont + m_beq + np.arange(m_ieq),
                     interior_ineq_rows=i_bineq + m_bineq + np.arange(m_iineq))
