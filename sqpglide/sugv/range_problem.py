"""The SUGV range-maximization problem (Eqs. 4.38-4.45, Table 4.3 bounds) as an :class:`OCP`."""
from __future__ import annotations


import numpy as np

from .integrator import integrate, integrate_tangent
from .model import params as P
from .model.aero import load_factor_squared
from .model.jacobian import load_factor_squared_jvp, state_derivative_jvp
from .model.longitudinal import state_derivative
from ..collocation.options import CollocationOptions
from ..collocation.scp_sparse import SCPOptions
from ..cvp.options import CVPOptions
from ..ocp.problem import OCP, BoundaryConstraint, PathConstraint
from ..ocp.tangents import Derivatives
from .vehicle import Airframe, Scenario, get_airframe, get_scenario
from .units import DEG

#: variable scaling: V/100, alpha/0.05, Q/0.02, theta/0.1, R/1e5, h/1e4, aleph/1e5; de/0.1
X_SCALE = np.array([100.0, 0.05, 0.02, 0.1, 1e5, 1e4, 1e5])
U_SCALE = np.array([0.1])


#: the formulations of the range problem: the thesis' first-crossing stop, and its closure
FORMULATIONS = ("first_crossing", "ground_arc", "ground_arc_stop")


def range_ocp(airframe: Airframe | str = "reference", scenario: Scenario | str = "thesis",
              t_max: float | None = None, formulation: str = "first_crossing",
              objective: str | None = None) -> OCP:
    """max aleph(t_s) (4.40) s.t. the SUGV dynamics, alpha and Q bounds (4.41-4.42),
    LF <= LF_max (4.43, imposed squared), the elevator box (4.44) and the stop h(t_s) = 0 (4.45).

    The objective is stated for minimization: phi = -aleph(t_s).  R and aleph are
    quadrature states (they do not feed back into the dynamics).

    ``objective``: the range maximized, ``"R_g"`` (aleph, the air-path length of Eqs. 4.39-4.40,
    the thesis' objective) or ``"R_h"`` (R, the ground-relative horizontal range); None takes
    R_g in still air and R_h in a moving air mass (the scenario's ``wind``), where a uniform wind
    leaves R_g unchanged and R_h is the range that matters.  In wind the dynamics are
    :func:`sqpglide.sugv.model.longitudinal.derivatives_in_wind` at the flight's own time; the
    model's written-out derivatives (exact CVP sensitivities) are those of still air only.

    ``formulation="first_crossing"`` (default) is the thesis' problem: the flight ends at the
    first crossing of h = 0 (4.31-4.33), t_s <= t_m (4.34).  Its feasible set is open at a touch
    of the ground (a flight that grazes h = 0 ends there, one a hair higher flies on), so the
    problem can have a supremum and no maximizer.  ``"ground_arc"`` is its closure: h(t) >= 0 a
    path constraint on the whole flight, the terminal condition h(t_f) = 0 and the final time
    free in (0, t_m]; its optimum is the first-crossing problem's supremum.  ``"ground_arc_stop"``
    states the same closure with the first-crossing stop kept and h(t) >= 0 added as a path
    constraint (the flight may touch h = 0, and a touch does not end it; its end is a crossing
    with h >= 0 before it, as in ``"ground_arc"``): the form for a transcription on a fixed node
    grid over [0, t_m] such as the thesis' CVP, whose nodes do not move with t_f.
    """
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation: {formulation!r} is not one of {', '.join(FORMULATIONS)}")
    af = get_airframe(airframe)
    sc = get_scenario(scenario)
    p = af.parameter_vector(sc.g)
    objective = objective_of(sc, objective)
    if formulation == "ground_arc":
        return _ground_arc(af, sc, p, sc.t_max if t_max is None else t_max, objective)
    path = _path(sc, p) + ([_altitude_row()] if formulation == "ground_arc_stop" else [])
    name = "sugv_range" if formulation == "first_crossing" else "sugv_range_ground_arc_stop"
    col = RANGE_STATE[objective]
    return OCP(dynamics=_dynamics(p, sc.wind), x0=sc.x0.copy(), t_max=sc.t_max if t_max is None else t_max,
               u_lower=[sc.de_bounds[0]], u_upper=[sc.de_bounds[1]],
               objective=lambda xf, tf: -xf[col], objective_scale=1e5,
               path=path, stop=lambda x: x[..., P.H], stop_scale=1e4,
               quadrature=(P.R, P.ALEPH), x_scale=X_SCALE, u_scale=U_SCALE, integrator=_fast(p, sc.wind),
               derivatives=_derivatives(p, path, stop=True) if sc.wind.still else None,
               state_names=P.STATE_NAMES, name=f"{name}[{af.name}]" + _wind_tag(sc, objective),
               symbolic=lambda: _symbolic(p, altitude_row=formulation == "ground_arc_stop", wind=sc.wind,
                                          objective=objective),
               preferred=SUGV_PREFERRED)


