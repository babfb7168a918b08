"""QP layer: one adapter over qpsolvers for every backend, with answers checked.

``solve_qp(QPProblem(...), backend)`` -> :class:`QPSolution`.
"""
from .backends import BACKENDS, available
from .problem import QPProblem, QPSolution, rows_redundant_in_box
from .solve import check, solve_qp
from .working_set import solve_on_working_set

__all__ = ["QPProblem", "QPSolution", "solve_qp", "check", "available", "BACKENDS", "rows_redundant_in_box",
           "solve_on_working_set"]
