"""The runs by name: ``RUNS[name](airframe, scenario, config, progress) -> Outcome``.

Shared by ``sqpglide reproduce`` and ``sqpglide sweep``.  A runner returns the run's summary (its
record's results), the arrays its figures need, and extras kept in the record beside the
summary (the SQP history of a CVP run).
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..cvp.interpolation import min_node_step
from ..sugv.model import params as P
from ..sugv.range_problem import objective_of
from ..sugv.simulate import Trajectory, simulate
from ..ocp.verify import DENSE_DT
from .config import RunConfig
from ..sugv.units import DEG



@dataclass
class Outcome:
    """What a runner returns: ``results`` (JSON), ``arrays`` (for the figures), ``extra`` (JSON)."""
    results: dict
    arrays: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)



def trajectory_arrays(tr) -> dict:
    return {"t": np.asarray(tr.t), "x": np.asarray(tr.x), "de": np.asarray(tr.de)}


def trajectory_from(arrays: dict, af, sc, stop_reason: str = "ground") -> Trajectory:
    """A :class:`Trajectory` back from stored arrays (for the figures)."""
    return Trajectory(t=arrays["t"], x=arrays["x"], de=arrays["de"], stop_reason=stop_reason,
                      p=af.parameter_vector(sc.g))


def run_max_de(af, sc, cfg: RunConfig, progress=None) -> Outcome:
    """The uncontrolled flight with the elevator held at its upper bound (Table 4.4/4.5 column 1)."""
    t0 = time.perf_counter()
    tr = simulate(af, sc.de_bounds[1], sc, dt=DENSE_DT)
    s = tr.summary()
    s.update(name="max_de", converged=True, certificate=None, kkt=None, iterations=0, nfev=1,
             wall_time_s=time.perf_counter() - t0, max_violation=None)
    return Outcome(s, trajectory_arrays(tr))


def run_guidance(af, sc, cfg: RunConfig, progress=None) -> Outcome:
    """Tables 5.3/5.4: both controllers on cases A and B, and the reachable bands."""
    from .guidance_tables import flight_arrays, guidance_tables
    t0 = time.perf_counter()
    data, flights = guidance_tables(af, sc)
    data["wall_time_s"] = time.perf_counter() - t0
    data["name"] = "guidance"
    return Outcome(data, flight_arrays(flights))


def _verified_summary(ver: dict, af, sc):
    """Trajectory and summary of a dense re-simulation, the worst violations (absolute and
    relative) and the acceptance test: every bound within 1e-3 relative, LF within 0.001."""
    tr = Trajectory(t=ver["t"], x=ver["X"], de=ver["u"][:, 0],
                    stop_reason="ground" if ver["stopped"] else "t_max", p=af.parameter_vector(sc.g),
                    wind=None if sc.wind.still else sc.wind)
    viol = {k: v["max_violation"] for k, v in ver["violations"].items()}
    rel = {k: v["relative"] for k, v in ver["violations"].items()}
    feasible = all(r <= 1e-3 for k, r in rel.items() if k != "LF") and viol.get("LF", 0.0) <= 1e-3
    summary = tr.summary()
    if not sc.wind.still:          # still air: the thesis' records, keys unchanged
        summary["wind"] = list(sc.wind.spec)
    for key in ("objective_gap", "t_f_gap", "agrees"):       # the re-simulation against the NLP
        if key in ver:
            summary[f"resimulation_{key}"] = ver[key]
    return tr, summary, viol, rel, feasible


def diagnosis(s: dict) -> str | None:
    """Why an optimization run has no certificate, in one line, from its summary: the solver's
    message with the KKT residuals where it stopped, and whether the dense re-simulation stops
    before the NLP (the NLP's flight passes through a touch of the ground that the first-crossing
    stop of Eqs. 4.31-4.33 ends at); for a run its iterates showed approaching such a touch
    (:class:`sqpglide.cvp.graze.GrazeWatch`), that finding.  None for a certified run."""
    if s.get("certificate") or s.get("name") in ("max_de", "guidance"):
        return None
    graze = s.get("graze")
    if graze:
        return (f"no maximizer: the supremum is at a touch of the ground (the NLP's flight dips to "
                f"h = {graze['depth'] * 1e3:.1f} mm at t = {graze['t_touch']:.1f} s and flies on; stopped "
                f"after {graze['iteration']} iterations); see ground_arc")
    kkt = s.get("kkt") or {}
    stat, viol = kkt.get("stationarity", math.nan), kkt.get("feasibility", math.nan)
    out = f"no certificate: {s.get('message', '')} (stationarity {stat:.1e}, violation {viol:.1e})"
    t_nlp, t_dense = s.get("t_s_nlp"), s.get("t_s")
    early = t_nlp is not None and t_dense is not None and t_dense < t_nlp
    if s.get("resimulation_agrees") is False and early:
        out += f"; the dense re-simulation stops {t_nlp - t_dense:.1f} s before the NLP (a ground touch)"
    return out


#: the default initial control of the CVP runs: the elevator at 4 deg at every node
DEFAULT_START_DEG = 4.0


#: a seeded start: a level uniform on the elevator's box, plus at each node an independent
#: perturbation uniform on +-SEED_SPREAD_DEG, clipped to the box
SEED_SPREAD_DEG = 0.5


def seeded_control(seed: int, lo: float, hi: float, N: int) -> np.ndarray:
    """The nodal elevator of a seeded start (``numpy.random.default_rng(seed)``): a level c
    uniform on [lo, hi], and c + e_i at node i with e_i uniform on +-SEED_SPREAD_DEG, clipped to
    the box: starts that differ in level and shape, near enough to a glide for the SQP (starts
    with independent nodal values on the whole box kept it in elastic QPs for minutes)."""
    rng = np.random.default_rng(seed)
    level = rng.uniform(lo, hi)
    spread = SEED_SPREAD_DEG * DEG
    return np.clip(level + rng.uniform(-spread, spread, N), lo, hi)


def initial_control(cfg: RunConfig, sc, N: int) -> np.ndarray:
    """The nodal elevator (rad) the CVP runs start from (``--start``, ``--seed``): with a seed,
    :func:`seeded_control`; ``default`` 4 deg (clipped to the box); ``max_de`` the upper bound;
    else the ``de_nodes_deg`` of a JSON file (a run record or its results), which must have N
    values."""
    lo, hi = sc.de_bounds
    if cfg.seed is not None:
        return seeded_control(cfg.seed, lo, hi, N)
    if cfg.start == "default":
        return np.full(N, min(max(DEFAULT_START_DEG * DEG, lo), hi))
    if cfg.start == "max_de":
        return np.full(N, hi)
    return _start_from_file(cfg.start, N, lo, hi)


def _start_from_file(path, N: int, lo: float, hi: float) -> np.ndarray:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"--start: {path} is not a readable JSON file ({type(exc).__name__})") from None
    nodes = (data.get("results", data) if isinstance(data, dict) else {}).get("de_nodes_deg")
    if not isinstance(nodes, list) or len(nodes) != N or not all(isinstance(v, (int, float)) for v in nodes):
        raise InputError(f"--start: {path} has no list 'de_nodes_deg' of {N} numbers")
    return np.clip(np.asarray(nodes, dtype=float) * DEG, lo, hi)


def _cvp_runner(grid: str, N: int, chi: float | None = None, samples: str = "nodes"):
    def run(af, sc, cfg: RunConfig, progress=None) -> Outcome:
        from ..cvp import make_grid
        from ..cvp.solve import solve_cvp
        from ..sugv.range_problem import range_ocp
        ocp = range_ocp(af, sc, objective=cfg.objective)
        nodes = make_grid(grid, 0.0, sc.t_max, N, chi)
        opts = {"maxiter": cfg.maxiter}
        if cfg.hessian:
            opts["hessian"] = cfg.hessian
        count = [0]

        def cb(xk):
            count[0] += 1
            if progress is not None and count[0] % 100 == 0:
                progress(f"      iteration {count[0]}")
        t0 = time.perf_counter()
        u0 = initial_control(cfg, sc, N)
        solver = cfg.nlp_solver
        res = solve_cvp(ocp, nodes,
                        {"nlp_solver": solver, "qp_solver": cfg.qp_solver, "kind": cfg.interp,
                         "samples": samples, "sqp": opts, "sensitivities": cfg.sensitivities},
                        u_guess=u0, callback=cb)
        wall = time.perf_counter() - t0
        # the dense re-simulation (dt = 0.02 s) of the optimal control
        tr, s, viol, rel, feasible = _verified_summary(res.verification, af, sc)
        s.update(objective_record(sc, cfg))
        s.update(cvp_record(res, grid, N, chi, nodes, samples, solver, wall, (viol, rel, feasible),
                            cfg.start if cfg.seed is None else f"seed {cfg.seed}", u0))
        s["diagnosis"] = diagnosis(s)
        return Outcome(s, trajectory_arrays(tr), {"sqp_history": res.nlp.history})
    return run


def objective_record(sc, cfg: RunConfig) -> dict:
    """The range a CVP or collocation run maximized (``range_objective``), in its record when it
    is not the thesis' own case (still air, R_g): the still-air records keep their keys."""
    if sc.wind.still and cfg.objective is None:
        return {}
    return {"range_objective": objective_of(sc, cfg.objective)}


