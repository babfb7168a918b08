"""Test problems with known optima (Hock-Schittkowski collection, the thesis' tank, the CSTR,
a stopping-manifold problem whose optimum skims the manifold) and the OCP gallery
(:data:`GALLERY`): the brachistochrone, the minimum-time double integrator, Goddard's rocket, a
design-parameter problem, the CSTR, and the classic mesh-refinement benchmarks -- the moon
lander (bang-bang), the Bryson-Denham problem (a state constraint active on an arc), Zermelo's
navigation problem, the hyper-sensitive problem (boundary layers), Van der Pol's oscillator, and
a parameter estimation from measurements at interior times (alpha-pinene, :mod:`.pinene`), a
minimum-energy flight through waypoints (conditions at interior times, :mod:`.waypoints`);
and a minimum-time Dubins car (:mod:`.dubins`, optimum pi/2 + 2).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from . import (brachistochrone, bryson_denham, design_parameter, goddard, hyper_sensitive, min_time,
               moon_lander, van_der_pol, zermelo)
from . import pinene, waypoints
from .cstr import cstr_dynamics, cstr_ocp
from .hock_schittkowski import PROBLEMS, Problem, get, tank
from .skim import SKIM_RANGE, SKIM_T_S, skim_ocp


@dataclass(frozen=True)
class GalleryProblem:
    """A gallery entry: ``make()`` builds the OCP; ``optimum`` is the known optimal objective
    (or a function computing it by an independent method); ``guess`` holds the keywords of the
    initial guess (``u_guess``, ``t_guess``) every solver gets; ``reference`` says where the
    optimum comes from and ``accuracy`` how far from the exact one it may be (relative)."""
    make: Callable
    optimum: float | Callable[[], float]
    guess: dict
    reference: str
    accuracy: float


def _cstr_reference() -> float:
    """The CSTR's cost by control vector iteration (Pontryagin, Eq. 4.26), an independent method."""
    from .pontryagin import control_vector_iteration
    return float(control_vector_iteration(cstr_ocp(), n_grid=161, W=0.5, tol=1e-7, maxiter=600).cost)


#: the gallery: name -> :class:`GalleryProblem`
_P = GalleryProblem
GALLERY = {
    "brachistochrone": _P(brachistochrone.brachistochrone_ocp, brachistochrone.brachistochrone_time(),
                          brachistochrone.GUESS, "cycloid (analytic)", 1e-12),
    "min_time": _P(min_time.min_time_ocp, min_time.min_time(), min_time.GUESS, "bang-bang (analytic)", 1e-12),
    # COPS prints 1.01283 (5 digits, truncated): within 1e-5 of the optimum
    "goddard": _P(goddard.goddard_ocp, -goddard.H_F_PUBLISHED, goddard.GUESS, "COPS, 5 digits", 1e-5),
    "design_parameter": _P(design_parameter.design_parameter_ocp, design_parameter.OPTIMUM["objective"],
                           design_parameter.GUESS, "analytic", 1e-12),
    "cstr": _P(cstr_ocp, _cstr_reference, {"u_guess": [0.5]}, "Pontryagin (CVI, 161 nodes)", 2e-3),
    "moon_lander": _P(moon_lander.moon_lander_ocp, lambda: moon_lander.moon_lander_optimum()["objective"],
                      moon_lander.GUESS, "bang-bang, sqrt(68) (analytic)", 1e-12),
    "bryson_denham": _P(bryson_denham.bryson_denham_ocp,
                        lambda: bryson_denham.bryson_denham_optimum()["objective"],
                        bryson_denham.GUESS, "state constraint arc, 4/(9 l) (analytic)", 1e-12),
    "zermelo": _P(zermelo.zermelo_ocp, lambda: zermelo.zermelo_optimum()["objective"], zermelo.GUESS,
                  "Pontryagin (closed form, one root)", 1e-10),
    "hyper_sensitive": _P(hyper_sensitive.hyper_sensitive_ocp, hyper_sensitive.hyper_sensitive_optimum,
                          hyper_sensitive.GUESS, "boundary layers by HJB (analytic, t_f = 50)", 1e-12),
    "van_der_pol": _P(van_der_pol.van_der_pol_ocp, van_der_pol.van_der_pol_reference, van_der_pol.GUESS,
                      "multiple shooting + IPOPT, extrapolated (needs casadi)",
                      van_der_pol.REFERENCE_ACCURACY),
    "pinene": _P(pinene.pinene_ocp, lambda: pinene.pinene_reference()["objective"], pinene.GUESS,
                 "SciPy least squares on a BDF integration (COPS 3.0: 19.8721)", 1e-8),
    "waypoints": _P(waypoints.waypoints_ocp, lambda: waypoints.waypoints_optimum()["objective"],
                    waypoints.GUESS, "the clamped cubic spline (Holladay)", 1e-12),
}


def known_optimum(name: str) -> float:
    """The gallery problem's known optimum (computed for the CSTR and Van der Pol's oscillator)."""
    opt = GALLERY[name].optimum
    return float(opt() if callable(opt) else opt)


__all__ = ["GALLERY", "GalleryProblem", "known_optimum", "brachistochrone", "bryson_denham",
           "design_parameter", "goddard", "hyper_sensitive", "min_time", "moon_lander", "pinene",
           "van_der_pol", "waypoints", "zermelo", "PROBLEMS", "Problem", "get", "tank", "cstr_ocp",
           "cstr_dynamics",
           "skim_ocp", "SKIM_RANGE", "SKIM_T_S"]
