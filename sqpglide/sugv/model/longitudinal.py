"""Longitudinal equations of motion (3.26)-(3.31) with the range state (4.39), in still air and
in a moving air mass (:func:`derivatives_in_wind`)."""
import numpy as np
from numba import njit

from . import params as P
from .aero import forces
from .wind import N_WIND, wind_array, wind_at

#: still air: no wind component (the kernels' ``w`` argument)
STILL_AIR = np.zeros((0, 6))
NO_TABLE = np.zeros(1)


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


@njit(cache=True)
def wind_terms(V, gamma, wx, wx_h, wx_t, wz, wz_h, wz_t):
    """What a moving air mass adds to (dV/dt, dalpha/dt, dR/dt, dh/dt), with V the airspeed and
    gamma = theta - alpha the air-relative flight-path angle: the wind's own velocity in the
    kinematics and its rate along the flight (dW/dt = dW/dh dh/dt + dW/dt) in the dynamics, as
    Miele's wind-shear equations have them:

        dV/dt     += -dWx/dt cos(gamma) - dWz/dt sin(gamma)
        dgamma/dt += (dWx/dt sin(gamma) - dWz/dt cos(gamma)) / V   (dalpha/dt = Q - dgamma/dt)
        dR/dt     += Wx,     dh/dt += Wz

    The wind's arguments are :func:`sqpglide.sugv.model.wind.wind_at`'s output at the point
    (scalars inside the kernels, arrays of stacked points from numpy)."""
    sg, cg = np.sin(gamma), np.cos(gamma)
    hdot = V * sg + wz
    wx_dot = wx_h * hdot + wx_t
    wz_dot = wz_h * hdot + wz_t
    return -wx_dot * cg - wz_dot * sg, -(wx_dot * sg - wz_dot * cg) / V, wx, wz


@njit(cache=True)
def derivatives_in_wind(V, alpha, Q, theta, h, t, de, p, w, table):
    """Eqs. (3.26)-(3.31) and (4.39) in the wind ``w`` at time t (:mod:`.wind`): the
    aerodynamics from the air-relative velocity (V the airspeed, gamma = theta - alpha
    air-relative), the kinematics ground-relative, and the wind's rate along the flight in the
    V and gamma equations (:func:`wind_terms`).  aleph integrates the airspeed, the air-path
    length of Eqs. (4.39)-(4.40); R is the ground-relative horizontal range.  With no component
    (``w`` of 0 rows) it is :func:`derivatives`, to the bit."""
    d = derivatives(V, alpha, Q, theta, h, de, p)
    if w.shape[0] == 0:
        return d
    Wv = np.empty(N_WIND)
    wind_at(h, t, w, table, Wv)
    dv, da, dr, dh = wind_terms(V, theta - alpha, Wv[0], Wv[1], Wv[2], Wv[3], Wv[4], Wv[5])
    return d[0] + dv, d[1] + da, d[2], d[3], d[4] + dr, d[5] + dh, d[6]


def state_derivative(x, de, p, t=None, wind=None):
    """Derivative of a state array ``x`` (..., 7) under elevator ``de`` (...); in a moving air
    mass ``wind`` (:class:`sqpglide.sugv.wind.Wind`) at times ``t`` (...)."""
    x = np.asarray(x, dtype=float)
    d = derivatives(x[..., 0], x[..., 1], x[..., 2], x[..., 3], x[..., 5],
                    np.asarray(de, dtype=float) + 0.0 * x[..., 0], p)
    out = np.stack([np.broadcast_to(np.asarray(c, dtype=float), x.shape[:-1]) for c in d], axis=-1)
    if wind is None or wind.still:
        return out
    Wv = wind_array(x[..., P.H], 0.0 if t is None else t, wind.components, wind.table)
    Wv = np.broadcast_to(Wv, x.shape[:-1] + (N_WIND,)).reshape(-1, N_WIND)
    V, gamma = x[..., P.V].reshape(-1), (x[..., P.THETA] - x[..., P.ALPHA]).reshape(-1)
    terms = wind_terms(np.ascontiguousarray(V), np.ascontiguousarray(gamma),
                       *(np.ascontiguousarray(Wv[:, i]) for i in range(N_WIND)))
    out = out.copy()
    for col, term in zip((P.V, P.ALPHA, P.R, P.H), terms):
        out[..., col] += np.reshape(term, x.shape[:-1])
    return out


def flight_path_angle(x):
    """Flight-path angle gamma = theta - alpha (rad)."""
    x = np.asarray(x)
    return x[..., P.THETA] - x[..., P.ALPHA]
