"""Quasi-Newton approximations of the Hessian of the Lagrangian, behind one interface.

* :class:`DenseBFGS`: one Powell-damped BFGS matrix over all variables (the default for
  generic problems).
* :class:`BlockBFGS`: a block-diagonal approximation over disjoint variable blocks, each
  block updated with the projections s_b = P_b s, y_b = P_b y of the step and of the
  Lagrangian gradient difference (the partitioned update of blockSQP, Janka et al. 2016,
  for the block-diagonal Hessian of multiple shooting).  ``update="bfgs"`` damps each block
  (Powell), ``update="sr1"`` uses the symmetric rank-one update per block, convexified by
  clipping the block's eigenvalues at a floor before it enters the QP.

* :class:`PartitionedQN`: the partitioned quasi-Newton update of Griewank and Toint (1982)
  for a partially separable Lagrangian L = sum_e L_e(P_e x) whose element functions may share
  variables (the CVP intervals share the nodal controls their PCHIP interpolants reach).  Each
  element keeps its own small matrix H_e, updated with s_e = P_e s and the difference of the
  element's own Lagrangian gradient, y_e = grad L_e(x+) - grad L_e(x) at the same
  multipliers; the QP gets B = sum_e P_e' H_e P_e.  ``update="bfgs"`` damps each element
  (Powell; B stays positive definite), ``update="sr1"`` keeps the SR1 elements as they are
  and clips each element's eigenvalues at a floor before the sum (the convexification that
  keeps the QP convex, per block as in blockSQP; B keeps the element sparsity).  It needs
  the elements at every accepted point: the ``elements`` option of ``minimize``, a callable
  x -> list of :class:`Element`.  A step across pieces of a piecewise-smooth element
  (``Element.piece`` differs) does not update it.

* :class:`ExactHessian` (``"exact"``): the user's Hessian of the Lagrangian (``minimize``'s
  ``hess``, dense or scipy.sparse) at every accepted point.  Its QP is first the KKT system over
  the working set with the inertia corrected there (``convexify`` "inertia", its default;
  :func:`sqpglide.sqp.subproblem.working_set_hessian`); ``matrix()`` is shifted by the smallest
  delta I that makes it positive definite (Waechter and Biegler's inertia correction, by
  Cholesky or LDL' attempts), for the QPs that need a convex matrix.

* :class:`sqpglide.sqp.lbfgs.LimitedMemoryBFGS` (``"lbfgs"``): the BFGS matrix of the last
  ``memory`` pairs in product form, its QP lifted so that it stays sparse (:mod:`.lbfgs`).

* :class:`FiniteDifferenceHessian` (``"fd"``, for studies): the Hessian of the Lagrangian at
  every accepted point, by forward differences of the elements' Lagrangian gradients (of the
  whole gradient when the NLP names no elements).  Variables that share no element are
  perturbed together (a greedy colouring of the element graph, as in Curtis, Powell and Reid
  1974), so a CVP Hessian costs about a dozen Jacobians rather than one per variable; its
  eigenvalues are clipped at a floor before it enters the QP (``convexify`` "eigen", its
  default), or, with ``convexify`` "inertia", the QP is first the working set's KKT system, as
  for the exact Hessian.  From exact first derivatives (the CVP's ``sensitivities="exact"``) the
  differences are accurate, and with "inertia" the SQP is a Newton method near a solution.

Every approximation implements one protocol, :class:`HessianApproximation`: ``matrix()`` (positive
semidefinite: the clipped eigenvalues where an update is indefinite), ``raw()`` (the approximation
itself, which the SQP convexifies along the active constraints when it can), ``begin(point)`` at
the start point, ``update(step) -> theta`` after every accepted step (the smallest damping factor
of the update, 1 = undamped), ``reseed()`` where the SQP crawls, ``reset()`` after a failed line
search, and the attributes ``name``, ``indefinite`` (``raw()`` may be indefinite),
``convexified_as`` and ``shift`` (how ``matrix()`` makes it convex), ``learns`` (it accumulates
curvature that another solve can continue from with ``hessian_init``) and ``uses_elements`` (it
needs the NLP's elements at every point). :func:`make_hessian` builds each one whole from the
SQP's options; a kind that cannot honour an option raises a ``ValueError`` naming it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np
import scipy.sparse as sp

from ..qp.ldl import positive_definite_sparse
from .bfgs import DAMPING, LearnedApproximation, damped_bfgs, initial_scaling
from .lbfgs import LimitedMemoryBFGS

#: every kind of approximation, with the structure of the NLP it needs (the ``blocks`` or
#: ``elements`` option of :func:`sqpglide.minimize`)
HESSIAN_NEEDS = {"bfgs": (), "block-bfgs": ("blocks",), "block-sr1": ("blocks",),
                 "partitioned-bfgs": ("elements",), "partitioned-sr1": ("elements",), "fd": ("elements",),
                 "exact": ("hess",), "lbfgs": ()}
HESSIANS = tuple(HESSIAN_NEEDS)
#: the inertia correction of the exact Hessian (Waechter & Biegler 2006, Algorithm IC): the
#: first shift tried, the factors up (the first time / after) and down, the smallest and the
#: largest shift
DELTA_FIRST, DELTA_UP_FIRST, DELTA_UP, DELTA_DOWN = 1e-4, 100.0, 8.0, 1.0 / 3.0
DELTA_MIN, DELTA_MAX = 1e-20, 1e20
#: eigenvalue floor of a convexified SR1 block, relative to the block's largest eigenvalue
SR1_FLOOR = 1e-4
#: SR1 skip rule: update only when |s'(y - Bs)| >= SR1_SKIP ||s|| ||y - Bs||
SR1_SKIP = 1e-8
#: SR1 skips steps shorter than this (inf-norm): the gradient difference of finite-difference
#: gradients is rounding noise of about 1e-9 there, and r r'/(s'r) would blow the matrix up
SR1_MIN_STEP = 1e-7


@dataclass
class CurvaturePoint:
    """A point of the SQP as an approximation sees it: x, the NLP's elements there (None when
    the approximation uses none) and the QP multipliers (y_eq of the equalities, z_in >= 0 of
    the inequalities, in the solver's internal signs: grad L = g + J_E'y - J_I'z)."""
    x: np.ndarray
    elements: list | None = None
    y_eq: np.ndarray | None = None
    z_in: np.ndarray | None = None


@dataclass
class CurvatureStep:
    """An accepted step x -> x+: ``s`` = x+ - x, ``y`` = grad L(x+) - grad L(x) at the same
    multipliers, ``old`` and ``new`` the two points (their elements for partitioned updates)."""
    s: np.ndarray
    y: np.ndarray
    old: CurvaturePoint | None = None
    new: CurvaturePoint | None = None


class HessianApproximation(Protocol):
    """What the SQP asks of an approximation of the Hessian of the Lagrangian (module docstring)."""
    name: str
    indefinite: bool
    learns: bool
    uses_elements: bool
    elements: Callable | None       # x -> list of Element, for those that use elements
    convexified_as: str             # how matrix() made an indefinite raw() convex: "eigen" or "shift"
    shift: float                    # the shift delta of matrix() = raw() + delta I (0 for the others)
    start_multipliers: bool         # begin() takes least-squares multipliers (not zeros)
    augmentation: str               # B + rho A'A over the active rows ("gram"), or also their projector

    def matrix(self) -> np.ndarray: ...

    def raw(self) -> np.ndarray: ...

    def begin(self, point: CurvaturePoint) -> None: ...

    def update(self, step: CurvatureStep) -> float: ...

    def reseed(self) -> None: ...

    def reset(self) -> None: ...


class DenseBFGS(LearnedApproximation):
    """Powell-damped BFGS over all variables, scaled by y'y/s'y before the first update."""
    name = "bfgs"
    indefinite = False

    def __init__(self, n: int, damping: float = DAMPING):
        self.n, self.damping = n, damping
        self.B = np.eye(n)
        self.scaled = False

    def matrix(self) -> np.ndarray:
        return self.B

    def raw(self) -> np.ndarray:
        return self.matrix()

    def update(self, step: CurvatureStep) -> float:
        s, y = step.s, step.y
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


def update_block(H, scaled: bool, s, y, kind: str, damping: float):
    """One block's (or element's) update: (H+, scaled+, theta).  Before its first update with
    s'y > 0 the block is rescaled to y'y/s'y I; then damped BFGS (Powell) or SR1 with the skip
    rule |s'r| >= SR1_SKIP ||s|| ||r||, r = y - Hs (and no SR1 update from a step below
    SR1_MIN_STEP).  An update that would leave the block non-finite (a gradient difference
    of overflowing size, at a point where the flight blew up) is skipped."""
    with np.errstate(invalid="ignore", over="ignore"):      # a non-finite block is skipped below
        H_new, scaled_new, theta = _updated_block(H, scaled, s, y, kind, damping)
    if not np.all(np.isfinite(H_new)):
        return H, scaled, 1.0
    return H_new, scaled_new, theta


def _updated_block(H, scaled: bool, s, y, kind: str, damping: float):
    if not scaled and float(s @ y) > 0:
        H, scaled = np.eye(s.size) * initial_scaling(s, y), True
    if kind == "bfgs":
        H, theta = damped_bfgs(H, s, y, damping)
        return H, scaled, theta
    if float(np.max(np.abs(s), initial=0.0)) < SR1_MIN_STEP:
        return H, scaled, 1.0
    r = y - H @ s
    den = float(s @ r)
    if abs(den) >= SR1_SKIP * np.linalg.norm(s) * np.linalg.norm(r) and abs(den) > 1e-300:
        H = H + np.outer(r, r) / den
    return H, scaled, 1.0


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


class BlockBFGS(LearnedApproximation):
    """Block-diagonal quasi-Newton matrix over disjoint ``blocks`` (damped BFGS or SR1 per block)."""

    def __init__(self, n: int, blocks, damping: float = DAMPING, update: str = "bfgs"):
        if update not in ("bfgs", "sr1"):
            raise ValueError(f"update: 'bfgs' or 'sr1', got {update!r}")
        self.n, self.damping, self.kind = n, damping, update
        self.name = f"block-{update}"
        self.indefinite = update == "sr1"       # raw() may be indefinite
        self.blocks = check_blocks(blocks, n)
        self.H = [np.eye(b.size) for b in self.blocks]
        self.scaled = [False] * len(self.blocks)

    def matrix(self) -> np.ndarray:
        B = np.zeros((self.n, self.n))
        for b, H in zip(self.blocks, self.H):
            B[np.ix_(b, b)] = self._convex(H) if self.kind == "sr1" else H
        return B

    def raw(self) -> np.ndarray:
        """The blocks as updated (SR1 blocks may be indefinite)."""
        B = np.zeros((self.n, self.n))
        for b, H in zip(self.blocks, self.H):
            B[np.ix_(b, b)] = 0.5 * (H + H.T)
        return B

    @staticmethod
    def _convex(H):
        return convexified(H)

    def update(self, step: CurvatureStep) -> float:
        s, y = step.s, step.y
        theta_min = 1.0
        for i, b in enumerate(self.blocks):
            sb, yb = s[b], y[b]
            if float(sb @ sb) <= 1e-300:
                continue
            self.H[i], self.scaled[i], theta = update_block(self.H[i], self.scaled[i], sb, yb, self.kind,
                                                            self.damping)
            theta_min = min(theta_min, theta)
        return theta_min

    def start_from(self, B0):
        self.H = [0.5 * (B0[np.ix_(b, b)] + B0[np.ix_(b, b)].T) for b in self.blocks]
        self.scaled = [True] * len(self.blocks)

    def reset(self):
        """Every block back to the identity, rescaled by y'y/s'y at its next update (a block
        whose curvature estimates blew up would otherwise keep them)."""
        self.H = [np.eye(b.size) for b in self.blocks]
        self.scaled = [False] * len(self.blocks)


@dataclass
class Element:
    """One element function of a partially separable NLP, with its share of the derivatives.

    ``variables`` (k,): the indices of x it depends on; ``grad`` (k,): its share of grad f;
    ``eq_rows``/``ineq_rows``: the rows of the stacked c_E / c_I (the order of ``minimize``'s
    constraints) it contributes to, and ``jac_eq``/``jac_ineq`` (rows, k): its share of their
    Jacobians.  Shares of different elements add up to the NLP's derivatives (linear parts,
    which carry no curvature, may be left out).  ``piece`` names the smooth piece of a piecewise
    smooth element at this point (any comparable value): a partitioned update does not learn
    from a step across pieces (the gradient jumps there; the curvature on either side is
    kept).
    """
    variables: np.ndarray
    grad: np.ndarray
    eq_rows: np.ndarray
    jac_eq: np.ndarray
    ineq_rows: np.ndarray
    jac_ineq: np.ndarray
    piece: object = None     # the smooth piece it was evaluated on (None: smooth everywhere)

    def lagrangian_gradient(self, y_eq, z_in) -> np.ndarray:
        """Its share of grad f + J_E'y - J_I'z (the SQP's QP multipliers y, z)."""
        out = np.array(self.grad, dtype=float)
        if self.eq_rows.size:
            out = out + self.jac_eq.T @ y_eq[self.eq_rows]
        if self.ineq_rows.size:
            out = out - self.jac_ineq.T @ z_in[self.ineq_rows]
        return out


def convexified(H, floor_rel: float = SR1_FLOOR):
    """H with its eigenvalues replaced by max(|w|, floor_rel max|w|) (symmetric part)."""
    w, V = np.linalg.eigh(0.5 * (H + H.T))
    floor = floor_rel * max(float(np.max(np.abs(w), initial=0.0)), 1e-12)
    return (V * np.maximum(np.abs(w), floor)) @ V.T


class PartitionedQN(LearnedApproximation):
    """Partitioned quasi-Newton matrix over overlapping elements (module docstring).

    ``seeder`` (a :class:`FiniteDifferenceHessian` over the same elements; the ``hessian_seed``
    option): the element matrices are set to finite-difference element Hessians at the first
    accepted point instead of the first update (``seed_first``), and again after
    :meth:`reseed`."""
    uses_elements = True

    def __init__(self, n: int, damping: float = DAMPING, update: str = "sr1", seeder=None,
                 seed_first: bool = True, elements: Callable | None = None):
        if update not in ("bfgs", "sr1"):
            raise ValueError(f"update: 'bfgs' or 'sr1', got {update!r}")
        self.n, self.damping, self.kind = n, damping, update
        self.name = f"partitioned-{update}"
        self.indefinite = update == "sr1"
        self.variables: list[np.ndarray] | None = None
        self.H: list[np.ndarray] = []
        self.scaled: list[bool] = []
        self.seeder = seeder
        self.seed_pending = seeder is not None and seed_first
        self.elements = elements

    def _layout(self, elements):
        """Fix the element variables at the first update (they must stay the same)."""
        vs = [np.asarray(e.variables, dtype=int) for e in elements]
        if self.variables is None:
            for i, v in enumerate(vs):
                if v.size == 0 or v.min() < 0 or v.max() >= self.n:
                    raise ValueError(f"elements[{i}]: variables must lie in [0, {self.n})")
            self.variables = vs
            self.H = [np.eye(v.size) for v in vs]
            self.scaled = [False] * len(vs)
        elif len(vs) != len(self.variables) or any(
                a.size != b.size or np.any(a != b) for a, b in zip(vs, self.variables)):
            raise ValueError("elements: the element variables changed between iterations")

    def matrix(self) -> np.ndarray:
        return self._sum(convexified if self.kind == "sr1" else (lambda H: H))

    def raw(self) -> np.ndarray:
        """The sum of the element matrices as updated (SR1 elements may be indefinite)."""
        return self._sum(lambda H: 0.5 * (H + H.T))

    def _sum(self, element_matrix) -> np.ndarray:
        B = np.zeros((self.n, self.n))
        if self.variables is None:
            return np.eye(self.n)
        for v, H in zip(self.variables, self.H):
            B[np.ix_(v, v)] += element_matrix(H)
        covered = np.zeros(self.n, dtype=bool)
        for v in self.variables:
            covered[v] = True
        B[~covered, ~covered] = 1.0          # variables no element depends on: linear
        return B

    def seed(self, elements, H) -> None:
        """Set the element matrices (e.g. finite-difference Hessians) in place of the updates so far."""
        self._layout(elements)
        # BFGS needs positive definite elements to stay so; SR1 elements are clipped in matrix();
        # a non-finite finite-difference element (a perturbed flight that blew up) keeps its matrix
        self.H = [(convexified(h) if self.kind == "bfgs" else np.array(h, dtype=float))
                  if np.all(np.isfinite(h)) else old for h, old in zip(H, self.H)]
        self.scaled = [True] * len(self.H)

    def reseed(self) -> None:
        """Take the finite-difference element Hessians again at the next accepted point."""
        if self.seeder is None:
            raise ValueError("options: hessian_reseed needs hessian_seed 'fd'")
        self.seed_pending = True

    def update(self, step: CurvatureStep) -> float:
        """The seed when one is pending, else every element updated with its own step and
        Lagrangian gradient difference (:meth:`update_elements`)."""
        new = step.new
        if self.seed_pending:
            self.seed(new.elements, self.seeder.element_hessians(new.x, new.elements, new.y_eq, new.z_in))
            self.seed_pending = False
            return 1.0
        return self.update_elements(step.s, step.old.elements, new.elements, new.y_eq, new.z_in)

    def update_elements(self, s, old, new, y_eq, z_in) -> float:
        """Update every element with its own step and Lagrangian gradient difference."""
        self._layout(old)
        theta_min = 1.0
        for i, (v, eo, en) in enumerate(zip(self.variables, old, new)):
            if en.piece != eo.piece:        # the gradient jumps across a kink: no curvature
                continue
            se = s[v]
            if not np.any(se):
                continue
            ye = en.lagrangian_gradient(y_eq, z_in) - eo.lagrangian_gradient(y_eq, z_in)
            self.H[i], self.scaled[i], theta = update_block(self.H[i], self.scaled[i], se, ye, self.kind,
                                                            self.damping)
            theta_min = min(theta_min, theta)
        return theta_min

    def start_from(self, B0):
        """Continue from another partitioned approximation's elements (the only start a sum of
        element matrices can take: a matrix does not split back into elements)."""
        self.variables = None if B0.variables is None else [v.copy() for v in B0.variables]
        self.H = [H.copy() for H in B0.H]
        self.scaled = list(B0.scaled)

    def reset(self):
        if self.variables is not None:
            self.H = [np.eye(v.size) for v in self.variables]
            self.scaled = [False] * len(self.variables)


#: forward-difference step of the "fd" Hessian (relative to max(1, |x_i|))
FD_HESSIAN_STEP = 1e-4


def colouring(variables, n: int) -> list[np.ndarray]:
    """Groups of variables no two of which share an element (greedy, in index order)."""
    members = [[] for _ in range(n)]
    for e, v in enumerate(variables):
        for i in v:
            members[i].append(e)
    colour = np.full(n, -1)
    used_in = [set() for _ in variables]          # colours present in each element
    for i in range(n):
        if not members[i]:
            continue
        taken = set().union(*(used_in[e] for e in members[i]))
        c = 0
        while c in taken:
            c += 1
        colour[i] = c
        for e in members[i]:
            used_in[e].add(c)
    return [np.flatnonzero(colour == c) for c in range(int(colour.max()) + 1)] if colour.max() >= 0 else []


class FiniteDifferenceHessian:
    """The Hessian of the Lagrangian by coloured forward differences of element gradients.

    ``elements``: x -> list of :class:`Element` (for the SQP, the NLP's elements, or the whole
    NLP as one element).  It learns nothing from steps (each point's Hessian is computed
    afresh), so it takes no ``hessian_init`` and no seed."""
    name = "fd"
    indefinite = True
    learns = False
    uses_elements = True
    convexified_as = "eigen"
    shift = 0.0
    start_multipliers = False
    augmentation = "gram"

    def __init__(self, n: int, elements, lb=None, ub=None, step: float = FD_HESSIAN_STEP):
        self.n, self.elements, self.step = n, elements, step
        self.lb = np.full(n, -np.inf) if lb is None else np.asarray(lb, dtype=float)
        self.ub = np.full(n, np.inf) if ub is None else np.asarray(ub, dtype=float)
        self.B = np.eye(n)
        self.B_raw = self.B
        self.groups = None
        self.evaluations = 0           # element evaluations (Jacobians) spent on Hessians
        self.nonfinite = 0             # points whose differences were not finite (B kept)

    def matrix(self) -> np.ndarray:
        return self.B

    def begin(self, point: CurvaturePoint) -> None:
        """The Hessian at the start point, with zero multipliers."""
        self.compute(point.x, point.elements, point.y_eq, point.z_in)

    def update(self, step: CurvatureStep) -> float:
        """The Hessian at the new point (nothing is learned from the step itself)."""
        new = step.new
        self.compute(new.x, new.elements, new.y_eq, new.z_in)
        return 1.0

    def reseed(self) -> None:
        raise ValueError("options: hessian_reseed is not available for hessian 'fd'")

    def element_hessians(self, x, base, y_eq, z_in) -> list[np.ndarray]:
        """The elements' Lagrangian Hessians at x (symmetrized), from ``base`` (the elements at
        x) and one element evaluation per colour."""
        variables = [np.asarray(e.variables, dtype=int) for e in base]
        if self.groups is None:
            self.groups = colouring(variables, self.n)
        g0 = [e.lagrangian_gradient(y_eq, z_in) for e in base]
        H = [np.zeros((v.size, v.size)) for v in variables]
        where = [{int(i): k for k, i in enumerate(v)} for v in variables]
        for group in self.groups:
            h = self.step * np.maximum(1.0, np.abs(x[group]))
            h = np.where(x[group] + h > self.ub[group], -h, h)      # stay inside the bounds
            xp = x.copy()
            xp[group] += h
            pert = self.elements(xp)
            self.evaluations += 1
            step_of = dict(zip(group.tolist(), h))
            for e, (v, el) in enumerate(zip(variables, pert)):
                hit = [i for i in where[e] if i in step_of]
                if not hit:
                    continue
                i = hit[0]                                # the colouring leaves at most one
                H[e][:, where[e][i]] = (el.lagrangian_gradient(y_eq, z_in) - g0[e]) / step_of[i]
        return [0.5 * (He + He.T) for He in H]

    def compute(self, x, base, y_eq, z_in) -> np.ndarray:
        """B at x from the elements ``base`` at x and the multipliers (y_eq, z_in); where a
        difference is not finite (a perturbed point the functions fail at), the last matrix."""
        variables = [np.asarray(e.variables, dtype=int) for e in base]
        H = self.element_hessians(x, base, y_eq, z_in)
        if not all(np.all(np.isfinite(He)) for He in H):
            self.nonfinite += 1
            return self.B
        B = np.zeros((self.n, self.n))
        for v, He in zip(variables, H):
            B[np.ix_(v, v)] += He
        covered = np.zeros(self.n, dtype=bool)
        for v in variables:
            covered[v] = True
        B[~covered, ~covered] = 1.0
        self.B_raw = 0.5 * (B + B.T)
        self.B = convexified(B)
        return self.B

    def raw(self) -> np.ndarray:
        """The finite-difference Hessian itself (it may be indefinite)."""
        return self.B_raw

    def reset(self):
        """A multiple of the identity until the next point (after a failed line search)."""
        tr = np.trace(self.B)
        self.B = self.B_raw = np.eye(self.n) * (tr / self.n if np.isfinite(tr) and tr > 0 else 1.0)


def positive_definite(H) -> bool:
    """H admits a Cholesky factorization (dense) or an LDL' factorization with positive pivots
    (scipy.sparse): it is numerically positive definite."""
    if sp.issparse(H):
        return positive_definite_sparse(H)
    try:
        np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        return False
    return True


def identity_like(H):
    """The identity of H's size, sparse where H is."""
    return sp.identity(H.shape[0], format="csc") if sp.issparse(H) else np.eye(H.shape[0])


def inertia_shift(H, last: float, test: Callable | None = None) -> float:
    """The shift delta >= 0 with H + delta I positive definite (``test``, by default
    :func:`positive_definite`), by factorization attempts (Waechter & Biegler 2006,
    Algorithm IC): 0 when H is; else from DELTA_FIRST (or a third of the ``last`` shift), times
    DELTA_UP_FIRST (the first time) or DELTA_UP until one factors."""
    test = test or positive_definite
    if test(H):
        return 0.0
    eye = identity_like(H)
    delta = DELTA_FIRST if last == 0.0 else max(DELTA_MIN, DELTA_DOWN * last)
    up = DELTA_UP_FIRST if last == 0.0 else DELTA_UP
    while delta < DELTA_MAX and not test(H + delta * eye):
        delta *= up
    return float(min(delta, DELTA_MAX))


class ExactHessian:
    """The Hessian of the Lagrangian from the user's ``hess(x, l_eq, l_ineq, *args)`` at every
    accepted point: the Hessian of f - l_eq' c_eq - l_ineq' c_ineq, in :func:`sqpglide.minimize`'s
    multiplier convention (l_ineq >= 0), dense or scipy.sparse.  ``raw()`` is that Hessian;
    ``matrix()`` adds the smallest shift delta I that makes it positive definite
    (:func:`inertia_shift`, ``shift``), the QP's matrix where the Hessian reduced to the active
    constraints is indefinite too (:func:`sqpglide.sqp.subproblem.qp_hessian`)."""
    name = "exact"
    indefinite = True
    learns = False
    uses_elements = False
    elements = None
    convexified_as = "shift"
    start_multipliers = True
    augmentation = "projector"

    def __init__(self, n: int, hess: Callable):
        self.n, self.hess = n, hess
        self.H = self.B_raw = np.eye(n)
        self.B = None                # matrix(), made when first asked for
        self.shift = 0.0
        self.damped = 0.0           # the regularization a failed line search added (reset)
        self.evaluations = 0

    def begin(self, point: CurvaturePoint) -> None:
        """The Hessian at the start point, with its least-squares multipliers."""
        self.compute(point.x, point.y_eq, point.z_in)

    def update(self, step: CurvatureStep) -> float:
        """The Hessian at the new point with its multipliers (nothing is learned from the step);
        the regularization of an earlier failed line search decays by DELTA_DOWN."""
        self.damped = self.damped * DELTA_DOWN if self.damped > DELTA_MIN else 0.0
        self.compute(step.new.x, step.new.y_eq, step.new.z_in)
        return 1.0

    def compute(self, x, y_eq, z_in) -> None:
        """B at x for the SQP's multipliers (y_eq, z_in in its internal signs: l_eq = -y_eq,
        l_ineq = z_in); a scipy.sparse Hessian stays sparse (CSC)."""
        l_eq = -np.asarray(y_eq, dtype=float) if y_eq is not None else np.zeros(0)
        l_ineq = np.asarray(z_in, dtype=float) if z_in is not None else np.zeros(0)
        H = self.hess(x, l_eq, l_ineq)
        H = sp.csc_matrix(H, dtype=float) if sp.issparse(H) else np.asarray(H, dtype=float)
        self.evaluations += 1
        self.H = (0.5 * (H + H.T)).tocsc() if sp.issparse(H) else 0.5 * (H + H.T)
        self.regularized()

    def regularized(self) -> None:
        """raw() = H + damped I; matrix() (made when first asked for) adds the inertia
        correction's shift."""
        self.B_raw = self.H + self.damped * identity_like(self.H) if self.damped else self.H
        self.B = None

    def matrix(self):
        """raw() + shift I with the smallest shift of :func:`inertia_shift` that makes it positive
        definite."""
        if self.B is None:
            self.shift = inertia_shift(self.B_raw, self.shift)
            self.B = self.B_raw + self.shift * identity_like(self.B_raw) if self.shift else self.B_raw
        return self.B

    def raw(self):
        """The exact Hessian itself (it may be indefinite)."""
        return self.B_raw

    def reseed(self) -> None:
        raise ValueError("options: hessian_reseed is not available for hessian 'exact'")

    def reset(self) -> None:
        """After a failed line search: the matrix regularized by a growing multiple of I (the
        Hessian's largest diagonal entry, at least 1, then DELTA_UP times the last), a shorter,
        steeper step in the next QP (Levenberg-Marquardt's remedy); it decays again over the
        accepted steps."""
        scale = max(1.0, float(np.max(np.abs(self.H.diagonal()), initial=0.0)))
        self.damped = scale if self.damped == 0.0 else DELTA_UP * self.damped
        self.regularized()


#: why a kind takes no ``hessian_init``
NO_INIT = {"exact": "computes its matrix at every point", "fd": "computes its matrix at every point",
           "lbfgs": "starts from a scaled identity"}


def _unlearned(kind: str, n: int, init, hess, memory, damping, elements, lb, ub):
    """The kinds that take no ``hessian_init``: ``exact`` (needs ``hess``), ``lbfgs``, ``fd``."""
    if init is not None:
        raise ValueError(f"options: hessian '{kind}' {NO_INIT[kind]} and takes no hessian_init")
    if kind == "exact":
        if not callable(hess):
            raise ValueError("options: hessian 'exact' needs minimize's hess (the Lagrangian's Hessian)")
        return ExactHessian(n, hess)
    if kind == "lbfgs":
        return LimitedMemoryBFGS(n, memory, damping)
    return FiniteDifferenceHessian(n, elements, lb, ub)


def _start_matrix(init, n: int) -> np.ndarray:
    """``hessian_init`` as a finite (n, n) matrix (an earlier approximation gives its matrix)."""
    if isinstance(init, (DenseBFGS, BlockBFGS, PartitionedQN, FiniteDifferenceHessian)):
        init = init.matrix()
    init = np.asarray(init, dtype=float)
    if init.shape != (n, n) or not np.all(np.isfinite(init)):
        raise ValueError(f"options: hessian_init must be a finite ({n}, {n}) matrix, got shape {init.shape}")
    return init


def _partitioned(kind: str, n: int, damping: float, init, seeder, elements):
    """A partitioned approximation, continued from an earlier one's elements (``init``)."""
    if init is not None and not isinstance(init, PartitionedQN):
        raise ValueError(f"options: hessian '{kind}' continues only from an earlier partitioned "
                         "approximation (a result's quasi_newton), not from a matrix, as hessian_init")
    h = PartitionedQN(n, damping, update=kind.split("-")[1], seeder=seeder,
                      seed_first=init is None or init.variables is None, elements=elements)
    if init is not None:
        h.start_from(init)
    return h


def continuation(qn) -> dict:
    """The options that continue another solve from the approximation ``qn`` (a result's
    ``quasi_newton``): none for one that learns nothing from steps; ``hessian_init`` for the
    others, and for one that uses no elements also its own kind without seeds (the dense BFGS
    that a crawling partitioned approximation gave way to, ``hessian_switch``, goes on as one)."""
    if qn is None or not qn.learns:
        return {}
    if qn.uses_elements:
        return {"hessian_init": qn}
    return {"hessian_init": qn, "hessian": qn.name, "hessian_seed": None, "hessian_reseed": None,
            "hessian_switch": None}


def make_hessian(kind: str, n: int, *, blocks=None, damping: float = DAMPING, init=None,
                 elements: Callable | None = None, lb=None, ub=None, seed: str | None = None,
                 whole: Callable | None = None, hess: Callable | None = None, memory: int | None = None):
    """The approximation named ``kind`` (see ``HESSIANS``), built whole.

    ``blocks``: the partition of a block kind (required there, refused elsewhere);
    ``elements``: x -> list of :class:`Element` (required by the partitioned kinds; the ``fd``
    kind takes ``whole``, the NLP as one element, when no elements are given); ``lb, ub``: the
    variable bounds the finite differences stay inside; ``seed``: ``"fd"`` seeds a partitioned
    approximation with finite-difference element Hessians.  ``init``: an (n, n) matrix to start
    from (e.g. the ``hess`` of an earlier result; block kinds take its diagonal blocks), or an
    earlier result's ``quasi_newton`` (a partitioned approximation continues from its elements;
    the dense and block kinds take its matrix).  An option the kind cannot honour raises a
    ``ValueError`` naming it.  ``memory``: the pairs of the limited-memory kind ``lbfgs``.
    """
    if kind not in HESSIANS:
        raise ValueError(f"options: unknown hessian {kind!r} (choose from {', '.join(HESSIANS)})")
    block_kind, partitioned = kind.startswith("block-"), kind.startswith("partitioned-")
    if block_kind and blocks is None:
        raise ValueError(f"options: hessian '{kind}' needs 'blocks' (a partition of the variables)")
    if blocks is not None and not block_kind:
        raise ValueError(f"options: blocks are for the block hessians, not for hessian '{kind}'")
    if kind == "fd" and elements is None:
        elements = whole
    if "elements" in HESSIAN_NEEDS[kind] and not callable(elements):
        raise ValueError(f"options: hessian '{kind}' needs 'elements' (x -> list of Element)")
    if seed is not None and (seed != "fd" or not partitioned):
        raise ValueError("options: hessian_seed 'fd' is for the partitioned hessians")
    if kind in ("exact", "lbfgs", "fd"):
        return _unlearned(kind, n, init, hess, memory, damping, elements, lb, ub)
    if partitioned:
        seeder = FiniteDifferenceHessian(n, elements, lb, ub) if seed == "fd" else None
        return _partitioned(kind, n, damping, init, seeder, elements)
    h = DenseBFGS(n, damping) if kind == "bfgs" else BlockBFGS(n, blocks, damping, update=kind.split("-")[1])
    if init is not None:
        h.start_from(_start_matrix(init, n))
    return h
