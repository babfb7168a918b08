"""The model's Jacobians written out: d(dx/dt)/d(x, de) of Eqs. (3.26)-(3.31), (4.39) and the
gradient of LF^2 (4.43), for the exact sensitivities of the CVP (the discrete variational
equations of the RK4 in :mod:`sqpglide.sugv.integrator`).

Tests compare them with the CasADi twin (:mod:`.symbolic`) at random states.
"""
import numpy as np
from numba import njit

from ...ocp.tangents import read_only
from . import params as P
from .atmosphere import H_VERTEX, RHO_B, RHO_C, density


@njit(cache=True)
def density_slope(h):
    """d(rho)/dh of :func:`sqpglide.sugv.model.atmosphere.density` (Eq. 3.33 and its
    continuations: the tangent line below ground, zero above the vertex)."""
    if h < 0.0:
        return RHO_B
    if h > H_VERTEX:
        return 0.0
    return RHO_B + 2.0 * RHO_C * h


@njit(cache=True)
def force_partials(V, alpha, Q, h, de, p, out):
    """L, D, M (Eq. 3.32 with 3.34) and their partial derivatives: ``out[f, c]`` for f in
    (L, D, M) and c in (V, alpha, Q, h, de); returns (L, D, M)."""
    cbar = p[P.CBAR]
    qhat = Q * cbar / (2.0 * V)
    CL = p[P.CL_ALPHA] * alpha + p[P.CL_Q] * qhat + p[P.CL_DE] * de
    CD = p[P.CD0] + p[P.K] * CL * CL + p[P.CD_DE] * de
    CM = p[P.CM_ALPHA] * alpha + p[P.CM_Q] * qhat + p[P.CM_DE] * de
    rho = density(h)
    qS = 0.5 * rho * V * V * p[P.S]
    dqS_dV = rho * V * p[P.S]
    dqS_dh = 0.5 * V * V * p[P.S] * density_slope(h)
    dqhat_dV = -qhat / V
    dqhat_dQ = cbar / (2.0 * V)
    # coefficient partials in (V, alpha, Q, h, de)
    dCL = (p[P.CL_Q] * dqhat_dV, p[P.CL_ALPHA], p[P.CL_Q] * dqhat_dQ, 0.0, p[P.CL_DE])
    dCM = (p[P.CM_Q] * dqhat_dV, p[P.CM_ALPHA], p[P.CM_Q] * dqhat_dQ, 0.0, p[P.CM_DE])
    dqS = (dqS_dV, 0.0, 0.0, dqS_dh, 0.0)
    for c in range(5):
        dCD = 2.0 * p[P.K] * CL * dCL[c] + (p[P.CD_DE] if c == 4 else 0.0)
        out[0, c] = dqS[c] * CL + qS * dCL[c]
        out[1, c] = dqS[c] * CD + qS * dCD
        out[2, c] = cbar * (dqS[c] * CM + qS * dCM[c])
    return qS * CL, qS * CD, qS * cbar * CM


@njit(cache=True)
def derivative_jacobian(x, de, p, F, A, Bu, dF):
    """The derivative f = dx/dt (Eqs. 3.26-3.31, 4.39) at state x (7,) and elevator de into F
    (7,), its Jacobian d f / d x into A (7, 7) and d f / d de into Bu (7,); ``dF`` (3, 5) is
    scratch for the force partials."""
    V, alpha, Q, theta, h = x[P.V], x[P.ALPHA], x[P.QRATE], x[P.THETA], x[P.H]
    L, D, M = force_partials(V, alpha, Q, h, de, p, dF)
    m, g, Iy = p[P.MASS], p[P.G], p[P.IY]
    gamma = theta - alpha
    sg, cg = np.sin(gamma), np.cos(gamma)
    F[0] = -D / m - g * sg
    F[1] = -L / (m * V) + g * cg / V + Q
    F[2] = M / Iy
    F[3] = Q
    F[4] = V * cg
    F[5] = V * sg
    F[6] = V
    for i in range(7):
        Bu[i] = 0.0
        for k in range(7):
            A[i, k] = 0.0
    # the force partials' columns (V, alpha, Q, h) are the state columns (0, 1, 2, 5)
    cols = (P.V, P.ALPHA, P.QRATE, P.H)
    for c in range(4):
        A[0, cols[c]] = -dF[1, c] / m
        A[1, cols[c]] = -dF[0, c] / (m * V)
        A[2, cols[c]] = dF[2, c] / Iy
    Bu[0] = -dF[1, 4] / m
    Bu[1] = -dF[0, 4] / (m * V)
    Bu[2] = dF[2, 4] / Iy
    # gamma = theta - alpha
    A[0, P.ALPHA] += g * cg
    A[0, P.THETA] += -g * cg
    A[1, P.V] += L / (m * V * V) - g * cg / (V * V)
    A[1, P.ALPHA] += g * sg / V
    A[1, P.THETA] += -g * sg / V
    A[1, P.QRATE] += 1.0
    A[3, P.QRATE] = 1.0
    A[4, P.V], A[4, P.ALPHA], A[4, P.THETA] = cg, V * sg, -V * sg
    A[5, P.V], A[5, P.ALPHA], A[5, P.THETA] = sg, -V * cg, V * cg
    A[6, P.V] = 1.0


