"""Indirect solution by Pontryagin's principle: control vector iteration, Eqs. (4.15)-(4.26).

For a fixed-final-time :class:`~sqpglide.ocp.problem.OCP` whose cost is a Mayer term
phi(x(t_f)) (a Lagrange cost enters through an augmented state, as the CSTR's
running cost does), with H = lambda' f (4.15):

* states forward:      dx/dt = f(x, u, t),                 x(0) = x0          (4.16)
* co-states backward:  dlambda/dt = -(df/dx)' lambda,      lambda(t_f) = dphi/dx (4.17, 4.19)
* gradient:            dH/du = (df/du)' lambda                                  (4.18)
* update:              u <- clip(u - W dH/du, u_lo, u_hi)                       (4.26)

Jacobians of f come from central differences of the vectorized dynamics, so
any OCP can be used.  The iteration stops when the projected gradient is small.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..ocp.problem import OCP


def _rk4_forward(f, x0, t, u):
    X = np.empty((t.size, x0.size))
    X[0] = x0
    for k in range(t.size - 1):
        h = t[k + 1] - t[k]
        um = 0.5 * (u[k] + u[k + 1])
        tm = t[k] + 0.5 * h
        k1 = f(X[k], u[k], t[k])
        k2 = f(X[k] + 0.5 * h * k1, um, tm)
        k3 = f(X[k] + 0.5 * h * k2, um, tm)
        k4 = f(X[k] + h * k3, u[k + 1], t[k + 1])
        X[k + 1] = X[k] + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


def _jac_x(f, x, u, t, eps=1e-7):
    n = x.size
    J = np.empty((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps * max(1.0, abs(x[i]))
        J[:, i] = (f(x + e, u, t) - f(x - e, u, t)) / (2 * e[i])
    return J


def _jac_u(f, x, u, t, eps=1e-7):
    m = u.size
    J = np.empty((x.size, m))
    for i in range(m):
        e = np.zeros(m)
        e[i] = eps * max(1.0, abs(u[i]))
        J[:, i] = (f(x, u + e, t) - f(x, u - e, t)) / (2 * e[i])
    return J


def costates(ocp: OCP, t, X, U) -> np.ndarray:
    """Backward RK4 of dlambda/dt = -(df/dx)' lambda from lambda(t_f) = dphi/dx (4.17, 4.19)."""
    f = ocp.dynamics
    n = ocp.n_x
    lam = np.empty((t.size, n))
    e = 1e-7
    xf = X[-1]
    grad = np.array(
        [
            (ocp.objective(xf + e * np.eye(n)[i], t[-1]) - ocp.objective(xf - e * np.eye(n)[i], t[-1]))
            / (2 * e)
            for i in range(n)
        ]
    )
    lam[-1] = grad

    def rhs(l, x, u, tt):
        return -_jac_x(f, x, u, tt).T @ l

    for k in range(t.size - 1, 0, -1):
        h = t[k] - t[k - 1]
        xm, um, tm = 0.5 * (X[k] + X[k - 1]), 0.5 * (U[k] + U[k - 1]), t[k] - 0.5 * h
        k1 = rhs(lam[k], X[k], U[k], t[k])
        k2 = rhs(lam[k] - 0.5 * h * k1, xm, um, tm)
        k3 = rhs(lam[k] - 0.5 * h * k2, xm, um, tm)
        k4 = rhs(lam[k] - h * k3, X[k - 1], U[k - 1], t[k - 1])
        lam[k - 1] = lam[k] - h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return lam


@dataclass
class CVIResult:
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    costate: np.ndarray
    hamiltonian: np.ndarray
    dH_du: np.ndarray
    cost: float
    iterations: int
    converged: bool
    history: list = field(default_factory=list)   # (iteration, cost, projected-gradient norm)


def control_vector_iteration(ocp: OCP, n_grid: int = 401, u0=None, W: float = 0.5, tol: float = 1e-6,
                             maxiter: int = 500) -> CVIResult:
    """Solve a fixed-final-time OCP by control vector iteration (4.26) on a uniform grid."""
    t = np.linspace(0.0, ocp.t_max, n_grid)
    U = np.tile(0.5 * (ocp.u_lower + ocp.u_upper), (n_grid, 1)) if u0 is None else \
        np.broadcast_to(np.asarray(u0, dtype=float).reshape(-1, ocp.n_u), (n_grid, ocp.n_u)).copy()
    f = ocp.dynamics
    hist = []
    converged = False
    for it in range(1, maxiter + 1):
        X = _rk4_forward(f, ocp.x0, t, U)
        lam = costates(ocp, t, X, U)
        G = np.array([_jac_u(f, X[k], U[k], t[k]).T @ lam[k] for k in range(n_grid)])
        proj = np.clip(U - G, ocp.u_lower, ocp.u_upper) - U          # projected gradient step
        pg = float(np.sqrt(np.mean(proj ** 2)))
        cost = float(ocp.objective(X[-1], t[-1]))
        hist.append((it, cost, pg))
        if pg < tol:
            converged = True
            break
        U = np.clip(U - W * G, ocp.u_lower, ocp.u_upper)
    Hm = np.array([lam[k] @ f(X[k], U[k], t[k]) for k in range(n_grid)])
    return CVIResult(t, X, U, lam, Hm, G, cost, it, converged, hist)