def cvp_record(res, grid: str, N: int, chi, nodes, samples: str, solver: str, wall: float, dense: tuple,
               start: str, u0) -> dict:
    """The results of a thesis CVP run: its solve ``res``, grid and settings, wall time, the dense
    check's (violation, relative violation, feasible) and the start."""
    viol, rel, feasible = dense
    return dict(
        name=f"{'uniform' if grid == 'uniform' else 'nonuniform'}_N{N}"
        + ("" if chi is None else f"_chi{chi:g}"),
        grid=grid,
        N=N,
        chi=chi,
        nodes=nodes.tolist(),
        de_nodes_deg=(res.U[:, 0] / DEG).tolist(),
        converged=res.converged,
        verified=res.verified,
        certificate=res.certificate,
        pieces=res.nlp.get("pieces"),            # our SQP on PCHIP pieces; None otherwise
        hessian=res.nlp.get("hessian"),
        message=str(res.nlp.message),
        kkt=res.kkt,
        nlp_max_constraint_violation=float(res.nlp.get("maxcv", np.nan)),
        max_violation=viol,
        max_violation_relative=rel,
        feasible_dense=bool(feasible),
        iterations=res.nit,
        nfev=int(res.nlp.nfev),
        wall_time_s=wall,
        t_s_nlp=res.t_s,
        nlp_solver=solver,
        constraint_samples=samples,
        n_constraint_rows=res.transcription.m_ineq,
        sample_rounds=res.extra.get("sample_rounds", []),
        graze=res.extra.get("graze"),
        interpolation=res.transcription.kind,
        sensitivities=res.extra["sensitivities"],
        de_min_node_step_deg=float(min_node_step(res.U[:, 0])[0] / DEG),
        start=start,
        de_start_deg=(u0 / DEG).tolist(),
    )


