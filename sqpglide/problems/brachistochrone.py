"""The brachistochrone: the curve of fastest descent under gravity (Johann Bernoulli, 1696).

States (x, y, v), control theta (the angle of the path from the downward vertical):

    x' = v sin(theta),  y' = -v cos(theta),  v' = g cos(theta),
    (x, y, v)(0) = (0, 10, 0),   x(t_f) = 10,  y(t_f) = 5,   minimize t_f (free).

The optimum is the cycloid x = R (phi - sin phi), 10 - y = R (1 - cos phi) through the end
point, reached at t_f = phi_f sqrt(R / g) (:func:`brachistochrone_time`; 1.8016 s, the value
dymos' example reports).  A free final time and boundary conditions on the final state.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..ocp.problem import OCP, BoundaryConstraint

G = 9.80665
START = (0.0, 10.0)
END = (10.0, 5.0)
#: an initial guess: the control and the final time
GUESS = {"u_guess": [1.0], "t_guess": 2.0}


def brachistochrone_time(start=START, end=END, g: float = G) -> float:
    """The least descent time from rest at ``start`` to ``end`` (x right, y up): the cycloid
    through both points, phi_f from (phi - sin phi) / (1 - cos phi) = dx / dy."""
    dx, dy = end[0] - start[0], start[1] - end[1]
    phi = brentq(lambda p: (p - np.sin(p)) - dx / dy * (1.0 - np.cos(p)), 1e-6, 2 * np.pi - 1e-9)
    R = dy / (1.0 - np.cos(phi))
    return float(phi * np.sqrt(R / g))


def _dynamics(x, u, t):
    v, th = x[..., 2], u[..., 0]
    return np.stack([v * np.sin(th), -v * np.cos(th), G * np.cos(th)], axis=-1)


def brachistochrone_ocp(t_bounds=(0.5, 10.0)) -> OCP:
    """The problem of the module docstring; t_f free in ``t_bounds``; no scales given."""
    return OCP(dynamics=_dynamics, x0=[START[0], START[1], 0.0], final_time=t_bounds,
               u_lower=[0.0], u_upper=[np.pi], objective=lambda xf, tf: tf,
               boundary=[BoundaryConstraint("end", lambda x0, xf, tf: xf[:2] - np.asarray(END))],
               state_names=("x", "y", "v"), name="brachistochrone", symbolic=_symbolic)


def _symbolic() -> dict:
    import casadi as ca

    def dyn(x, u, t):
        return ca.vertcat(x[2] * ca.sin(u[0]), -x[2] * ca.cos(u[0]), G * ca.cos(u[0]))
    return {"dynamics": dyn, "path": [], "stop": None, "objective": lambda xf, tf: tf,
            "boundary": [lambda x0, xf, tf: ca.vertcat(xf[0] - END[0], xf[1] - END[1])]}
