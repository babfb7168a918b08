"""Test problems with known optima (Hock-Schittkowski collection and the thesis' tank)."""
from .hock_schittkowski import PROBLEMS, Problem, get, tank

__all__ = ["PROBLEMS", "Problem", "get", "tank"]
