"""The SUGV model (3.26-3.34, 4.39, 4.43) in CasADi symbols, for exact derivatives.

A second, independent implementation of the equations in :mod:`.longitudinal` and :mod:`.aero`,
used by the IPOPT cross-check of the collocation NLP (an optional extra: ``pip install
sqpglide[check]``).  Tests compare it with the numba kernels at random states.
"""
from __future__ import annotations

import numpy as np

from . import params as P
from .atmosphere import H_VERTEX, RHO_A, RHO_B, RHO_C


def _ca():
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("the IPOPT cross-check needs CasADi: pip install 'sqpglide[check]'") from exc
    return casadi


def density(h):
    """Eq. (3.33) with the continuations of :func:`sqpglide.sugv.model.atmosphere.density`."""
    ca = _ca()
    hc = ca.fmin(ca.fmax(h, 0.0), H_VERTEX)
    return RHO_A + RHO_B * hc + RHO_C * hc * hc + RHO_B * ca.fmin(h, 0.0)


def forces(x, de, p):
    """L, D, M of Eq. (3.32) with the coefficients (3.34); x is the 7-state column."""
    V, alpha, Q, h = x[P.V], x[P.ALPHA], x[P.QRATE], x[P.H]
    qhat = Q * p[P.CBAR] / (2.0 * V)
    CL = p[P.CL_ALPHA] * alpha + p[P.CL_Q] * qhat + p[P.CL_DE] * de
    CD = p[P.CD0] + p[P.K] * CL ** 2 + p[P.CD_DE] * de
    CM = p[P.CM_ALPHA] * alpha + p[P.CM_Q] * qhat + p[P.CM_DE] * de
    qS = 0.5 * density(h) * V ** 2 * p[P.S]
    return qS * CL, qS * CD, qS * p[P.CBAR] * CM


def derivative(x, de, p, t=None, wind=None):
    """dx/dt, Eqs. (3.26)-(3.31) and (4.39), as a CasADi column; in a moving air mass ``wind``
    (:class:`sqpglide.sugv.wind.Wind`) at time t, with the terms of
    :func:`sqpglide.sugv.model.longitudinal.wind_terms`."""
    ca = _ca()
    p = np.asarray(p, dtype=float)
    L, D, M = forces(x, de, p)
    V, alpha, Q, theta = x[P.V], x[P.ALPHA], x[P.QRATE], x[P.THETA]
    gamma = theta - alpha
    m, g = p[P.MASS], p[P.G]
    f = [-D / m - g * ca.sin(gamma), -L / (m * V) + g * ca.cos(gamma) / V + Q, M / p[P.IY], Q,
         V * ca.cos(gamma), V * ca.sin(gamma), V]
    if wind is not None and not wind.still:
        wx, wx_h, wx_t, wz, wz_h, wz_t = wind_symbols(x[P.H], t, wind)
        hdot = V * ca.sin(gamma) + wz
        wx_dot, wz_dot = wx_h * hdot + wx_t, wz_h * hdot + wz_t
        f[P.V] += -wx_dot * ca.cos(gamma) - wz_dot * ca.sin(gamma)
        f[P.ALPHA] += -(wx_dot * ca.sin(gamma) - wz_dot * ca.cos(gamma)) / V
        f[P.R] += wx
        f[P.H] += wz
    return ca.vertcat(*f)


def wind_symbols(h, t, wind):
    """W_x, dW_x/dh, dW_x/dt, W_z, dW_z/dh, dW_z/dt of :func:`sqpglide.sugv.model.wind.wind_at`
    as CasADi expressions; a tabulated (turbulence) component has no twin."""
    ca = _ca()
    from .wind import CONSTANT, GUST, LOG, POWER, SHEAR
    out = [0.0] * 6
    for row in wind.components:
        kind, a, b, c, d = int(row[0]), row[1], row[2], row[3], row[4]
        if kind == CONSTANT:
            out[0] += a
            out[3] += b
        elif kind == SHEAR:
            out[0] += a + b * h
            out[1] += b
        elif kind == LOG:
            out[0] += ca.if_else(h > b, a * ca.log(ca.fmax(h, b) / b) / np.log(c / b), 0.0)
            out[1] += ca.if_else(h > b, a / (ca.fmax(h, b) * np.log(c / b)), 0.0)
        elif kind == POWER:
            hp = ca.fmax(h, 1e-9)
            out[0] += ca.if_else(h > 0, a * (hp / c) ** b, 0.0)
            out[1] += ca.if_else(h > 0, a * b * (hp / c) ** (b - 1.0) / c, 0.0)
        elif kind == GUST:
            s = 2.0 * np.pi * (t - b) / c
            on = ca.logic_and(t >= b, t <= b + c)
            f, df = ca.if_else(on, 0.5 * (1.0 - ca.cos(s)), 0.0), ca.if_else(on, np.pi * ca.sin(s) / c, 0.0)
            out[0] += a * f
            out[2] += a * df
            out[3] += d * f
            out[5] += d * df
        else:
            raise ValueError("OCP.symbolic: a tabulated wind (turbulence) has no CasADi twin")
    return out


def load_factor_squared(x, de, p):
    """(L^2 + D^2)/W^2, Eq. (4.43) squared."""
    p = np.asarray(p, dtype=float)
    L, D, _ = forces(x, de, p)
    W = p[P.MASS] * p[P.G]
    return (L ** 2 + D ** 2) / W ** 2
