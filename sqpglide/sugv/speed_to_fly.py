"""The quasi-steady speed to fly in a constant wind: the airspeed at which the ground glide ratio
(V cos(gamma) + W) / (-V sin(gamma)) is largest, the tangent from (-W, 0) to the trimmed polar
(ground speed against sink rate).

In a steady glide (Q = 0, gamma constant) Eqs. (3.26)-(3.28) give L = m g cos(gamma),
D = -m g sin(gamma) and C_M = 0 (Eqs. 3.32, 3.34):

    C_L = 2 m g cos(gamma) / (rho V^2 S),  [C_L_alpha C_L_de; C_M_alpha C_M_de] (alpha, de) = (C_L, 0),
    C_D = C_D0 + k C_L^2 + C_D_de de,      tan(gamma) = -C_D / C_L,

solved for gamma by a fixed-point iteration from cos(gamma) = 1.  :func:`speed_to_fly`
maximizes the ground glide ratio over the airspeeds whose trimmed alpha and elevator keep the
scenario's bounds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from .model import params as P
from .model.atmosphere import density


@dataclass(frozen=True)
class GlidePoint:
    """A trimmed steady glide at airspeed ``V`` (m/s) and altitude ``h`` (m): its flight-path
    angle ``gamma``, angle of attack ``alpha`` and elevator ``de`` (rad), sink rate ``sink``
    (m/s, positive down) and ground glide ratio ``ratio`` in the wind ``W`` (m/s)."""
    V: float
    h: float
    W: float
    gamma: float
    alpha: float
    de: float
    sink: float
    ratio: float


def steady_glide(p, h: float, V: float, W: float = 0.0, iterations: int = 20) -> GlidePoint:
    """The trimmed steady glide of the module docstring at airspeed V and altitude h."""
    m, g, S = p[P.MASS], p[P.G], p[P.S]
    A = np.array([[p[P.CL_ALPHA], p[P.CL_DE]], [p[P.CM_ALPHA], p[P.CM_DE]]])
    rho = float(density(h))
    gamma = 0.0
    for _ in range(iterations):
        CL = 2.0 * m * g * math.cos(gamma) / (rho * V * V * S)
        alpha, de = np.linalg.solve(A, [CL, 0.0])
        CD = p[P.CD0] + p[P.K] * CL * CL + p[P.CD_DE] * de
        gamma = -math.atan(CD / CL)
    sink = -V * math.sin(gamma)
    return GlidePoint(V, h, W, gamma, float(alpha), float(de), sink, (V * math.cos(gamma) + W) / sink)


def speed_to_fly(p, h: float, W: float, alpha_bounds=(-math.inf, math.inf), de_bounds=(-math.inf, math.inf),
                 V_range=(40.0, 400.0)) -> GlidePoint:
    """The airspeed of the largest ground glide ratio in the constant wind W (m/s, positive: a
    tailwind) at altitude h, over ``V_range`` where the trimmed alpha and elevator stay within
    their bounds (a bounded scalar search; the ratio is unimodal in V on a parabolic polar)."""
    def feasible(V):
        gp = steady_glide(p, h, V, W)
        return alpha_bounds[0] <= gp.alpha <= alpha_bounds[1] and de_bounds[0] <= gp.de <= de_bounds[1]
    grid = np.linspace(V_range[0], V_range[1], 400)
    ok = np.array([feasible(V) for V in grid])
    if not ok.any():
        raise ValueError(f"speed_to_fly: no trimmed glide within the bounds at h = {h:g} m")
    lo, hi = grid[ok][0], grid[ok][-1]
    res = minimize_scalar(lambda V: -steady_glide(p, h, V, W).ratio, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-6})
    return steady_glide(p, h, float(res.x), W)
