"""Constrained test problems with known optima, in scipy's calling convention.

From W. Hock and K. Schittkowski, *Test Examples for Nonlinear Programming
Codes* (1981), plus the closed-tank example of the thesis (Sec. 4.1.1.1).
Each :class:`Problem` carries the known optimal value (and point where it is
unique) and a category used by the benchmark.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np


@dataclass
class Problem:
    name: str
    fun: Callable
    x0: np.ndarray
    f_opt: float
    category: str                      # eq, ineq, mixed, bounds, infeasible-start, degenerate
    bounds: list | None = None
    constraints: list = field(default_factory=list)
    x_opt: np.ndarray | None = None
    jac: Callable | None = None

    def kwargs(self) -> dict:
        """Arguments for ``minimize(**p.kwargs())`` in scipy's convention."""
        return {"fun": self.fun, "x0": np.array(self.x0, dtype=float), "jac": self.jac,
                "bounds": self.bounds, "constraints": self.constraints}


def eq(f):
    return {"type": "eq", "fun": f}


def ineq(f):
    return {"type": "ineq", "fun": f}


def tank(volume: float = 1.0) -> Problem:
    """Closed cylindrical tank of volume V with least surface (thesis Sec. 4.1.1.1).

    min 2 pi R (R + H)  s.t.  pi R^2 H = V.  Optimum R* = (V/2pi)^(1/3),
    H* = 2 R* = (4V/pi)^(1/3), A* = 6 pi R*^2, multiplier of the equality in
    the thesis' Lagrangian L = A + lambda (pi R^2 H - V): lambda* = -2/R*.
    """
    R = (volume / (2 * math.pi)) ** (1 / 3)
    return Problem("tank", lambda x: 2 * math.pi * x[0] * (x[0] + x[1]), np.array([1.0, 1.0]),
                   6 * math.pi * R * R, "eq",
                   constraints=[eq(lambda x: math.pi * x[0] ** 2 * x[1] - volume)],
                   bounds=[(1e-3, None), (1e-3, None)], x_opt=np.array([R, 2 * R]),
                   jac=lambda x: np.array([2 * math.pi * (2 * x[0] + x[1]), 2 * math.pi * x[0]]))


def _hs100():
    def f(x):
        return ((x[0] - 10) ** 2 + 5 * (x[1] - 12) ** 2 + x[2] ** 4 + 3 * (x[3] - 11) ** 2
                + 10 * x[4] ** 6 + 7 * x[5] ** 2 + x[6] ** 4 - 4 * x[5] * x[6] - 10 * x[5] - 8 * x[6])
    cons = [
        ineq(lambda x: 127 - 2 * x[0] ** 2 - 3 * x[1] ** 4 - x[2] - 4 * x[3] ** 2 - 5 * x[4]),
        ineq(lambda x: 282 - 7 * x[0] - 3 * x[1] - 10 * x[2] ** 2 - x[3] + x[4]),
        ineq(lambda x: 196 - 23 * x[0] - x[1] ** 2 - 6 * x[5] ** 2 + 8 * x[6]),
        ineq(lambda x: -4 * x[0] ** 2 - x[1] ** 2 + 3 * x[0] * x[1] - 2 * x[2] ** 2 - 5 * x[5] + 11 * x[6]),
    ]
    return Problem("hs100", f, np.array([1, 2, 0, 4, 0, 1, 1.0]), 680.6300573, "ineq", constraints=cons,
                   x_opt=np.array([2.330499, 1.951372, -0.4775414, 4.365726, -0.6244870, 1.038131, 1.594227]))