#: the collocation run's LG-point limit (its other mesh settings are the ``--colloc-*`` options of
#: RunConfig, over the range problem's preferred ones)
COLLOCATION_MAX_POINTS = 8000


def collocation_options(cfg: RunConfig) -> dict:
    """The collocation run's options (:class:`sqpglide.CollocationOptions`, over the range
    problem's preferred ones) from the run configuration; studies start from these."""
    return {"n_intervals": cfg.colloc_intervals, "max_refinements": cfg.colloc_refinements,
            "feasibility_refinements": cfg.colloc_splits, "max_points": COLLOCATION_MAX_POINTS,
            "scp": {"qp_solver": cfg.colloc_qp}}


def run_collocation(af, sc, cfg: RunConfig, progress=None) -> Outcome:
    """hp LG collocation (the GPOPS comparator of Tables 4.6/4.7), verified densely."""
    return collocation_outcome(af, sc, cfg, "first_crossing", progress)


def run_ground_arc(af, sc, cfg: RunConfig, progress=None) -> Outcome:
    """The range problem made well-posed (``range_ocp(formulation="ground_arc")``: h >= 0 on the
    whole flight, h(t_f) = 0, t_f free up to t_m), by the collocation run's method and settings;
    its optimum is the supremum of the first-crossing problem.  Its record adds where the flight
    comes closest to the ground before its end."""
    out = collocation_outcome(af, sc, cfg, "ground_arc", progress)
    out.results.update(closest_approach(out.arrays))
    return out


#: the last seconds of a flight that count as its final descent (not an approach to the ground)
FINAL_DESCENT_S = 30.0


def closest_approach(arrays: dict) -> dict:
    """The lowest altitude of a flight before its final descent (the last FINAL_DESCENT_S
    seconds) and when: a flight that touches the ground on the way shows h_min_m = 0 there."""
    t, h = arrays["t"], arrays["x"][:, P.H]
    before = t < t[-1] - FINAL_DESCENT_S
    k = int(np.argmin(h[before]))
    return {"h_min_before_descent_m": float(h[before][k]), "t_h_min_s": float(t[before][k])}


def collocation_guess(af, sc) -> dict:
    """The collocation run's initial guess: a constant elevator of 5 degrees (within the
    scenario's box) and the final time of the uncontrolled flight under it (0.9 t_m when it does
    not reach the ground); ``u_guess`` and ``t_guess`` for :func:`sqpglide.solve_collocation`."""
    de0 = min(max(5.0 * DEG, sc.de_bounds[0]), sc.de_bounds[1])
    flight = simulate(af, de0, sc)
    t_guess = float(flight.t_s) if flight.stop_reason == "ground" else 0.9 * sc.t_max
    return {"u_guess": [de0], "t_guess": t_guess}


