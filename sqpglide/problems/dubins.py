"""A minimum-time Dubins car: unit speed, turn rate within +-1 (a turning radius of 1).

    x' = cos(theta),  y' = sin(theta),  theta' = u,  |u| <= 1,
    (x, y, theta)(0) = (0, 0, 0),   (x, y, theta)(t_f) = (1, 3, pi/2),   minimize t_f (free).

The shortest path is a quarter circle to the left of radius 1, to (1, 1) heading north, then 2
straight ahead: t_f = pi/2 + 2 (:data:`DUBINS_T_F`).  Its control is bang (u = 1) then singular
(u = 0), with a switch at pi/2.
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP, BoundaryConstraint

TARGET = (1.0, 3.0, np.pi / 2)
#: the optimum: a quarter turn of radius 1, then 2 straight
DUBINS_T_F = np.pi / 2 + 2.0
#: an initial guess: the control and the final time
GUESS = {"u_guess": [0.3], "t_guess": 5.0}


def _dynamics(x, u, t):
    return np.stack([np.cos(x[..., 2]), np.sin(x[..., 2]), u[..., 0]], axis=-1)


def dubins_ocp(t_bounds=(0.5, 20.0)) -> OCP:
    """The problem of the module docstring; t_f free in ``t_bounds``."""
    target = np.asarray(TARGET)
    return OCP(dynamics=_dynamics, x0=[0.0, 0.0, 0.0], final_time=t_bounds, u_lower=[-1.0], u_upper=[1.0],
               objective=lambda xf, tf: tf,
               boundary=[BoundaryConstraint("target", lambda x0, xf, tf: xf - target)],
               state_names=("x", "y", "theta"), name="dubins")
