"""Minimum-energy double integrator through waypoints: conditions at interior times::

    x' = v,  v' = u,  (x, v)(0) = (0, 0),  (x, v)(t_f) = (x_f, 0),  t_f = 2,

    minimize  integral of u^2 over [0, t_f],   x(t_j) = y_j  (j = 1 .. J, interior times).

The waypoints are one :class:`~sqpglide.ocp.problem.InteriorConstraint` on the states at the
interior times (``OCP.interior_times``), the energy a running cost.  With ``side="above"``
(``"below"``) the waypoints are bounds x(t_j) >= y_j (<= y_j) instead.  Holladay's theorem gives
the optimum: x is the clamped cubic spline through the points that are active (the ends with
zero slope and the waypoints), u = x'' is piecewise linear and continuous, and the costate of v
jumps at each active waypoint (:func:`waypoints_optimum`, an independent computation by SciPy's
spline).
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP, BoundaryConstraint, InteriorConstraint

T_F = 2.0
#: the interior times (s) and the positions there
TIMES = (0.7, 1.4)
VALUES = (1.0, -0.3)
X_F = 0.2
GUESS: dict = {}


def waypoints_ocp(side: str = "eq", times=TIMES, values=VALUES) -> OCP:
    """The problem of the module docstring; ``side`` "eq" (pass through the waypoints),
    "above" or "below" (stay on that side of them at the interior times)."""
    y = np.asarray(values, dtype=float)
    lower, upper = {"eq": (y, y), "above": (y, np.inf), "below": (-np.inf, y)}[side]
    return OCP(dynamics=lambda x, u, t: np.stack([x[..., 1], u[..., 0]], axis=-1), x0=[0.0, 0.0],
               final_time=T_F, u_lower=[-100.0], u_upper=[100.0], objective=lambda xf, tf: 0.0,
               running_cost=lambda x, u, t: u[..., 0] ** 2,
               boundary=[BoundaryConstraint("end", lambda x0, xf, tf: xf - np.array([X_F, 0.0]))],
               interior_times=tuple(float(t) for t in times),
               interior=[InteriorConstraint("waypoints", lambda X: X[:, 0], lower=lower, upper=upper)],
               state_names=("x", "v"), name=f"waypoints_{side}", symbolic=_symbolic)


def waypoints_optimum(side: str = "eq", times=TIMES, values=VALUES) -> dict:
    """The optimum: the clamped cubic spline through the ends and the active waypoints, found by
    trying every active set (the one with least energy that meets every bound), and its
    energy, the integral of the spline's second derivative squared (exact for its linear
    pieces): ``objective``, ``active`` (the waypoints' indices), ``spline``."""
    from itertools import combinations

    from scipy.interpolate import CubicSpline
    t, y = np.asarray(times, dtype=float), np.asarray(values, dtype=float)
    sets = [tuple(range(t.size))] if side == "eq" else \
        [c for k in range(t.size + 1) for c in combinations(range(t.size), k)]
    best = None
    for active in sets:
        idx = list(active)
        s = CubicSpline(np.r_[0.0, t[idx], T_F], np.r_[0.0, y[idx], X_F], bc_type="clamped")
        x = s(t)
        if side == "above" and np.any(x < y - 1e-12) or side == "below" and np.any(x > y + 1e-12):
            continue
        a, b, h = s(s.x[:-1], 2), s(s.x[1:], 2), np.diff(s.x)
        energy = float(np.sum(h * (a * a + a * b + b * b) / 3.0))
        if best is None or energy < best["objective"]:
            best = {"objective": energy, "active": idx, "spline": s}
    return best


def _symbolic() -> dict:
    import casadi as ca
    return {"dynamics": lambda x, u, t: ca.vertcat(x[1], u[0]), "path": [], "stop": None,
            "objective": lambda xf, tf: 0.0, "running_cost": lambda x, u, t: u[0] ** 2,
            "boundary": [lambda x0, xf, tf: ca.vertcat(xf[0] - X_F, xf[1])],
            "interior": [lambda X: X[:, 0]]}
