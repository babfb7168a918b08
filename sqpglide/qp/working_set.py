"""A QP with many inequality rows solved on a working set of them, the answer checked on all.

    minimize 1/2 x'Px + q'x  s.t.  G x <= h,  A x = b,  lb <= x <= ub

Most rows of a densely sampled path constraint are far from their bound.  Leaving a row out
relaxes the QP; when the relaxed QP's answer satisfies every row left out, it is the answer of
the whole QP (a convex QP: the relaxation's minimizer is feasible for the original, so it
minimizes it too), with zero multipliers on the rows left out.  :func:`solve_on_working_set`
starts from the rows with h_i at most ``margin`` (the ones near their bound at the current
point) and adds every row the answer violates, until none is violated; the final answer is
checked by :func:`sqpglide.qp.check` on the *whole* problem, like every other answer.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .problem import QPProblem, QPSolution
from .problem import CHECK_TOL, check

#: rows with h_i at most this (the problem's units; scaled rows in the SQP) start in the set
WORKING_SET_MARGIN = 0.1
#: rows left out that an answer violates by more than this (relative to max(1, |h_i|)) join
WORKING_SET_VIOLATION = 1e-9
#: rounds of adding violated rows before the whole problem is solved instead
WORKING_SET_ROUNDS = 8


def initial_rows(problem: QPProblem, margin: float = WORKING_SET_MARGIN) -> np.ndarray:
    """The rows a working set starts from: h_i <= ``margin`` (bool mask over the rows of G)."""
    return np.asarray(problem.h, dtype=float) <= margin


def solve_on_working_set(problem: QPProblem, solve, *, margin: float = WORKING_SET_MARGIN,
                         tol: float = CHECK_TOL, rounds: int = WORKING_SET_ROUNDS) -> QPSolution:
    """Solve ``problem`` through ``solve(QPProblem) -> QPSolution`` on a working set of its
    inequality rows (module docstring).  The answer carries the multipliers of every row (zero
    on the rows left out), its ``attempts`` over all rounds (each marked with its ``rows``),
    ``time`` summed, ``working_set`` (the rows of the last round, and the rounds) and ``ok`` from
    the check on the whole problem.  After ``rounds`` rounds without a consistent set the whole
    problem is solved."""
    if problem.G is None or problem.G.shape[0] == 0:
        return solve(problem)
    G, h = problem.G, np.asarray(problem.h, dtype=float)
    rows = initial_rows(problem, margin)
    attempts, total = [], 0.0
    for k in range(rounds):
        sol = solve(replace(problem, G=G[rows], h=h[rows]))
        attempts += [{**a, "rows": int(rows.sum())} for a in sol.attempts]
        total += sol.time
        if sol.x is None:
            break
        over = (G @ sol.x - h) > WORKING_SET_VIOLATION * np.maximum(1.0, np.abs(h))
        joining = over & ~rows
        if not joining.any():
            return _whole(problem, sol, rows, k + 1, attempts, total, tol)
        rows = rows | joining
    sol = solve(problem)
    attempts += [{**a, "rows": int(G.shape[0])} for a in sol.attempts]
    return replace(sol, attempts=attempts, time=total + sol.time,
                   working_set={"rows": int(G.shape[0]), "rounds": rounds + 1})


def _whole(problem: QPProblem, sol: QPSolution, rows, n_rounds: int, attempts, total: float,
           tol: float) -> QPSolution:
    """The answer of the working set as one of the whole problem, checked on all its rows."""
    z = np.zeros(problem.G.shape[0])
    z[rows] = sol.z
    full = replace(sol, z=z, attempts=attempts, time=total)
    ok, res = check(problem, full, tol)
    return replace(full, ok=bool(sol.ok and ok), residuals=res or sol.residuals,
                   working_set={"rows": int(rows.sum()), "rounds": n_rounds})
