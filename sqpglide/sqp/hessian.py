"""Quasi-Newton approximations of the Hessian of the Lagrangian, behind one interface.

* :class:`DenseBFGS`: one Powell-damped BFGS matrix over all variables (the default for
  generic problems).
* :class:`BlockBFGS`: a block-diagonal approximation over disjoint variable blocks, each
  block updated with the projections s_b = P_b s, y_b = P_b y of the step and of the
  Lagrangian gradient difference (the partitioned update of blockSQP, Janka et al. 2016,
  for the block-diagonal Hessian of multiple shooting).  ``update="bfgs"`` damps each block
  (Powell), ``update="sr1"`` uses the symmetric rank-one update per block, convexified by
  clipping the block's eigenvalues at a floor before it enters the QP.

Each approximation has ``matrix()`` (what the QP gets), ``update(s, y) -> theta`` (the
smallest damping factor of the update, 1 = undamped), ``reset()`` and ``name``.
"""
from __future__ import annotations

import numpy as np

from .bfgs import damped_bfgs, initial_scaling

HESSIANS = ("bfgs", "block-bfgs", "block-sr1")
#: eigenvalue floor of a convexified SR1 block, relative to the block's largest eigenvalue
SR1_FLOOR = 1e-4
#: SR1 skip rule: update only when |s'(y - Bs)| >= SR1_SKIP ||s|| ||y - Bs||
SR1_SKIP = 1e-8


class DenseBFGS:
    """Powell-damped BFGS over all variables, scaled by y'y/s'y before the first update."""
    name = "bfgs"

    def __init__(self, n: int, damping: float = 0.2):
        self.n, self.damping = n, damping
        self.B = np.eye(n)
        self.scaled = False

    def matrix(self) -> np.ndarray:
        return self.B

    def update(self, s, y) -> float:
        if not self.scaled:
            self.B = np.eye(self.n) * initial_scaling(s, y)
            self.scaled = True
        self.B, theta = damped_bfgs(self.B, s, y, self.damping)
        return theta

    def start_from(self, B0):
        self.B, self.scaled = 0.5 * (B0 + B0.T), True

    def reset(self):
        """Back to a multiple of the identity (the mean eigenvalue), after a failed line search."""
        tr = np.trace(self.B)
        self.B = np.eye(self.n) * (tr / self.n if np.isfinite(tr) else 1.0)


def check_blocks(blocks, n: int) -> list[np.ndarray]:
    """Validate a partition of range(n) into disjoint index blocks."""
    out = [np.asarray(b, dtype=int).ravel() for b in blocks]
    seen = np.zeros(n, dtype=int)
    for i, b in enumerate(out):
        if b.size == 0 or b.min() < 0 or b.max() >= n:
            raise ValueError(f"blocks[{i}]: indices must lie in [0, {n})")
        seen[b] += 1
    if np.any(seen != 1):
        bad = int(np.flatnonzero(seen != 1)[0])
        raise ValueError(f"blocks: variable {bad} is in {seen[bad]} blocks (each must be in exactly one)")
    return out


class BlockBFGS:
    """Block-diagonal quasi-Newton matrix over disjoint ``blocks`` (damped BFGS or SR1 per block)."""

    def __init__(self, n: int, blocks, damping: float = 0.2, update: str = "bfgs"):
        if update not in ("bfgs", "sr1"):
            raise ValueError(f"update: 'bfgs' or 'sr1', got {update!r}")
        self.n, self.damping, self.kind = n, damping, update
        self.name = f"block-{update}"
        self.blocks = check_blocks(blocks, n)
        self.H = [np.eye(b.size) for b in self.blocks]
        self.scaled = [False] * len(self.blocks)

    def matrix(self) -> np.ndarray:
        B = np.zeros((self.n, self.n))
        for b, H in zip(self.blocks, self.H):
            B[np.ix_(b, b)] = self._convex(H) if self.kind == "sr1" else H
        return B

    @staticmethod
    def _convex(H):
        w, V = np.linalg.eigh(0.5 * (H + H.T))
        floor = SR1_FLOOR * max(float(np.max(np.abs(w))), 1e-12)
        return (V * np.maximum(np.abs(w), floor)) @ V.T

    def update(self, s, y) -> float:
        theta_min = 1.0
        for i, b in enumerate(self.blocks):
            sb, yb = s[b], y[b]
            if float(sb @ sb) <= 1e-300:
                continue
            if not self.scaled[i]:
                sy = float(sb @ yb)
                if sy > 0:
                    self.H[i] = np.eye(b.size) * initial_scaling(sb, yb)
                    self.scaled[i] = True
            if self.kind == "bfgs":
                self.H[i], theta = damped_bfgs(self.H[i], sb, yb, self.damping)
                theta_min = min(theta_min, theta)
            else:
                r = yb - self.H[i] @ sb
                den = float(sb @ r)
                if abs(den) >= SR1_SKIP * np.linalg.norm(sb) * np.linalg.norm(r) and abs(den) > 1e-300:
                    self.H[i] = self.H[i] + np.outer(r, r) / den
        return theta_min

    def start_from(self, B0):
        self.H = [0.5 * (B0[np.ix_(b, b)] + B0[np.ix_(b, b)].T) for b in self.blocks]
        self.scaled = [True] * len(self.blocks)

    def reset(self):
        """Every block back to the identity, rescaled by y'y/s'y at its next update (a block
        whose curvature estimates blew up would otherwise keep them)."""
        self.H = [np.eye(b.size) for b in self.blocks]
        self.scaled = [False] * len(self.blocks)


def make_hessian(kind: str, n: int, blocks=None, damping: float = 0.2, init=None):
    """The approximation named ``kind`` (see ``HESSIANS``); block kinds need ``blocks``.

    ``init``: an (n, n) matrix to start from (e.g. the ``hess`` of an earlier result); block
    kinds take its diagonal blocks.
    """
    if kind == "bfgs":
        h = DenseBFGS(n, damping)
    elif kind in ("block-bfgs", "block-sr1"):
        if blocks is None:
            raise ValueError(f"options: hessian '{kind}' needs 'blocks' (a partition of the variables)")
        h = BlockBFGS(n, blocks, damping, update=kind.split("-")[1])
    else:
        raise ValueError(f"options: unknown hessian {kind!r} (choose from {', '.join(HESSIANS)})")
    if init is not None:
        init = np.asarray(init, dtype=float)
        if init.shape != (n, n) or not np.all(np.isfinite(init)):
            raise ValueError(
                f"options: hessian_init must be a finite ({n}, {n}) matrix, got shape {init.shape}"
            )
        h.start_from(init)
    return h