@njit(cache=True)
def _jvp_kernel(x, de, dx, dde, p, out):
    F = np.empty(7)
    A = np.empty((7, 7))
    Bu = np.empty(7)
    dF = np.empty((3, 5))
    for b in range(x.shape[0]):
        derivative_jacobian(x[b], de[b], p, F, A, Bu, dF)
        for i in range(7):
            s = Bu[i] * dde[b]
            for k in range(7):
                s += A[i, k] * dx[b, k]
            out[b, i] = s


def _flat(x, de, dx, dde):
    """Writable C-ordered copies of the stacked points and directions, one point per row (the
    kernels take no broadcast views)."""
    return (np.array(x.reshape(-1, 7), order="C"), np.array(de, order="C"),
            np.array(dx.reshape(-1, 7), order="C"), np.array(dde, order="C"))


def state_derivative_jvp(x, de, dx, dde, p) -> np.ndarray:
    """The directional derivative (d f / d x) dx + (d f / d de) dde of the state derivative at
    stacked points x (..., 7), de (...), along dx (..., 7), dde (...)."""
    x, dx = read_only(x, dx)
    shape = x.shape[:-1]
    de = np.broadcast_to(np.asarray(de, dtype=float), shape).reshape(-1)
    dde = np.broadcast_to(np.asarray(dde, dtype=float), shape).reshape(-1)
    out = np.empty((int(np.prod(shape, dtype=int)), 7))
    _jvp_kernel(*_flat(x, de, dx, dde), np.asarray(p, dtype=float), out)
    return out.reshape(*shape, 7)


@njit(cache=True)
def _lf2_kernel(x, de, dx, dde, p, out):
    dF = np.empty((3, 5))
    W2 = (p[P.MASS] * p[P.G]) ** 2
    for b in range(x.shape[0]):
        L, D, _ = force_partials(x[b, P.V], x[b, P.ALPHA], x[b, P.QRATE], x[b, P.H], de[b], p, dF)
        dirs = (dx[b, P.V], dx[b, P.ALPHA], dx[b, P.QRATE], dx[b, P.H], dde[b])
        dL = 0.0
        dD = 0.0
        for c in range(5):
            dL += dF[0, c] * dirs[c]
            dD += dF[1, c] * dirs[c]
        out[b] = 2.0 * (L * dL + D * dD) / W2


def load_factor_squared_jvp(x, de, dx, dde, p) -> np.ndarray:
    """The directional derivative of LF^2 = (L^2 + D^2)/W^2 (Eq. 4.43 squared) at stacked points
    x (..., 7), de (...) along dx (..., 7), dde (...)."""
    x, dx = read_only(x, dx)
    shape = x.shape[:-1]
    de = np.broadcast_to(np.asarray(de, dtype=float), shape).reshape(-1)
    dde = np.broadcast_to(np.asarray(dde, dtype=float), shape).reshape(-1)
    out = np.empty(int(np.prod(shape, dtype=int)))
    _lf2_kernel(*_flat(x, de, dx, dde), np.asarray(p, dtype=float), out)
    return out.reshape(shape)
