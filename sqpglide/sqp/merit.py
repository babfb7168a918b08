"""Exact L1 merit function with one weight per constraint,

    phi(x; mu) = f(x) + sum_i mu_i |c_E,i(x)| + sum_j mu_j max(0, -c_I,j(x)),

and Powell's penalty rule, which follows the QP multipliers up and down.
"""
from __future__ import annotations

import numpy as np


def violations(c_eq: np.ndarray, c_ineq: np.ndarray) -> np.ndarray:
    """Per-constraint violations (|c_E|, max(0, -c_I)) stacked."""
    return np.concatenate([np.abs(c_eq), np.maximum(-c_ineq, 0.0)])


def l1_violation(c_eq: np.ndarray, c_ineq: np.ndarray, mu=1.0) -> float:
    """Weighted ||c_E||_1 + ||min(0, c_I)||_1 (weights ``mu``, scalar or per constraint)."""
    return float(np.sum(mu * violations(c_eq, c_ineq)))


def max_violation(c_eq, c_ineq, x=None, lb=None, ub=None) -> float:
    """Largest violation of any constraint or bound (inf-norm)."""
    v = max(float(np.max(np.abs(c_eq), initial=0.0)), float(np.max(-c_ineq, initial=0.0)))
    if x is not None:
        v = max(v, float(np.max(lb - x, initial=0.0)), float(np.max(x - ub, initial=0.0)))
    return max(v, 0.0)


def merit(f: float, c_eq, c_ineq, mu) -> float:
    return f + l1_violation(c_eq, c_ineq, mu)


#: no weight below this fraction of the largest one: a constraint whose multiplier is zero
#: would otherwise cost nothing to violate, and a step could trade a large violation of it
#: for a small decrease of f (a stop that jumps to a later crossing, say)
PENALTY_FLOOR = 1e-2


def update_penalty(mu: np.ndarray | None, multipliers: np.ndarray, margin: float = 1e-8,
                   floor: float = PENALTY_FLOOR) -> np.ndarray:
    """Powell's rule: mu_i = max(|lambda_i| + margin, (mu_i + |lambda_i|) / 2), and at least
    ``floor`` times the largest weight.

    mu_i >= |lambda_i| keeps the QP step a descent direction of the merit; the
    average lets a weight that was once driven up by a poor early step come
    back down (a monotone penalty would stall the line search for good).
    """
    lam = np.abs(np.asarray(multipliers, dtype=float))
    if mu is None or np.size(mu) != lam.size:
        mu = lam + margin
    else:
        mu = np.maximum(lam + margin, 0.5 * (mu + lam))
    return np.maximum(mu, floor * float(np.max(mu, initial=0.0)))
