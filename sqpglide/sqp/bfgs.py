"""Damped BFGS update of the Lagrangian Hessian (Powell 1978)."""
from __future__ import annotations

import numpy as np

#: the Powell damping threshold of the BFGS updates (``SQPOptions.damping``)
DAMPING = 0.2


def damped_bfgs(B: np.ndarray, s: np.ndarray, y: np.ndarray, threshold: float = 0.2):
    """Return (B_new, theta): the Powell-damped BFGS update, which stays positive definite.

    With sBs = s'Bs, the gradient difference is replaced by
    r = theta y + (1 - theta) B s, theta = 1 if s'y >= threshold s'Bs, else
    theta = (1 - threshold) s'Bs / (s'Bs - s'y); then
    B+ = B - Bs s'B / s'Bs + r r' / s'r.  theta = 1 is the plain BFGS update.
    """
    Bs = B @ s
    r, theta, sBs = powell_damped(s, y, Bs, threshold)
    if r is None:
        return B, theta
    Bn = B - np.outer(Bs, Bs) / sBs + np.outer(r, r) / float(s @ r)
    return 0.5 * (Bn + Bn.T), theta


def powell_damped(s: np.ndarray, y: np.ndarray, Bs: np.ndarray, threshold: float = 0.2):
    """Powell's damped gradient difference (the rule of :func:`damped_bfgs`) for the step s, the
    difference y and B s: (r, theta, s'Bs), with r None where s'Bs or s'r is not a positive finite
    number (no update then)."""
    sBs = float(s @ Bs)
    if not np.isfinite(sBs) or sBs <= 1e-300:
        return None, 1.0, sBs
    sy = float(s @ y)
    theta = 1.0 if sy >= threshold * sBs else (1.0 - threshold) * sBs / (sBs - sy)
    r = theta * y + (1.0 - theta) * Bs
    sr = float(s @ r)
    if not np.isfinite(sr) or sr <= 1e-300:
        return None, theta, sBs
    return r, theta, sBs


def initial_scaling(s: np.ndarray, y: np.ndarray) -> float:
    """y'y / s'y, the scaling of the identity before the first update (Nocedal & Wright 6.20)."""
    sy = float(s @ y)
    return float(y @ y) / sy if sy > 0 else 1.0


class LearnedApproximation:
    """The attributes of the Hessian approximations that learn from steps (the protocol
    ``sqpglide.sqp.hessian.HessianApproximation``): nothing to do at the start point, no
    finite-difference seed to take again, convexified by clipped eigenvalues, continuable with
    ``hessian_init`` (``learns``)."""
    learns = True
    uses_elements = False
    elements = None
    convexified_as = "eigen"
    shift = 0.0
    start_multipliers = False
    augmentation = "gram"

    def begin(self, point) -> None:
        return None

    def reseed(self) -> None:
        raise ValueError(f"options: hessian_reseed is not available for hessian '{self.name}'")
