"""What the two SCPs of the collocation share (:func:`.scp_sparse.scp_sparse`, :func:`.scp.scp`):
the L1 merit and the violation of an evaluation, the variable bounds as arrays, the multiplier
conversion between the SCPs' own signs and :func:`sqpglide.minimize`'s, the history row, the
trust-region rule with its thresholds named, and the filter of the sparse SCP (:class:`Filter`,
:func:`filter_verdict`).

An evaluation ``e`` is a transcription's ``evaluate(z)``: ``f`` (scaled objective), ``ceq``
(= 0 feasible) and ``cin`` (>= 0 feasible).  The SCPs' own multipliers (nu, lam) are those of
the Lagrangian f + nu'c_eq - lam'c_ineq, lam >= 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: a step is accepted when the merit decreases by more than this share of the predicted decrease
ACCEPT_RATIO = 0.1
#: a step whose inf-norm is at least this share of the trust radius was cut by it
AT_RADIUS = 0.99
#: the trust radius at which the SCP gives up (Status.NO_STEP)
MIN_RADIUS = 1e-12
#: the model ratio a reduced trust radius aims at after a rejected step, and the bounds of the
#: reduction (fractions of the rejected step)
RADIUS_TARGET_RATIO = 0.75
RADIUS_SHRINK = (0.01, 0.25)
#: factor on the penalty when an infeasible point is stationary for the L1 merit
PENALTY_RAISE = 10.0
#: a multiplier this close to the penalty (as a share of it) means the penalty is too small
PENALTY_REACHED = 0.99


def merit(e: dict, rho: float) -> float:
    """The L1 merit f + rho (|c_eq|_1 + |min(0, c_ineq)|_1) of an evaluation."""
    return e["f"] + rho * l1_violation(e)


def violation(e: dict) -> float:
    """The largest constraint violation of an evaluation (inf-norm)."""
    return max(float(np.max(np.abs(e["ceq"]), initial=0.0)), float(np.max(-e["cin"], initial=0.0)))


def bound_arrays(tr) -> tuple[np.ndarray, np.ndarray]:
    """The transcription's variable bounds as (lb, ub) arrays, None as -inf/+inf."""
    bnds = tr.bounds()
    lb = np.array([-np.inf if b[0] is None else b[0] for b in bnds])
    ub = np.array([np.inf if b[1] is None else b[1] for b in bnds])
    return lb, ub


def documented(nu, lam) -> dict:
    """The multipliers in the convention of :func:`sqpglide.minimize` (grad f = J_eq' l_eq +
    J_ineq' l_ineq, l_ineq >= 0) from the SCP's own (nu, lam) of f + nu' c_eq - lam' c_ineq."""
    return {"eq": -np.asarray(nu, dtype=float), "ineq": np.asarray(lam, dtype=float)}


def internal(mult: dict) -> tuple:
    """(nu, lam) of the SCP from multipliers in the documented convention."""
    return -np.asarray(mult["eq"], dtype=float), np.asarray(mult["ineq"], dtype=float)


def iteration_row(it, f, cv, pred, ratio, accepted, trust, step, qp_time, qp_status, **extra) -> dict:
    """One SCP iteration of the history (both SCPs), with extra fields (KKT, ``soc``, ``step_at``:
    the variable with the largest step component; on the last row of a converged run ``stop``:
    the stop test that held)."""
    return {"iter": it, "f": f, "cv": cv, "pred": pred, "ratio": ratio, "accepted": accepted, "trust": trust,
            "step": step, "qp_time": qp_time, "qp_status": qp_status, **extra}


def at_radius(step: float, radius: float) -> bool:
    """A step of inf-norm ``step`` that the trust radius cut (within 1 %)."""
    return step >= AT_RADIUS * radius


def rejected_radius(step: float, ratio: float) -> float:
    """The trust radius after a step of inf-norm ``step`` was rejected with model ratio ``ratio``.

    The ratio is extrapolated linearly in the radius, ratio(r) = 1 - (1 - ratio) r / step (the
    model's error grows one order faster in the step than the decrease it predicts: on collocation
    meshes a linearly predicted decrease of the objective against the quadratic violation of
    curved constraints), and the radius is where that line reaches ``RADIUS_TARGET_RATIO``,
    between 1 % and 25 % of the step.  A ratio near the acceptance threshold gives the plain
    quarter; a ratio of -40 a hundredth in one rejection instead of four quarterings (each one a
    subproblem and a correction).
    """
    lo, hi = RADIUS_SHRINK
    if not np.isfinite(ratio):
        return hi * step
    return step * float(np.clip((1.0 - RADIUS_TARGET_RATIO) / (1.0 - ratio), lo, hi))


@dataclass
class TrustRegion:
    """The box trust radius of an SCP and its rule: after an accepted step with model ratio above
    ``grow_ratio`` that the radius cut (``at_share`` of it), the radius doubles up to ``maximum``;
    below ``shrink_ratio`` it halves; after a rejected step it becomes :func:`rejected_radius`
    (``extrapolate``) or half of itself."""
    radius: float
    maximum: float
    grow_ratio: float
    shrink_ratio: float
    at_share: float = AT_RADIUS
    extrapolate: bool = True

    def update(self, accepted: bool, ratio: float, step: float) -> None:
        if accepted:
            if ratio > self.grow_ratio and step >= self.at_share * self.radius:
                self.radius = min(2.0 * self.radius, self.maximum)
            elif ratio < self.shrink_ratio:
                self.radius *= 0.5
        else:
            self.radius = rejected_radius(step, ratio) if self.extrapolate else 0.5 * self.radius

    @property
    def collapsed(self) -> bool:
        return self.radius < MIN_RADIUS

    def after_step(self, accepted: bool, ratio: float, step: float) -> bool:
        """:meth:`update`, then whether the radius collapsed (the SCP ends with Status.NO_STEP)."""
        self.update(accepted, ratio, step)
        return self.collapsed


