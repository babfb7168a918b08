"""QP problem and solution dataclasses, and the KKT residuals we check ourselves.

    minimize 1/2 x'Px + q'x  s.t.  Gx <= h,  Ax = b,  lb <= x <= ub

Multipliers follow qpsolvers: z >= 0 for Gx <= h, y free for Ax = b, and
z_box with z_box < 0 where a lower bound is active and > 0 at an upper bound,
so that stationarity reads Px + q + G'z + A'y + z_box = 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp


@dataclass
class QPProblem:
    P: np.ndarray
    q: np.ndarray
    G: np.ndarray | None = None
    h: np.ndarray | None = None
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.q.size

    def residuals(self, x, y=None, z=None, z_box=None) -> dict:
        """Primal, dual (stationarity) and complementarity residuals, absolute and scaled."""
        n = self.n
        y = np.zeros(0) if y is None else np.asarray(y)
        z = np.zeros(0) if z is None else np.asarray(z)
        zb = np.zeros(n) if z_box is None or np.size(z_box) == 0 else np.asarray(z_box)
        Px = self.P @ x
        grad = Px + self.q
        prim, comp, sign = 0.0, 0.0, 0.0
        scale_p = 1.0
        if self.G is not None and self.G.shape[0]:
            Gx = self.G @ x
            slack = self.h - Gx
            prim = max(prim, float(np.max(-slack, initial=0.0)))
            grad = grad + self.G.T @ z
            sign = max(sign, float(np.max(-z, initial=0.0)))
            comp = max(comp, float(np.max(np.abs(np.maximum(z, 0) * np.maximum(slack, 0)), initial=0.0)))
            scale_p = max(scale_p, float(np.max(np.abs(self.h), initial=0.0)))
        if self.A is not None and self.A.shape[0]:
            prim = max(prim, float(np.max(np.abs(self.A @ x - self.b), initial=0.0)))
            grad = grad + self.A.T @ y
            scale_p = max(scale_p, float(np.max(np.abs(self.b), initial=0.0)))
        grad = grad + zb
        if self.lb is not None:
            gap = x - self.lb
            prim = max(prim, float(np.max(-gap[np.isfinite(gap)], initial=0.0)))
            fin = np.isfinite(gap)
            comp = max(
                comp,
                float(np.max(np.abs(np.maximum(-zb, 0) * np.where(fin, np.maximum(gap, 0), 0)), initial=0.0)),
            )
            sign = max(sign, float(np.max(np.where(fin, 0, np.maximum(-zb, 0)), initial=0.0)))
        if self.ub is not None:
            gap = self.ub - x
            fin = np.isfinite(gap)
            prim = max(prim, float(np.max(-gap[fin], initial=0.0)))
            comp = max(
                comp,
                float(np.max(np.abs(np.maximum(zb, 0) * np.where(fin, np.maximum(gap, 0), 0)), initial=0.0)),
            )
            sign = max(sign, float(np.max(np.where(fin, 0, np.maximum(zb, 0)), initial=0.0)))
        if self.lb is None:
            sign = max(sign, float(np.max(np.maximum(-zb, 0), initial=0.0)))
        if self.ub is None:
            sign = max(sign, float(np.max(np.maximum(zb, 0), initial=0.0)))
        dual = float(np.max(np.abs(grad), initial=0.0))
        scale_d = max(1.0, float(np.max(np.abs(self.q), initial=0.0)), float(np.max(np.abs(Px), initial=0.0)))
        return {"primal": prim, "dual": dual, "complementarity": comp, "dual_sign": sign,
                "primal_scaled": prim / scale_p, "dual_scaled": dual / scale_d,
                "complementarity_scaled": comp / (scale_p * scale_d), "dual_sign_scaled": sign / scale_d}


#: scaled residual a QP answer must meet before the SQP uses it
CHECK_TOL = 1e-7


def check(problem: QPProblem, sol, tol: float = CHECK_TOL) -> tuple[bool, dict]:
    """Our own KKT check of a backend answer (primal feasibility, stationarity, signs)."""
    if sol is None or sol.x is None or not np.all(np.isfinite(sol.x)):
        return False, {}
    n = problem.n
    mi = 0 if problem.G is None else problem.G.shape[0]
    me = 0 if problem.A is None else problem.A.shape[0]
    y = sol.y if sol.y is not None and np.size(sol.y) == me else np.zeros(me)
    z = sol.z if sol.z is not None and np.size(sol.z) == mi else np.zeros(mi)
    zb = sol.z_box if sol.z_box is not None and np.size(sol.z_box) == n else np.zeros(n)
    if (me and (sol.y is None or np.size(sol.y) != me)) or (mi and (sol.z is None or np.size(sol.z) != mi)):
        return False, {}
    r = problem.residuals(sol.x, y, z, zb)
    ok = (r["primal_scaled"] <= tol and r["dual_scaled"] <= tol and r["dual_sign_scaled"] <= tol
          and r["complementarity_scaled"] <= tol)
    return ok, r



@dataclass
class QPSolution:
    """What a backend returned, with our own residual check."""
    x: np.ndarray | None
    y: np.ndarray
    z: np.ndarray
    z_box: np.ndarray
    found: bool                   # backend claimed success
    ok: bool                      # our residual check passed
    backend: str
    residuals: dict
    iterations: int | None
    time: float                   # seconds, all attempts
    attempts: list = field(default_factory=list)   # (backend, settings label, found, ok)
    #: on a working set of the rows (:mod:`sqpglide.qp.working_set`): its ``rows`` and ``rounds``
    working_set: dict | None = None

    @property
    def extras(self) -> dict:
        """The backend-specific extras of qpsolvers' Solution: here the iteration count."""
        return {"iterations": self.iterations}

    @property
    def status(self) -> str:
        if self.ok:
            return "solved" if all(a["ok"] for a in self.attempts) else "solved_after_retry"
        if any(str(a.get("error") or "").startswith("budget") for a in self.attempts):
            return "budget"             # the attempts' time budget ran out (qp.solve.QP_BUDGET)
        return "failed_check" if self.found else "not_solved"


#: margin (relative to the row's size over the box) by which a row must hold to be redundant
REDUNDANT_MARGIN = 1e-6


def rows_redundant_in_box(G, h, lb, ub, margin: float = REDUNDANT_MARGIN) -> np.ndarray:
    """Rows of G x <= h that every x of the box lb <= x <= ub satisfies, with a margin: the
    largest value of G_i x over the box, sum_j max(G_ij lb_j, G_ij ub_j), is at most
    h_i - margin (1 + |h_i| + sum_j |G_ij| max(|lb_j|, |ub_j|)).  A QP's answer does not change
    when they are left out (their multipliers are zero); the margin covers a backend's answer
    outside the box by its tolerance.  Rows over an unbounded part of the box are never
    redundant.  (bool array, one entry per row)"""
    G = sp.csr_matrix(G)
    h = np.asarray(h, dtype=float)
    lb, ub = np.asarray(lb, dtype=float), np.asarray(ub, dtype=float)
    if G.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    size = abs(G) @ np.maximum(np.abs(lb), np.abs(ub))
    with np.errstate(invalid="ignore"):      # an explicit zero times an infinite bound: nan, kept
        top = G.maximum(0) @ ub + G.minimum(0) @ lb
        return top <= h - margin * (1.0 + np.abs(h) + size)
