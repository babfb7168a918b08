"""Aerodynamic coefficients (3.34) and forces/moment (3.32)."""
import numpy as np
from numba import njit

from . import params as P
from .atmosphere import density


@njit(cache=True)
def coefficients(V, alpha, Q, de, p):
    """Lift, drag and pitching-moment coefficients, Eq. (3.34).

    CL = CLa a + CLQ Q cbar/(2V) + CLde de;  CD = CD0 + k CL^2 + CDde de;
    CM = CMa a + CMQ Q cbar/(2V) + CMde de.  Eq. (3.34) is the case CD0 = 0 with
    k = 1/(2 pi e AR) as printed (we parameterize by k directly).
    """
    qhat = Q * p[P.CBAR] / (2.0 * V)
    CL = p[P.CL_ALPHA] * alpha + p[P.CL_Q] * qhat + p[P.CL_DE] * de
    CD = p[P.CD0] + p[P.K] * CL * CL + p[P.CD_DE] * de
    CM = p[P.CM_ALPHA] * alpha + p[P.CM_Q] * qhat + p[P.CM_DE] * de
    return CL, CD, CM


@njit(cache=True)
def forces(V, alpha, Q, h, de, p):
    """Lift L (N), drag D (N) and pitching moment M (N m), Eq. (3.32)."""
    CL, CD, CM = coefficients(V, alpha, Q, de, p)
    qS = 0.5 * density(h) * V * V * p[P.S]
    return qS * CL, qS * CD, qS * p[P.CBAR] * CM


@njit(cache=True)
def load_factor_squared(V, alpha, Q, h, de, p):
    """Square of the load factor (L^2 + D^2)/W^2, Eq. (4.43) squared.

    The square is smooth where LF itself is not (L = D = 0 at the release
    state), so optimizers constrain LF^2 <= LF_max^2.
    """
    L, D, _ = forces(V, alpha, Q, h, de, p)
    W = p[P.MASS] * p[P.G]
    return (L * L + D * D) / (W * W)


def load_factor(V, alpha, Q, h, de, p):
    """Load factor LF = sqrt(L^2 + D^2)/W, Eq. (4.43)."""
    return np.sqrt(load_factor_squared(V, alpha, Q, h, de, p))