#: the filter's envelope: a trial point is acceptable to an entry (theta_j, f_j) when its
#: violation is below (1 - FILTER_GAMMA_THETA) theta_j or its objective below
#: f_j - FILTER_GAMMA_F theta_j (the constants of Waechter & Biegler 2006, Sec. 2.3)
FILTER_GAMMA_THETA, FILTER_GAMMA_F = 1e-5, 1e-8
#: no trial point is acceptable above THETA_MAX_FACTOR max(1, theta_0)
THETA_MAX_FACTOR = 1e4
#: the switching condition: a step is of f-type when its predicted objective decrease dq
#: satisfies dq^SWITCH_F > theta^SWITCH_THETA (Waechter & Biegler's s_phi, s_theta with delta = 1)
SWITCH_F, SWITCH_THETA = 2.3, 1.1
#: an f-type step is accepted when the objective decreases by this share of dq (Armijo)
F_ARMIJO = 1e-4


def l1_violation(e: dict) -> float:
    """theta = |c_eq|_1 + |min(0, c_ineq)|_1 of an evaluation (the filter's violation)."""
    return float(np.sum(np.abs(e["ceq"])) + np.sum(np.maximum(-e["cin"], 0.0)))


def improves(trial: tuple[float, float], on: tuple[float, float]) -> bool:
    """The trial point (theta, f) improves on the pair ``on`` = (theta_j, f_j) by the filter's
    envelope: theta <= (1 - FILTER_GAMMA_THETA) theta_j or f <= f_j - FILTER_GAMMA_F theta_j."""
    (theta, f), (tj, fj) = trial, on
    return theta <= (1.0 - FILTER_GAMMA_THETA) * tj or f <= fj - FILTER_GAMMA_F * tj


class Filter:
    """The filter of the SCP and of the interior point (Fletcher & Leyffer 2002; Waechter & Biegler
    2006, Sec. 2.3): a list of (theta, f) pairs, none dominating another; a trial point must be
    finite, stay below theta_max = THETA_MAX_FACTOR max(1, theta_0), and improve on every entry
    (and on ``current`` when given) in violation or in objective (:func:`improves`)."""

    def __init__(self, theta0: float):
        self.entries: list[tuple[float, float]] = []
        self.theta_max = THETA_MAX_FACTOR * max(1.0, float(theta0))

    def acceptable(self, theta: float, f: float, current: tuple[float, float] | None = None) -> bool:
        if not (np.isfinite(theta) and np.isfinite(f)) or not theta <= self.theta_max:
            return False
        pairs = self.entries if current is None else (*self.entries, current)
        return all(improves((theta, f), pair) for pair in pairs)

    def add(self, theta: float, f: float) -> None:
        """Add (theta, f), removing the entries it dominates."""
        self.entries = [(t, g) for t, g in self.entries if t < theta or g < f] + [(theta, f)]

    def reset(self) -> None:
        """No entries (theta_max kept): the interior point's filter for a new barrier parameter."""
        self.entries = []


@dataclass(frozen=True)
class FilterVerdict:
    """A trial point judged by the filter: ``accepted``, the model ratio (objective decrease over
    its prediction for an f-type step, violation decrease over its prediction for a theta-type
    one), ``f_type`` (the switching condition held) and ``augment`` (an accepted theta-type step
    adds the current point to the filter)."""
    accepted: bool
    ratio: float
    f_type: bool

    @property
    def augment(self) -> bool:
        return self.accepted and not self.f_type


def filter_verdict(filt: Filter, current: tuple[float, float], trial: tuple[float, float], dq: float,
                   dtheta: float) -> FilterVerdict:
    """The filter's verdict on a trial point ``(theta, f)`` from ``current`` = (theta_k, f_k),
    with the model's predicted objective decrease ``dq`` = -(g'd + d'Hd/2) and violation
    decrease ``dtheta`` (theta_k - theta of the linearization at d).  An f-type step (the
    switching condition: the model promises an objective decrease that dominates the
    violation, ``dq^SWITCH_F > theta_k^SWITCH_THETA``) must also decrease f by F_ARMIJO of dq;
    a theta-type step needs only the filter (Waechter & Biegler 2006, with a trust region for the
    line search as in Fletcher, Leyffer & Toint 2002)."""
    theta0, f0 = current
    theta, f = trial
    ok = filt.acceptable(theta, f, current)
    f_type = dq > 0.0 and dq ** SWITCH_F > theta0 ** SWITCH_THETA
    if f_type:
        ratio = (f0 - f) / dq
        return FilterVerdict(bool(ok and ratio >= F_ARMIJO), float(ratio), True)
    if dtheta > 0.0:
        ratio = (theta0 - theta) / dtheta
    else:
        ratio = 1.0 if ok else -np.inf
    return FilterVerdict(bool(ok), float(ratio), False)