#: the state each range objective reads: R_g = aleph (Eqs. 4.39-4.40), R_h = R
RANGE_STATE = {"R_g": P.ALEPH, "R_h": P.R}


def objective_of(sc: Scenario, objective: str | None) -> str:
    """The range maximized: as given, else R_g in still air and R_h in wind."""
    if objective is None:
        return "R_g" if sc.wind.still else "R_h"
    if objective not in RANGE_STATE:
        raise ValueError(f"objective: {objective!r} is not one of {', '.join(RANGE_STATE)}")
    return objective


def _wind_tag(sc: Scenario, objective: str) -> str:
    return "" if sc.wind.still and objective == "R_g" else f"[{objective}, {sc.wind.describe()}]"


#: the altitude row of the ground-arc formulation: h >= 0 with the scale of a metre, so that the
#: dense check's 1e-3 relative criterion means a millimetre
H_PATH_SCALE = 1.0


def _ground_arc(af, sc, p, t_max: float, objective: str) -> OCP:
    """The closure of the first-crossing problem (see :func:`range_ocp`): h(t) >= 0 on the flight,
    h(t_f) = 0, t_f free in (0, t_m]."""
    path = _path(sc, p) + [_altitude_row()]
    ground = BoundaryConstraint("ground", lambda x0, xf, tf: np.array([xf[P.H]]), 0.0, 0.0, scale=1e4)
    col = RANGE_STATE[objective]
    return OCP(dynamics=_dynamics(p, sc.wind), x0=sc.x0.copy(), final_time=(0.0, t_max),
               u_lower=[sc.de_bounds[0]], u_upper=[sc.de_bounds[1]],
               objective=lambda xf, tf: -xf[col], objective_scale=1e5, path=path, boundary=[ground],
               quadrature=(P.R, P.ALEPH), x_scale=X_SCALE, u_scale=U_SCALE, integrator=_fast(p, sc.wind),
               derivatives=_derivatives(p, path, stop=False) if sc.wind.still else None,
               state_names=P.STATE_NAMES, name=f"sugv_range_ground_arc[{af.name}]" + _wind_tag(sc, objective),
               symbolic=lambda: _symbolic(p, ground_arc=True, wind=sc.wind, objective=objective),
               preferred=SUGV_PREFERRED)


def _altitude_row() -> PathConstraint:
    return PathConstraint("h", lambda x, u, t: x[..., P.H], 0.0, np.inf, scale=H_PATH_SCALE, unit="m")


def _dynamics(p, wind):
    if wind.still:
        def dynamics(x, u, t):
            return state_derivative(x, u[..., 0], p)
        return dynamics

    def in_wind(x, u, t):
        return state_derivative(x, u[..., 0], p, t, wind)
    return in_wind


def _fast(p, wind):
    def fast(x0, t0, dt, nsteps, u):
        return integrate(x0, t0, dt, nsteps, u[..., 0], p, stop=False, store=True,
                         wind=None if wind.still else wind)["X"]
    return fast


