"""Longitudinal equations of motion (3.26)-(3.31) with the range state (4.39)."""
import numpy as np
from numba import njit

from . import params as P
from .aero import forces


@njit(cache=True)
def derivatives(V, alpha, Q, theta, h, de, p):
    """Time derivatives of (V, alpha, Q, theta, R, h, aleph).

    Eqs. (3.26)-(3.31) divided through by m, with W = m g and the flight-path
    angle gamma = theta - alpha (so S_th C_a - C_th S_a = sin gamma and
    C_th C_a + S_th S_a = cos gamma), plus d(aleph)/dt = V, Eq. (4.39):

        dV/dt     = -D/m - g sin(gamma)                    (3.26)
        dalpha/dt = -L/(m V) + g cos(gamma)/V + Q          (3.27)
        dQ/dt     = M / Iy                                 (3.28)
        dtheta/dt = Q                                      (3.29)
        dR/dt     = V cos(gamma)                           (3.30)
        dh/dt     = V sin(gamma)                           (3.31)
        daleph/dt = V                                      (4.39)

    Works on scalars (inside the integrator) and on numpy arrays.
    """
    L, D, M = forces(V, alpha, Q, h, de, p)
    m = p[P.MASS]
    g = p[P.G]
    gamma = theta - alpha
    sg = np.sin(gamma)
    cg = np.cos(gamma)
    dV = -D / m - g * sg
    dalpha = -L / (m * V) + g * cg / V + Q
    dQ = M / p[P.IY]
    return dV, dalpha, dQ, Q, V * cg, V * sg, V


def state_derivative(x, de, p):
    """Derivative of a state array ``x`` (..., 7) under elevator ``de`` (...)."""
    x = np.asarray(x, dtype=float)
    d = derivatives(x[..., 0], x[..., 1], x[..., 2], x[..., 3], x[..., 5],
                    np.asarray(de, dtype=float) + 0.0 * x[..., 0], p)
    return np.stack([np.broadcast_to(np.asarray(c, dtype=float), x.shape[:-1]) for c in d], axis=-1)


def flight_path_angle(x):
    """Flight-path angle gamma = theta - alpha (rad)."""
    x = np.asarray(x)
    return x[..., P.THETA] - x[..., P.ALPHA]
