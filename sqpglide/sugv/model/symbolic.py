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


def derivative(x, de, p):
    """dx/dt, Eqs. (3.26)-(3.31) and (4.39), as a CasADi column."""
    ca = _ca()
    p = np.asarray(p, dtype=float)
    L, D, M = forces(x, de, p)
    V, alpha, Q, theta = x[P.V], x[P.ALPHA], x[P.QRATE], x[P.THETA]
    gamma = theta - alpha
    m, g = p[P.MASS], p[P.G]
    return ca.vertcat(-D / m - g * ca.sin(gamma), -L / (m * V) + g * ca.cos(gamma) / V + Q, M / p[P.IY], Q,
                      V * ca.cos(gamma), V * ca.sin(gamma), V)


def load_factor_squared(x, de, p):
    """(L^2 + D^2)/W^2, Eq. (4.43) squared."""
    p = np.asarray(p, dtype=float)
    L, D, _ = forces(x, de, p)
    W = p[P.MASS] * p[P.G]
    return (L ** 2 + D ** 2) / W ** 2
