"""Test problems with known optima (Hock-Schittkowski collection and the thesis' tank)."""
from .cstr import cstr_dynamics, cstr_ocp
from .hock_schittkowski import PROBLEMS, Problem, get, tank

__all__ = ["PROBLEMS", "Problem", "get", "tank", "cstr_ocp", "cstr_dynamics"]