def collocation_outcome(af, sc, cfg: RunConfig, formulation: str, progress=None) -> Outcome:
    """The collocation run on the range problem stated as ``formulation``, verified densely."""
    from ..collocation.solve import solve_collocation
    from ..sugv.range_problem import range_ocp
    ocp = range_ocp(af, sc, formulation=formulation, objective=cfg.objective)
    guess = collocation_guess(af, sc)

    def mesh_row(h):
        if progress is not None:
            progress(f"      mesh {h['refinement']}: {h['intervals']} intervals, {h['points']} LG points, "
                     f"{h['iterations']} SCP iterations, R_aleph = {-h['objective'] / 1e3:.4f} km, "
                     f"max interval error {h['max_error']:.1e}")

    def it_row(h):
        if progress is not None and h["iter"] % 10 == 0:
            progress(f"        SCP iteration {h['iter']}: violation {h['cv']:.1e}, step {h['step']:.1e}")
    t0 = time.perf_counter()
    res = solve_collocation(ocp, collocation_options(cfg), **guess, progress=mesh_row, callback=it_row)
    wall = time.perf_counter() - t0
    tr, s, viol, rel, feasible = _verified_summary(res.verification, af, sc)
    s.update(objective_record(sc, cfg))
    ev = res.transcription.evaluate(res.z)
    xf = ev["x_f"]
    s.update(
        name="collocation" if formulation == "first_crossing" else formulation,
        formulation=formulation,
        converged=res.converged,
        certificate=res.certificate,
        message=str(res.nlp.message),
        kkt=res.nlp.kkt,
        nlp_max_constraint_violation=float(res.nlp.maxcv),
        max_violation=viol,
        max_violation_relative=rel,
        feasible_dense=bool(feasible),
        iterations=res.nit,
        scp_iterations=int(res.nlp.nit),
        nfev=int(res.nlp.nfev),
        wall_time_s=wall,
        t_s_nlp=float(res.t_f),
        R_g_km_nlp=float(xf[P.ALEPH] / 1e3),
        R_h_km_nlp=float(xf[P.R] / 1e3),
        mesh_intervals=len(res.degrees),
        mesh_points=res.n_points,
        n_variables=int(res.transcription.n_var),
        mesh_max_error=float(np.max(res.errors)),
        mesh_history=res.history,
        mesh_degrees_histogram={int(k): int(v) for k, v in zip(*np.unique(res.degrees, return_counts=True))},
        nlp_solver=str(res.history[-1]["solver"]),
        hp_converged=bool(res.hp_converged),
        verified=bool(res.verified),
        checked_intervals=res.n_checked_intervals,
        constraint_samples=f"LG points; check points in {res.n_checked_intervals} of "
        f"{len(res.degrees)} intervals",
        backed_off_intervals=int(np.sum(np.any(res.transcription.path_margins > 0, axis=1))),
        path_margins=path_margin_summary(res.transcription),
    )
    return Outcome(s, trajectory_arrays(tr))


def path_margin_summary(tr) -> dict:
    """Per path constraint: the largest back-off of the final collocation NLP
    (:func:`sqpglide.collocation.solve.backed_off`) relative to the size of its largest finite
    bound (its scale where that is zero), and in how many intervals."""
    from ..collocation.solve import bound_sides
    out = {}
    for q, pc in enumerate(tr.ocp.path):
        m = tr.path_margins[:, q] * pc.scale
        size = max((abs(b) for b, _ in bound_sides(pc)), default=0.0) or pc.scale
        out[pc.name] = {"max_relative": float(np.max(m, initial=0.0) / size),
                        "intervals": int(np.sum(m > 0))}
    return out


RUNS = {"max_de": run_max_de,
        "uniform_N10": _cvp_runner("uniform", 10), "uniform_N15": _cvp_runner("uniform", 15),
        "uniform_N20": _cvp_runner("uniform", 20),
        "nonuniform_N10": _cvp_runner("exponential", 10), "nonuniform_N15": _cvp_runner("exponential", 15),
        "nonuniform_N20": _cvp_runner("exponential", 20),
        "nonuniform_N20_chi400": _cvp_runner("exponential", 20, 400.0, samples="dense"),
        "collocation": run_collocation, "ground_arc": run_ground_arc,
        "guidance": run_guidance}


#: the environment variable naming runs (comma-separated) that, once started, wait until their
#: process is signalled or killed instead of running: the interruption tests use it to have a
#: run that is certainly still in progress when their signal arrives (docs/runs.md)
HOLD_VARIABLE = "SQPGLIDE_HOLD_RUNS"


def held(name: str) -> bool:
    """Whether run ``name`` is one that :data:`HOLD_VARIABLE` asks to hold."""
    return name in os.environ.get(HOLD_VARIABLE, "").split(",")


def run(name: str, af, sc, cfg: RunConfig, progress=None) -> Outcome:
    """Run ``name`` (one of :data:`RUNS`); a run named in :data:`HOLD_VARIABLE` waits for a
    signal instead (it never returns)."""
    while held(name):
        time.sleep(3600.0)
    return RUNS[name](af, sc, cfg, progress=progress)
