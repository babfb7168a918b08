"""The air mass: a wind W(h, t) made of components, evaluated inside the compiled kernels.

The thesis flies still air (Ch. 5, Assumption 3). A wind is the sum of components, each a row of
a float array ``w`` (K, WIND_COLS) that the numba kernels read (K = 0: still air), with the
samples of tabulated components in a second array ``table``:

=============  =========================================================================
kind           horizontal wind W_x (m/s, positive: a tailwind) and vertical W_z (positive up)
=============  =========================================================================
``constant``   W_x = a, W_z = b
``shear``      W_x = a + b h (b = dW_x/dh, 1/s)
``log``        W_x = a ln(h/z0) / ln(h_ref/z0) above z0 (b = z0, c = h_ref), 0 below
``power``      W_x = a (h/h_ref)^b above ground (c = h_ref), 0 below
``gust``       a discrete 1-cosine gust in time: W_x = a (1 - cos(2 pi (t - b)/c))/2 and
               W_z = d (1 - cos(2 pi (t - b)/c))/2 for b <= t <= b + c
``series``     W_x (e = 0) or W_z (e = 1) interpolated linearly in time between samples
               table[s : s + n] at t = a + k b (c = s, d = n): seeded turbulence
=============  =========================================================================

:func:`wind_at` returns W_x, W_z and their partial derivatives in h and t; the model's
equations in a moving air mass are :func:`sqpglide.sugv.model.longitudinal.derivatives_in_wind`.
"""
import math

import numpy as np
from numba import njit

from ...ocp.tangents import read_only

CONSTANT, SHEAR, LOG, POWER, GUST, SERIES = range(6)
KINDS = ("constant", "shear", "log", "power", "gust", "series")
#: columns of a component row: its kind, then up to five numbers (a, b, c, d, e above)
WIND_COLS = 6
#: what :func:`wind_at` returns: W_x, dW_x/dh, dW_x/dt, W_z, dW_z/dh, dW_z/dt
N_WIND = 6


@njit(cache=True)
def _series(t, t0, dt, start, n, table):
    """Linear interpolation of table[start:start + n] at t (held beyond its ends): value, slope."""
    s = (t - t0) / dt
    if s <= 0.0:
        return table[start], 0.0
    if s >= n - 1:
        return table[start + n - 1], 0.0
    k = int(s)
    f = s - k
    a, b = table[start + k], table[start + k + 1]
    return a + f * (b - a), (b - a) / dt


@njit(cache=True)
def wind_at(h, t, w, table, out):
    """The wind at altitude h (m) and time t (s) into ``out`` (N_WIND,): W_x, dW_x/dh, dW_x/dt,
    W_z, dW_z/dh, dW_z/dt, summed over the components ``w`` (module docstring)."""
    for i in range(N_WIND):
        out[i] = 0.0
    for r in range(w.shape[0]):
        kind = int(w[r, 0])
        a, b, c, d, e = w[r, 1], w[r, 2], w[r, 3], w[r, 4], w[r, 5]
        if kind == CONSTANT:
            out[0] += a
            out[3] += b
        elif kind == SHEAR:
            out[0] += a + b * h
            out[1] += b
        elif kind == LOG:
            if h > b:
                scale = a / math.log(c / b)
                out[0] += scale * math.log(h / b)
                out[1] += scale / h
        elif kind == POWER:
            if h > 0.0:
                out[0] += a * (h / c) ** b
                out[1] += a * b * (h / c) ** (b - 1.0) / c
        elif kind == GUST:
            if b <= t <= b + c:
                s = 2.0 * math.pi * (t - b) / c
                f, df = 0.5 * (1.0 - math.cos(s)), math.pi * math.sin(s) / c
                out[0] += a * f
                out[2] += a * df
                out[3] += d * f
                out[5] += d * df
        elif kind == SERIES:
            v, dv = _series(t, a, b, int(c), int(d), table)
            j = 3 if e > 0.5 else 0
            out[j] += v
            out[j + 2] += dv


def wind_array(h, t, w, table) -> np.ndarray:
    """:func:`wind_at` on stacked points: h and t broadcast together -> (..., N_WIND)."""
    h, t = read_only(h, t)
    out = np.empty((h.size, N_WIND))
    _wind_batch(np.array(h.reshape(-1)), np.array(t.reshape(-1)), w, table, out)
    return out.reshape(h.shape + (N_WIND,))


@njit(cache=True)
def _wind_batch(h, t, w, table, out):
    row = np.empty(N_WIND)
    for i in range(h.size):
        wind_at(h[i], t[i], w, table, row)
        for j in range(N_WIND):
            out[i, j] = row[j]
