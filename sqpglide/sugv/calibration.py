"""Reconstruction of an airframe from the published uncontrolled flight.

The thesis does not publish its airframe.  Its uncontrolled flight with the
elevator held at 6 deg from the release state (Tables 4.4/4.5, column
``max_de``) depends on the airframe alone; :func:`fit_airframe` fits the free
aerodynamic derivatives to those seven numbers by least squares.

Only seven parameter combinations act on the flight ((S/m) CL_alpha, (S/m) CL_de,
(S/m) CD_de, k m/S, (S cbar/Iy) CM_alpha, (S cbar/Iy) CM_de, (S cbar^2/Iy) CM_Q;
CL_Q is practically inert), so mass, inertia, chord, area and CL_Q are held at
plausible values.  The seven numbers leave a family in (k, CD0); the member is
chosen by holding k and CD0 (see ``data/airframes/PROVENANCE.md``).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources

import numpy as np
from scipy.optimize import least_squares

from .simulate import simulate
from .vehicle import Airframe, Scenario, get_scenario
from .units import DEG


#: the seven published numbers and their keys in :meth:`Trajectory.summary`
TARGET_KEYS = ("alpha_max_deg", "Q_min_deg_s", "Q_max_deg_s", "LF_max", "t_s", "R_g_km", "R_h_km")
FREE = ("CL_alpha", "CL_de", "CD_de", "CM_alpha", "CM_de", "CM_Q")
#: typical magnitudes used to scale the fitted parameters
SCALE = {"CL_alpha": 5.0, "CL_de": 0.5, "CD_de": 0.05, "CM_alpha": 0.3, "CM_de": 0.15, "CM_Q": 5.0}


def thesis_targets() -> dict:
    """The ``max_de`` column of Tables 4.4 and 4.5 under the summary keys."""
    ref = json.loads((resources.files("sqpglide") / "data" / "thesis_tables.json").read_text())
    t44, t45 = ref["table_4_4_constraint_maxima"], ref["table_4_5_stopping_values"]
    i = t44["columns"].index("max_de")
    return {"alpha_max_deg": t44["alpha_max"][i], "Q_min_deg_s": t44["Q_min"][i],
            "Q_max_deg_s": t44["Q_max"][i], "LF_max": t44["LF_max"][i],
            "t_s": t45["t_s"][i], "R_g_km": t45["R_g"][i], "R_h_km": t45["R_h"][i]}


def flight_numbers(af: Airframe, scenario: Scenario | None = None, de_deg: float = 6.0,
                   dt: float = 0.02) -> dict:
    """The seven numbers of the uncontrolled flight with the elevator held at ``de_deg``."""
    s = simulate(af, de_deg * DEG, scenario or get_scenario(), dt=dt).summary()
    return {k: s[k] for k in TARGET_KEYS}


def relative_residuals(af: Airframe, targets: dict | None = None, **kw) -> np.ndarray:
    """(simulated - published) / |published| for the seven numbers."""
    targets = targets or thesis_targets()
    got = flight_numbers(af, **kw)
    return np.array([(got[k] - targets[k]) / abs(targets[k]) for k in TARGET_KEYS])


@dataclass
class FitResult:
    airframe: Airframe
    residuals: np.ndarray       # relative, in TARGET_KEYS order
    nfev: int
    success: bool


def fit_airframe(start: Airframe, targets: dict | None = None, free=FREE,
                 scenario: Scenario | None = None, dt: float = 0.02) -> FitResult:
    """Least-squares fit of the ``free`` derivatives of ``start`` to the seven numbers.

    Everything not in ``free`` (mass, Iy, S, cbar, CL_Q, k, CD0) is held.
    """
    targets = targets or thesis_targets()
    scale = np.array([SCALE[n] for n in free])

    def build(z):
        return start.with_(**{n: float(v) for n, v in zip(free, z * scale)})

    def res(z):
        try:
            r = relative_residuals(build(z), targets, scenario=scenario, dt=dt)
        except Exception:
            return np.full(len(TARGET_KEYS), 10.0)
        return np.where(np.isfinite(r), r, 10.0)

    z0 = np.array([getattr(start, n) for n in free]) / scale
    sol = least_squares(res, z0, method="trf", x_scale=1.0, diff_step=1e-6,
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=400)
    af = build(sol.x)
    return FitResult(af, res(sol.x), int(sol.nfev), bool(sol.success))


#: the shipped members and their (k, CD0), the starts of :func:`family_member`
SHIPPED = {
    "reference": (0.165, 0.014),
    "thesis_polar_k0089": (0.089, 0.0),
    "thesis_polar_k0006": (0.006, 0.0),
}
#: continuation steps are at most this long in (k / 0.1, CD0 / 0.01)
STEP = 0.25


def family_member(k: float, CD0: float, name: str | None = None, scenario: Scenario | None = None,
                  dt: float = 0.02, tol: float = 1e-3) -> FitResult:
    """The member of the airframe family with induced-drag factor ``k`` and zero-lift drag ``CD0``,
    refitted to the thesis' uncontrolled flight by continuation in (k, CD0) (steps of at most
    STEP in (k / 0.1, CD0 / 0.01)) from a shipped member, refitting the six free derivatives at
    each step (a direct fit from far away can stall in a local minimum with t_s 1.3 % off).  The
    shipped members are tried nearest first until a fit meets ``tol`` (relative, every number);
    otherwise the best fit found is returned (check its residuals)."""
    from .vehicle import get_airframe
    for label, v in (("k", k), ("CD0", CD0)):
        if not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f"{label}: must be a finite number >= 0, got {v!r}")
    dist = lambda kc: math.hypot((kc[0] - k) / 0.1, (kc[1] - CD0) / 0.01)
    best, nfev = None, 0
    for start_name in sorted(SHIPPED, key=lambda n: dist(SHIPPED[n])):
        fit = _continuation(get_airframe(start_name), SHIPPED[start_name], (k, CD0), dist, scenario, dt)
        nfev += fit.nfev
        if best is None or np.max(np.abs(fit.residuals)) < np.max(np.abs(best[0].residuals)):
            best = (fit, start_name)
        if np.max(np.abs(fit.residuals)) <= tol:
            break
    fit, start_name = best
    label = name or f"family_k{k:g}_CD0{CD0:g}"
    af = fit.airframe.with_(name=label, description=f"Family member k = {k:g}, CD0 = {CD0:g}, derivatives "
                                                    f"refitted to the thesis' uncontrolled 6-deg flight from "
                                                    f"{start_name}.")
    return FitResult(af, fit.residuals, nfev, fit.success)


def _continuation(af, start, target, dist, scenario, dt) -> FitResult:
    (k0, c0), (k, CD0) = start, target
    n = max(1, int(math.ceil(dist((k0, c0)) / STEP)))
    nfev, fit = 0, None
    for i in range(1, n + 1):
        s = i / n
        fit = fit_airframe(af.with_(k=k0 + s * (k - k0), CD0=c0 + s * (CD0 - c0)), scenario=scenario, dt=dt)
        nfev += fit.nfev
        af = fit.airframe
    return FitResult(af, fit.residuals, nfev, fit.success)