def _derivatives(p, path_constraints, stop: bool) -> Derivatives:
    """The model's directional derivatives written out (:mod:`.model.jacobian`): the dynamics
    (3.26-3.31, 4.39), the path functions (4.41-4.43 and h), the stop h and the tangent of the RK4
    kernel, for the CVP's exact sensitivities."""
    def dynamics(x, u, t, dx, du, dt):
        return state_derivative_jvp(x, u[..., 0], dx, du[..., 0], p)

    def tangent(x0, t0, dt, nsteps, u, dx0, du, dh):
        return integrate_tangent(x0, dt, nsteps, u[..., 0], dx0, du[..., 0], dh, p)

    pick = {"alpha": P.ALPHA, "Q": P.QRATE, "h": P.H}
    path = {name: (lambda x, u, t, dx, du, dt, i=i: dx[..., i]) for name, i in pick.items()}
    path["LF"] = lambda x, u, t, dx, du, dt: load_factor_squared_jvp(x, u[..., 0], dx, du[..., 0], p)
    path = {pc.name: path[pc.name] for pc in path_constraints}
    return Derivatives(dynamics=dynamics, path=path, stop=(lambda x, dx: dx[..., P.H]) if stop else None,
                       tangent_integrator=tangent, autonomous=True)


def _path(sc, p) -> list:
    """The path constraints of Table 4.3: alpha and Q bounds (4.41-4.42), LF <= LF_max (4.43)."""
    def lf2(x, u, t):
        return load_factor_squared(x[..., 0], x[..., 1], x[..., 2], x[..., 5], u[..., 0], p)
    return [
        PathConstraint("alpha", lambda x, u, t: x[..., P.ALPHA], *sc.alpha_bounds, scale=0.05,
                       report=lambda v: v / DEG, unit="deg"),
        PathConstraint("Q", lambda x, u, t: x[..., P.QRATE], *sc.Q_bounds, scale=0.02,
                       report=lambda v: v / DEG, unit="deg/s"),
        PathConstraint("LF", lf2, -np.inf, sc.LF_max ** 2, scale=0.01,
                       report=np.sqrt, unit=""),
    ]


#: the transcription settings of the range problem: RK4 steps of 0.1 s, path samples every
#: step in the first 20 s (the short period of the release transient) and every second after,
#: a dense check at 0.02 s, a collocation mesh graded towards the release, and a trust region
#: on every column, R and aleph included (without them in it the SCP takes a longer path to the
#: same optimum), refined meshes started from a re-simulation of the previous control (from
#: its polynomials the second mesh took 234 SCP iterations instead of 11), the L1-merit
#: acceptance (the filter took 129 SCP iterations over the pipeline instead of 43, to the same
#: optimum), cold hp solves (warm ones saved no time: docs/measurements.md), the SCP as the NLP
#: solver and a switch only where the elevator jumps by half its box (with a quarter, a switch
#: was placed in the release transient of the first mesh and the dense-violation rounds then
#: ended at the SCP's iteration limit, R_g 115.75 km)
#: the SUGV's CVP settings: PCHIP controls (the thesis' Eqs. 4.52-4.57), its time spans
SUGV_CVP = CVPOptions(kind="pchip", dt_max=0.1, sample_dt=1.0, dense_window=20.0, dense_dt=0.02)
SUGV_PREFERRED = (
    SUGV_CVP,
    CollocationOptions(dense_dt=0.02, n_intervals=300, n_graded=60, chi=1000.0, graded_until=0.02, degrees=4,
                       max_refinements=2, scp=SCPOptions(trust_quadrature=True, acceptance="merit"),
                       warm_starts=False, transfer="simulate", nlp="scp_sparse", switch_jump=0.5),
)


def _symbolic(p, ground_arc: bool = False, altitude_row: bool = False, wind=None,
              objective: str = "R_g") -> dict:
    """CasADi twin of the range problem (for the IPOPT cross-check of the collocation NLP)."""
    from .model import symbolic as S
    path = [lambda x, u, t: x[P.ALPHA], lambda x, u, t: x[P.QRATE],
            lambda x, u, t: S.load_factor_squared(x, u[0], p)]
    path += [lambda x, u, t: x[P.H]] if ground_arc or altitude_row else []
    col = RANGE_STATE[objective]
    twin = {"dynamics": lambda x, u, t: S.derivative(x, u[0], p, t, wind),
            "objective": lambda xf, tf: -xf[col],
            "path": path}
    if ground_arc:
        return {**twin, "boundary": [lambda x0, xf, tf: xf[P.H]]}
    return {**twin, "stop": lambda x: x[P.H]}
