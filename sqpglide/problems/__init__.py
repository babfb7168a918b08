"""Test problems with known optima (Hock-Schittkowski collection, the thesis' tank, the CSTR,
a stopping-manifold problem whose optimum skims the manifold)."""
from .cstr import cstr_dynamics, cstr_ocp
from .hock_schittkowski import PROBLEMS, Problem, get, tank
from .skim import SKIM_RANGE, SKIM_T_S, skim_ocp

__all__ = ["PROBLEMS", "Problem", "get", "tank", "cstr_ocp", "cstr_dynamics", "skim_ocp", "SKIM_RANGE",
           "SKIM_T_S"]
