"""The SUGV range-maximization problem (Eqs. 4.38-4.45, Table 4.3 bounds) as an :class:`OCP`."""
from __future__ import annotations

import math

import numpy as np

from .integrator import integrate
from .model import params as P
from .model.aero import load_factor_squared
from .model.longitudinal import state_derivative
from ..ocp.problem import OCP, PathConstraint
from .vehicle import Airframe, Scenario, get_airframe, get_scenario

DEG = math.pi / 180.0
#: variable scaling: V/100, alpha/0.05, Q/0.02, theta/0.1, R/1e5, h/1e4, aleph/1e5; de/0.1
X_SCALE = np.array([100.0, 0.05, 0.02, 0.1, 1e5, 1e4, 1e5])
U_SCALE = np.array([0.1])


def range_ocp(airframe: Airframe | str = "reference", scenario: Scenario | str = "thesis",
              t_max: float | None = None) -> OCP:
    """max aleph(t_s) (4.40) s.t. the SUGV dynamics, alpha and Q bounds (4.41-4.42),
    LF <= LF_max (4.43, imposed squared), the elevator box (4.44) and the stop h(t_s) = 0 (4.45).

    The objective is stated for minimization: phi = -aleph(t_s).  R and aleph are
    quadrature states (they do not feed back into the dynamics).
    """
    af = get_airframe(airframe)
    sc = get_scenario(scenario)
    p = af.parameter_vector(sc.g)

    def dynamics(x, u, t):
        return state_derivative(x, u[..., 0], p)

    def fast(x0, t0, dt, nsteps, u):
        return integrate(x0, t0, dt, nsteps, u[..., 0], p, stop=False, store=True)["X"]

    def lf2(x, u, t):
        return load_factor_squared(x[..., 0], x[..., 1], x[..., 2], x[..., 5], u[..., 0], p)

    path = [
        PathConstraint("alpha", lambda x, u, t: x[..., P.ALPHA], *sc.alpha_bounds, scale=0.05,
                       report=lambda v: v / DEG, unit="deg"),
        PathConstraint("Q", lambda x, u, t: x[..., P.QRATE], *sc.Q_bounds, scale=0.02,
                       report=lambda v: v / DEG, unit="deg/s"),
        PathConstraint("LF", lf2, -np.inf, sc.LF_max ** 2, scale=0.01,
                       report=np.sqrt, unit=""),
    ]
    return OCP(dynamics=dynamics, x0=sc.x0.copy(), t_max=sc.t_max if t_max is None else t_max,
               u_lower=[sc.de_bounds[0]], u_upper=[sc.de_bounds[1]],
               objective=lambda xf, tf: -xf[P.ALEPH], objective_scale=1e5,
               path=path, stop=lambda x: x[..., P.H], stop_scale=1e4,
               quadrature=(P.R, P.ALEPH), x_scale=X_SCALE, u_scale=U_SCALE, integrator=fast,
               state_names=P.STATE_NAMES, name=f"sugv_range[{af.name}]", symbolic=lambda: _symbolic(p),
               defaults=SUGV_SETTINGS)


#: the transcription settings of the range problem: RK4 steps of 0.1 s, path samples every
#: step in the first 20 s (the short period of the release transient) and every second after,
#: a dense check at 0.02 s, and a collocation mesh graded towards the release
SUGV_SETTINGS = {"dt_max": 0.1, "sample_dt": 1.0, "dense_window": 20.0, "dense_dt": 0.02,
                 "n_intervals": 300, "n_graded": 60, "chi": 1000.0, "graded_until": 0.02, "degrees": 4,
                 "max_refinements": 2}


def _symbolic(p) -> dict:
    """CasADi twin of the range problem (for the IPOPT cross-check of the collocation NLP)."""
    from .model import symbolic as S
    return {"dynamics": lambda x, u, t: S.derivative(x, u[0], p),
            "path": [lambda x, u, t: x[P.ALPHA], lambda x, u, t: x[P.QRATE],
                     lambda x, u, t: S.load_factor_squared(x, u[0], p)],
            "stop": lambda x: x[P.H], "objective": lambda xf, tf: -xf[P.ALEPH]}
