"""CVP node grids: uniform (4.46)-(4.47) and exponential non-uniform (4.48)-(4.51)."""
from __future__ import annotations

import math

import numpy as np

#: spacing factors of Table 4.1 by number of nodes
THESIS_CHI = {10: 108.0, 15: 56.0, 20: 53.1}


def _check(t0: float, tm: float, N: int):
    if not (isinstance(N, (int, np.integer)) and N >= 2):
        raise ValueError(f"N: need an integer number of nodes >= 2, got {N!r}")
    if not (math.isfinite(t0) and math.isfinite(tm) and tm > t0):
        raise ValueError(f"t_m: must exceed t_0, got t_0={t0!r}, t_m={tm!r}")


def uniform_grid(t0: float, tm: float, N: int) -> np.ndarray:
    """N nodes t_i = t_0 + i d_e with d_e = (t_m - t_0)/(N - 1), Eqs. (4.46)-(4.47)."""
    _check(t0, tm, N)
    de = (tm - t0) / (N - 1)                      # (4.46)
    t = t0 + de * np.arange(N)                    # (4.47)
    t[-1] = tm
    return t


def exponential_grid(t0: float, tm: float, N: int, chi: float) -> np.ndarray:
    """N exponentially spaced nodes, dense at the start, Eqs. (4.48)-(4.51).

    Upsilon = (log10(chi) - mu_0)/(N - 1) with mu_0 = 0 (4.48); l_i = mu_0 + i Upsilon (4.49);
    T_exp = 10^l - 1 (4.50); T = (t_m - t_0)/max(T_exp) T_exp (4.51), shifted by t_0.
    Larger chi gives a smaller first interval.
    """
    _check(t0, tm, N)
    if not (math.isfinite(chi) and chi > 1.0):
        raise ValueError(f"chi: the spacing factor must exceed 1, got {chi!r}")
    mu0 = 0.0
    ups = (math.log10(chi) - mu0) / (N - 1)       # (4.48)
    ell = mu0 + ups * np.arange(N)                # (4.49)
    texp = 10.0 ** ell - 1.0                      # (4.50)
    t = t0 + (tm - t0) / texp[-1] * texp          # (4.51)
    t[0], t[-1] = t0, tm
    return t


def make_grid(kind: str, t0: float, tm: float, N: int, chi: float | None = None) -> np.ndarray:
    """``kind='uniform'`` or ``'exponential'`` (chi defaults to Table 4.1 where it has N)."""
    if kind == "uniform":
        return uniform_grid(t0, tm, N)
    if kind in ("exponential", "nonuniform"):
        if chi is None:
            if N not in THESIS_CHI:
                raise ValueError(
                    f"chi: no thesis value for N={N} (Table 4.1 has {sorted(THESIS_CHI)}); give chi"
                )
            chi = THESIS_CHI[N]
        return exponential_grid(t0, tm, N, chi)
    raise ValueError(f"grid: unknown kind '{kind}' (use 'uniform' or 'exponential')")
