"""Cubic Hermite interpolation (Eqs. 4.54-4.57): the basis, and a state between two integration
steps from its values and derivatives (the dense checks' and the CVP's samples between steps)."""
from __future__ import annotations

import numpy as np


def hermite_basis(lam: np.ndarray):
    """Cubic Hermite basis (4.54)-(4.57) at local coordinate lam in [0, 1]."""
    b0 = (1.0 + 2.0 * lam) * (1.0 - lam) ** 2     # (4.54)
    b1 = (3.0 - 2.0 * lam) * lam ** 2             # (4.55)
    bt0 = lam * (1.0 - lam) ** 2                  # (4.56)
    bt1 = lam ** 2 * (lam - 1.0)                  # (4.57)
    return b0, b1, bt0, bt1


def hermite_basis_slope(lam):
    """d/d(lam) of the cubic Hermite basis (4.54)-(4.57)."""
    return (6.0 * lam * (lam - 1.0), 6.0 * lam * (1.0 - lam), (1.0 - lam) * (1.0 - 3.0 * lam),
            lam * (3.0 * lam - 2.0))


def step_quadratic(u0, um, u1, s):
    """The quadratic through (0, u0), (1/2, um), (1, u1) at s: a control between the three
    samples of one RK4 step (s broadcastable against the samples)."""
    return 2 * (s - 0.5) * (s - 1) * u0 - 4 * s * (s - 1) * um + 2 * s * (s - 0.5) * u1


def step_quadratic_slope(u0, um, u1, s):
    """d/ds of :func:`step_quadratic`."""
    return 2 * (2 * s - 1.5) * u0 - 4 * (2 * s - 1) * um + 2 * (2 * s - 0.5) * u1


def hermite_state(x0, x1, f0, f1, h, tau):
    """Cubic Hermite interpolation of a state between two steps from values and derivatives.

    x0, x1 (..., n) states, f0, f1 their time derivatives, h the step (broadcastable to
    x0[..., 0]) and tau in [0, 1] the local coordinate (broadcastable likewise).
    """
    tau = np.asarray(tau, dtype=float)[..., None]
    h = np.asarray(h, dtype=float)[..., None]
    b0, b1, bt0, bt1 = hermite_basis(tau)
    return b0 * x0 + b1 * x1 + h * (bt0 * f0 + bt1 * f1)
