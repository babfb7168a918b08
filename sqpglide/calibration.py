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

DEG = math.pi / 180.0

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
