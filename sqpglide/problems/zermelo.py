"""Zermelo's navigation problem: a boat of speed V crossing a river whose current grows
linearly across it, in the least time (Zermelo 1931; Bryson and Ho, Sec. 2.7).

    x' = V cos(theta) + c y,  y' = V sin(theta),  (x, y)(0) = (0, 0),  (x, y)(t_f) = END,
    minimize t_f (free),  theta the heading.

Pontryagin: the x costate is constant and the y costate changes at rate -c times it, so
tan(theta) falls linearly, tan(theta(t)) = tan(theta_0) - c t.  Along that law the states
integrate in closed form (:func:`zermelo_states`), and the optimum is the root (theta_0, t_f) of
the two end conditions (:func:`zermelo_optimum`): analytic up to a two-equation root,
independent of any discretization.  The optimal heading turns smoothly; the final time is free.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import fsolve

from ..ocp.problem import OCP, BoundaryConstraint

V, C = 1.0, 1.0
END = (2.0, 1.0)
GUESS = {"u_guess": [1.0], "t_guess": 2.0}


def zermelo_states(theta0: float, t, v: float = V, c: float = C) -> np.ndarray:
    """(x, y) at times t along the optimal heading law tan(theta) = tan(theta0) - c t from the
    origin.  With s = tan(theta), sec = sqrt(1 + s^2) and ds = -c dt:
    y = (V / c) (sec0 - sec), and x = (V / c) (asinh s0 - asinh s) for the boat's own speed plus
    (V / c) [sec0 (s0 - s) - (S(s0) - S(s))] for the current c y, S(s) = (s sec + asinh s) / 2
    the antiderivative of sec."""
    t = np.asarray(t, dtype=float)
    s0 = np.tan(theta0)
    s = s0 - c * t
    sec0, sec = np.sqrt(1 + s0 ** 2), np.sqrt(1 + s ** 2)
    y = (v / c) * (sec0 - sec)

    def S(q, r):
        return 0.5 * (q * r + np.arcsinh(q))
    x = (v / c) * (np.arcsinh(s0) - np.arcsinh(s) + sec0 * (s0 - s) - (S(s0, sec0) - S(s, sec)))
    return np.stack([x, y], axis=-1)


def zermelo_optimum(end=END, v: float = V, c: float = C) -> dict:
    """The least time to ``end`` and the first heading, from the end conditions of
    :func:`zermelo_states` (a Newton root from a straight-line guess)."""
    def res(q):
        return zermelo_states(q[0], q[1], v, c) - np.asarray(end, dtype=float)
    sol, info, ok, msg = fsolve(res, [0.8, 1.5], full_output=True, xtol=1e-14)
    if ok != 1 or np.max(np.abs(res(sol))) > 1e-10:
        raise RuntimeError(f"zermelo_optimum: no root ({msg})")
    return {"objective": float(sol[1]), "theta0": float(sol[0]), "t_f": float(sol[1])}


def _dynamics(x, u, t):
    th = u[..., 0]
    return np.stack([V * np.cos(th) + C * x[..., 1], V * np.sin(th)], axis=-1)


def zermelo_ocp(t_bounds=(0.1, 10.0)) -> OCP:
    """The problem of the module docstring; the heading in (-pi/2, pi/2); no scales given."""
    return OCP(dynamics=_dynamics, x0=[0.0, 0.0], final_time=t_bounds, u_lower=[-np.pi / 2],
               u_upper=[np.pi / 2], objective=lambda xf, tf: tf,
               boundary=[BoundaryConstraint("end", lambda x0, xf, tf: xf - np.asarray(END))],
               state_names=("x", "y"), name="zermelo", symbolic=_symbolic)


def _symbolic() -> dict:
    import casadi as ca
    return {"dynamics": lambda x, u, t: ca.vertcat(V * ca.cos(u[0]) + C * x[1], V * ca.sin(u[0])),
            "path": [], "stop": None, "objective": lambda xf, tf: tf,
            "boundary": [lambda x0, xf, tf: ca.vertcat(xf[0] - END[0], xf[1] - END[1])]}
