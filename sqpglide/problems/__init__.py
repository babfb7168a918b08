"""Test problems with known optima (Hock-Schittkowski collection, the thesis' tank, the CSTR,
a stopping-manifold problem whose optimum skims the manifold) and the OCP gallery: the
brachistochrone, the minimum-time double integrator, Goddard's rocket and a design-parameter
problem (:data:`GALLERY`)."""
from . import brachistochrone, design_parameter, goddard, min_time
from .cstr import cstr_dynamics, cstr_ocp
from .hock_schittkowski import PROBLEMS, Problem, get, tank
from .skim import SKIM_RANGE, SKIM_T_S, skim_ocp

#: the gallery: name -> (problem factory, known optimum of the objective, initial guess, reference)
GALLERY = {
    "brachistochrone": (brachistochrone.brachistochrone_ocp, brachistochrone.brachistochrone_time(),
                        brachistochrone.GUESS, "cycloid (analytic)"),
    "min_time": (min_time.min_time_ocp, min_time.min_time(), min_time.GUESS, "bang-bang (analytic)"),
    "goddard": (goddard.goddard_ocp, -goddard.H_F_PUBLISHED, goddard.GUESS, "COPS, 5 digits"),
    "design_parameter": (design_parameter.design_parameter_ocp, design_parameter.OPTIMUM["objective"],
                         design_parameter.GUESS, "analytic"),
    "cstr": (cstr_ocp, lambda: _cstr_reference(), {"u_guess": [0.5]}, "Pontryagin (CVI, 161 nodes)"),
}


def _cstr_reference() -> float:
    """The CSTR's cost by control vector iteration (Pontryagin, Eq. 4.26), an independent method."""
    from .pontryagin import control_vector_iteration
    return float(control_vector_iteration(cstr_ocp(), n_grid=161, W=0.5, tol=1e-7, maxiter=600).cost)


def known_optimum(name: str) -> float:
    """The gallery problem's known optimum (computed for the CSTR)."""
    opt = GALLERY[name][1]
    return float(opt() if callable(opt) else opt)


__all__ = ["GALLERY", "known_optimum", "brachistochrone", "design_parameter", "goddard", "min_time",
           "PROBLEMS", "Problem", "get", "tank", "cstr_ocp", "cstr_dynamics", "skim_ocp", "SKIM_RANGE",
           "SKIM_T_S"]