s3, s2 = math.sqrt(3), math.sqrt(2)
PROBLEMS: list[Problem] = [
    tank(1.0),
    Problem(
        "hs001",
        lambda x: 100 * (x[1] - x[0] ** 2) ** 2 + (1 - x[0]) ** 2,
        np.array([-2.0, 1.0]),
        0.0,
        "bounds",
        bounds=[(None, None), (-1.5, None)],
        x_opt=np.array([1.0, 1.0]),
    ),
    Problem(
        "hs003",
        lambda x: x[1] + 1e-5 * (x[1] - x[0]) ** 2,
        np.array([10.0, 1.0]),
        0.0,
        "bounds",
        bounds=[(None, None), (0.0, None)],
        x_opt=np.array([0.0, 0.0]),
    ),
    Problem(
        "hs004",
        lambda x: (x[0] + 1) ** 3 / 3 + x[1],
        np.array([1.125, 0.125]),
        8 / 3,
        "bounds",
        bounds=[(1.0, None), (0.0, None)],
        x_opt=np.array([1.0, 0.0]),
    ),
    Problem(
        "hs005",
        lambda x: math.sin(x[0] + x[1]) + (x[0] - x[1]) ** 2 - 1.5 * x[0] + 2.5 * x[1] + 1,
        np.array([0.0, 0.0]),
        -s3 / 2 - math.pi / 3,
        "bounds",
        bounds=[(-1.5, 4.0), (-3.0, 3.0)],
        x_opt=np.array([0.5 - math.pi / 3, -0.5 - math.pi / 3]),
    ),
    Problem(
        "hs038",
        lambda x: (
            100 * (x[1] - x[0] ** 2) ** 2
            + (1 - x[0]) ** 2
            + 90 * (x[3] - x[2] ** 2) ** 2
            + (1 - x[2]) ** 2
            + 10.1 * ((x[1] - 1) ** 2 + (x[3] - 1) ** 2)
            + 19.8 * (x[1] - 1) * (x[3] - 1)
        ),
        np.array([-3.0, -1.0, -3.0, -1.0]),
        0.0,
        "bounds",
        bounds=[(-10, 10)] * 4,
        x_opt=np.ones(4),
    ),
    Problem(
        "hs006",
        lambda x: (1 - x[0]) ** 2,
        np.array([-1.2, 1.0]),
        0.0,
        "eq",
        constraints=[eq(lambda x: 10 * (x[1] - x[0] ** 2))],
        x_opt=np.array([1.0, 1.0]),
    ),
    Problem(
        "hs007",
        lambda x: math.log(1 + x[0] ** 2) - x[1],
        np.array([2.0, 2.0]),
        -s3,
        "eq",
        constraints=[eq(lambda x: (1 + x[0] ** 2) ** 2 + x[1] ** 2 - 4)],
        x_opt=np.array([0.0, s3]),
    ),
    Problem(
        "hs008",
        lambda x: -1.0,
        np.array([2.0, 1.0]),
        -1.0,
        "degenerate",
        constraints=[eq(lambda x: x[0] ** 2 + x[1] ** 2 - 25), eq(lambda x: x[0] * x[1] - 9)],
    ),
    Problem(
        "hs009",
        lambda x: math.sin(math.pi * x[0] / 12) * math.cos(math.pi * x[1] / 16),
        np.array([0.0, 0.0]),
        -0.5,
        "eq",
        constraints=[eq(lambda x: 4 * x[0] - 3 * x[1])],
    ),
    Problem(
        "hs026",
        lambda x: (x[0] - x[1]) ** 2 + (x[1] - x[2]) ** 4,
        np.array([-2.6, 2.0, 2.0]),
        0.0,
        "degenerate",
        constraints=[eq(lambda x: (1 + x[1] ** 2) * x[0] + x[2] ** 4 - 3)],
    ),
    Problem(
        "hs028",
        lambda x: (x[0] + x[1]) ** 2 + (x[1] + x[2]) ** 2,
        np.array([-4.0, 1.0, 1.0]),
        0.0,
        "eq",
        constraints=[eq(lambda x: x[0] + 2 * x[1] + 3 * x[2] - 1)],
        x_opt=np.array([0.5, -0.5, 0.5]),
    ),
    Problem(
        "hs039",
        lambda x: -x[0],
        np.array([2.0, 2.0, 2.0, 2.0]),
        -1.0,
        "eq",
        constraints=[eq(lambda x: x[1] - x[0] ** 3 - x[2] ** 2), eq(lambda x: x[0] ** 2 - x[1] - x[3] ** 2)],
        x_opt=np.array([1.0, 1.0, 0.0, 0.0]),
    ),
    Problem(
        "hs040",
        lambda x: -x[0] * x[1] * x[2] * x[3],
        np.full(4, 0.8),
        -0.25,
        "eq",
        constraints=[
            eq(lambda x: x[0] ** 3 + x[1] ** 2 - 1),
            eq(lambda x: x[0] ** 2 * x[3] - x[2]),
            eq(lambda x: x[3] ** 2 - x[1]),
        ],
        x_opt=np.array([2 ** (-1 / 3), 2**-0.5, 2 ** (-11 / 12), 2**-0.25]),
    ),
    Problem(
        "hs042",
        lambda x: (x[0] - 1) ** 2 + (x[1] - 2) ** 2 + (x[2] - 3) ** 2 + (x[3] - 4) ** 2,
        np.ones(4),
        28 - 10 * s2,
        "eq",
        constraints=[eq(lambda x: x[0] - 2), eq(lambda x: x[2] ** 2 + x[3] ** 2 - 2)],
        x_opt=np.array([2.0, 2.0, 0.6 * s2, 0.8 * s2]),
    ),
    Problem(
        "hs048",
        lambda x: (x[0] - 1) ** 2 + (x[1] - x[2]) ** 2 + (x[3] - x[4]) ** 2,
        np.array([3.0, 5.0, -3.0, 2.0, -2.0]),
        0.0,
        "eq",
        constraints=[eq(lambda x: np.sum(x) - 5), eq(lambda x: x[2] - 2 * (x[3] + x[4]) + 3)],
        x_opt=np.ones(5),
    ),
    Problem(
        "hs010",
        lambda x: x[0] - x[1],
        np.array([-10.0, 10.0]),
        -1.0,
        "infeasible-start",
        constraints=[ineq(lambda x: -3 * x[0] ** 2 + 2 * x[0] * x[1] - x[1] ** 2 + 1)],
        x_opt=np.array([0.0, 1.0]),
    ),
    Problem(
        "hs011",
        lambda x: (x[0] - 5) ** 2 + x[1] ** 2 - 25,
        np.array([4.9, 0.1]),
        -8.498464223,
        "ineq",
        constraints=[ineq(lambda x: -(x[0] ** 2) + x[1])],
        x_opt=np.array([1.234679, 1.524465]),
    ),
    Problem(
        "hs012",
        lambda x: 0.5 * x[0] ** 2 + x[1] ** 2 - x[0] * x[1] - 7 * x[0] - 7 * x[1],
        np.array([0.0, 0.0]),
        -30.0,
        "ineq",
        constraints=[ineq(lambda x: 25 - 4 * x[0] ** 2 - x[1] ** 2)],
        x_opt=np.array([2.0, 3.0]),
    ),
    Problem(
        "hs013",
        lambda x: (x[0] - 2) ** 2 + x[1] ** 2,
        np.array([-2.0, -2.0]),
        1.0,
        "degenerate",
        bounds=[(0, None), (0, None)],
        constraints=[ineq(lambda x: (1 - x[0]) ** 3 - x[1])],
        x_opt=np.array([1.0, 0.0]),
    ),
    Problem(
        "hs014",
        lambda x: (x[0] - 2) ** 2 + (x[1] - 1) ** 2,
        np.array([2.0, 2.0]),
        9 - 23 * math.sqrt(7) / 8,
        "infeasible-start",
        constraints=[eq(lambda x: x[0] - 2 * x[1] + 1), ineq(lambda x: -(x[0] ** 2) / 4 - x[1] ** 2 + 1)],
        x_opt=np.array([0.5 * (math.sqrt(7) - 1), 0.25 * (math.sqrt(7) + 1)]),
    ),
    Problem(
        "hs015",
        lambda x: 100 * (x[1] - x[0] ** 2) ** 2 + (1 - x[0]) ** 2,
        np.array([-2.0, 1.0]),
        306.5,
        "infeasible-start",
        bounds=[(None, 0.5), (None, None)],
        constraints=[ineq(lambda x: x[0] * x[1] - 1), ineq(lambda x: x[0] + x[1] ** 2)],
        x_opt=np.array([0.5, 2.0]),
    ),
    Problem(
        "hs018",
        lambda x: 0.01 * x[0] ** 2 + x[1] ** 2,
        np.array([2.0, 2.0]),
        5.0,
        "infeasible-start",
        bounds=[(2, 50), (0, 50)],
        constraints=[ineq(lambda x: x[0] * x[1] - 25), ineq(lambda x: x[0] ** 2 + x[1] ** 2 - 25)],
        x_opt=np.array([math.sqrt(250), math.sqrt(2.5)]),
    ),
    Problem(
        "hs021",
        lambda x: 0.01 * x[0] ** 2 + x[1] ** 2 - 100,
        np.array([-1.0, -1.0]),
        -99.96,
        "infeasible-start",
        bounds=[(2, 50), (-50, 50)],
        constraints=[ineq(lambda x: 10 * x[0] - x[1] - 10)],
        x_opt=np.array([2.0, 0.0]),
    ),
    Problem(
        "hs022",
        lambda x: (x[0] - 2) ** 2 + (x[1] - 1) ** 2,
        np.array([2.0, 2.0]),
        1.0,
        "infeasible-start",
        constraints=[ineq(lambda x: 2 - x[0] - x[1]), ineq(lambda x: x[1] - x[0] ** 2)],
        x_opt=np.array([1.0, 1.0]),
    ),
    Problem(
        "hs035",
        lambda x: (
            9
            - 8 * x[0]
            - 6 * x[1]
            - 4 * x[2]
            + 2 * x[0] ** 2
            + 2 * x[1] ** 2
            + x[2] ** 2
            + 2 * x[0] * x[1]
            + 2 * x[0] * x[2]
        ),
        np.full(3, 0.5),
        1 / 9,
        "ineq",
        bounds=[(0, None)] * 3,
        constraints=[ineq(lambda x: 3 - x[0] - x[1] - 2 * x[2])],
        x_opt=np.array([4 / 3, 7 / 9, 4 / 9]),
    ),
    Problem(
        "hs043",
        lambda x: (
            x[0] ** 2 + x[1] ** 2 + 2 * x[2] ** 2 + x[3] ** 2 - 5 * x[0] - 5 * x[1] - 21 * x[2] + 7 * x[3]
        ),
        np.zeros(4),
        -44.0,
        "ineq",
        constraints=[
            ineq(lambda x: 8 - x[0] ** 2 - x[1] ** 2 - x[2] ** 2 - x[3] ** 2 - x[0] + x[1] - x[2] + x[3]),
            ineq(lambda x: 10 - x[0] ** 2 - 2 * x[1] ** 2 - x[2] ** 2 - 2 * x[3] ** 2 + x[0] + x[3]),
            ineq(lambda x: 5 - 2 * x[0] ** 2 - x[1] ** 2 - x[2] ** 2 - 2 * x[0] + x[1] + x[3]),
        ],
        x_opt=np.array([0.0, 1.0, 2.0, -1.0]),
    ),
    Problem(
        "hs071",
        lambda x: x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2],
        np.array([1.0, 5.0, 5.0, 1.0]),
        17.0140173,
        "mixed",
        bounds=[(1, 5)] * 4,
        constraints=[ineq(lambda x: x[0] * x[1] * x[2] * x[3] - 25), eq(lambda x: np.sum(x**2) - 40)],
        x_opt=np.array([1.0, 4.7429994, 3.8211503, 1.3794082]),
    ),
    Problem(
        "hs076",
        lambda x: (
            x[0] ** 2
            + 0.5 * x[1] ** 2
            + x[2] ** 2
            + 0.5 * x[3] ** 2
            - x[0] * x[2]
            + x[2] * x[3]
            - x[0]
            - 3 * x[1]
            + x[2]
            - x[3]
        ),
        np.full(4, 0.5),
        -4.681818181,
        "ineq",
        bounds=[(0, None)] * 4,
        constraints=[
            ineq(lambda x: 5 - x[0] - 2 * x[1] - x[2] - x[3]),
            ineq(lambda x: 4 - 3 * x[0] - x[1] - 2 * x[2] + x[3]),
            ineq(lambda x: x[1] + 4 * x[2] - 1.5),
        ],
        x_opt=np.array([0.2727273, 2.090909, 0.0, 0.5454545]),
    ),
    _hs100(),
]


def get(name: str) -> Problem:
    for p in PROBLEMS:
        if p.name == name:
            return p
    raise KeyError(name)
