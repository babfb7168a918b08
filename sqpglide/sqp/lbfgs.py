"""A limited-memory BFGS approximation whose QP stays sparse: the product form lifted into the QP.

Every BFGS matrix is B = J J' with J updated as J+ = (I + r s') J (Dennis & Schnabel 1983,
Sec. 9.2; Brodlie, Gourlay & Greenstadt 1973), where for the pair (s, y), y's > 0,

    alpha = sqrt(y's / s'Bs),   r = alpha (y - alpha B s) / (y's),

and det(I + r s') = alpha > 0, so B stays positive definite.  From J_0 = sqrt(sigma) I and the
last m pairs (s_i, r_i), i = 1..m (oldest first),

    J' d = sqrt(sigma) (I + s_1 r_1') ... (I + s_m r_m') d = sqrt(sigma) (d + S tau),
    tau_i = r_i' d + sum_{j > i} (r_i' s_j) tau_j,

so 1/2 d'B d = 1/2 sigma ||d + S tau||^2 with tau fixed by m linear equations.  The QP takes
(d, tau) as its variables: the Hessian sigma [I S]'[I S] (n + 2nm + m^2 nonzeros) and the rows
[-R', I - U] (tau) = 0 with U strictly upper triangular, U_ij = r_i's_j.  It stays sparse for
any n: the dense BFGS matrix of n = 3200 variables has ten million entries, this one
n (2m + 1) + m^2.  The elastic QP lifts the same way over its variables and slacks.  The pairs
are rebuilt from sigma I at every update (O(m^2 n)), so the matrix is
exactly the BFGS matrix of the last m (Powell-damped) pairs from the scaled identity; sigma =
y'y / s'y of the newest pair (Nocedal & Wright, Eq. 7.20).

The trade-off against the dense BFGS: the same curvature from the last m steps only (more
iterations where the problem's curvature needs more than m pairs to learn), for QPs of size
n + m instead of a dense n x n matrix.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..qp import QPProblem
from .bfgs import DAMPING, LearnedApproximation, powell_damped

#: pairs kept (``SQPOptions.memory``)
MEMORY = 10


@dataclass
class ProductForm:
    """B = sigma (I + R S')(I + S R')... in factors: J' d = sqrt(sigma)(d + S tau(d)).  ``S`` and
    ``R`` are (n, k), oldest pair first."""
    sigma: float
    S: np.ndarray
    R: np.ndarray
    #: numpy defers ``v @ B`` to :meth:`__rmatmul__`
    __array_ufunc__ = None

    @property
    def shape(self) -> tuple[int, int]:
        n = self.S.shape[0]
        return n, n

    @property
    def k(self) -> int:
        return self.S.shape[1]

    def jt(self, d: np.ndarray) -> np.ndarray:
        """J'd / sqrt(sigma) = (I + s_1 r_1') ... (I + s_k r_k') d."""
        w = np.array(d, dtype=float)
        for i in range(self.k - 1, -1, -1):
            w = w + self.S[:, i] * float(self.R[:, i] @ w)
        return w

    def j(self, u: np.ndarray) -> np.ndarray:
        """J u / sqrt(sigma) = (I + r_k s_k') ... (I + r_1 s_1') u."""
        w = np.array(u, dtype=float)
        for i in range(self.k):
            w = w + self.R[:, i] * float(self.S[:, i] @ w)
        return w

    def __matmul__(self, v: np.ndarray) -> np.ndarray:
        """B v."""
        return self.sigma * self.j(self.jt(v))

    def __rmatmul__(self, v: np.ndarray) -> np.ndarray:
        """v'B (B is symmetric)."""
        return self @ v

    def toarray(self) -> np.ndarray:
        """B as a dense matrix (for small n and for inspection)."""
        n = self.shape[0]
        return np.column_stack([self @ e for e in np.eye(n)])


def lifted_problem(B: ProductForm, problem: QPProblem) -> QPProblem:
    """The QP ``problem`` with the Hessian B on its first n variables (B's size) added to its
    own P (the rest of its variables' block, zero on the first n), over (variables, tau): the
    same rows on the variables, the k rows of tau after its equality rows, tau free.  Its
    answer's first entries are the original variables, its first equality multipliers those of
    the original rows."""
    n, k, N = B.shape[0], B.k, problem.n
    IS = sp.hstack([sp.identity(n, format="csc"), sp.csc_matrix((n, N - n)), sp.csc_matrix(B.S)],
                   format="csc")
    P = sp.block_diag([sp.csc_matrix(problem.P), sp.csc_matrix((k, k))], format="csc")
    P = P + B.sigma * (IS.T @ IS)
    U = np.triu(B.R.T @ B.S, 1)
    tau_rows = sp.hstack([sp.csc_matrix(-B.R.T), sp.csc_matrix((k, N - n)), sp.csc_matrix(np.eye(k) - U)],
                         format="csc")
    pad = lambda M: sp.hstack([sp.csc_matrix(M), sp.csc_matrix((M.shape[0], k))], format="csc")
    A = sp.vstack([pad(problem.A), tau_rows], format="csc") if problem.A is not None else tau_rows
    b = np.concatenate([problem.b if problem.A is not None else np.zeros(0), np.zeros(k)])
    G = pad(problem.G) if problem.G is not None else None
    lb = None if problem.lb is None else np.concatenate([problem.lb, np.full(k, -np.inf)])
    ub = None if problem.ub is None else np.concatenate([problem.ub, np.full(k, np.inf)])
    return QPProblem(P=P.tocsc(), q=np.concatenate([problem.q, np.zeros(k)]), G=G, h=problem.h, A=A, b=b,
                     lb=lb, ub=ub)


def pairs_to_factors(sigma: float, pairs: list) -> ProductForm:
    """The product form of the BFGS matrix from sigma I through the (s, y) pairs (oldest first),
    each y's > 0."""
    n = pairs[0][0].size if pairs else 0
    B = ProductForm(sigma, np.zeros((n, 0)), np.zeros((n, 0)))
    for s, y in pairs:
        Bs = B @ s
        sBs, ys = float(s @ Bs), float(y @ s)
        alpha = np.sqrt(ys / sBs)
        r = alpha * (y - alpha * Bs) / ys
        B = ProductForm(sigma, np.column_stack([B.S, s]), np.column_stack([B.R, r]))
    return B


class LimitedMemoryBFGS(LearnedApproximation):
    """``hessian="lbfgs"``: the Powell-damped BFGS matrix of the last ``memory`` pairs from
    sigma I, in product form (:class:`ProductForm`); its QPs are lifted (:func:`lifted_problem`).
    It takes no ``hessian_init`` (``learns`` False)."""
    name = "lbfgs"
    indefinite = False
    learns = False

    def __init__(self, n: int, memory: int = MEMORY, damping: float = DAMPING):
        self.n, self.memory, self.damping = n, memory, damping
        self.pairs: list = []
        self.sigma = 1.0
        self.B = ProductForm(1.0, np.zeros((n, 0)), np.zeros((n, 0)))

    def update(self, step) -> float:
        """Damp y against the current matrix (Powell), keep the pair, rebuild from the newest
        pairs; returns the damping factor."""
        s, y = np.asarray(step.s, dtype=float), np.asarray(step.y, dtype=float)
        if not np.isfinite(float(s @ y)):
            return 1.0
        r, theta, _ = powell_damped(s, y, self.B @ s, self.damping)
        if r is None:
            return theta
        self.pairs = (self.pairs + [(s.copy(), r)])[-self.memory:]
        s_new, r_new = self.pairs[-1]
        self.sigma = float(r_new @ r_new) / float(s_new @ r_new)
        self.B = pairs_to_factors(self.sigma, self.pairs)
        return theta

    def matrix(self) -> ProductForm:
        return self.B

    def raw(self) -> ProductForm:
        return self.B

    def reset(self) -> None:
        """After a failed line search: the pairs forgotten, sigma I kept."""
        self.pairs = []
        self.B = ProductForm(self.sigma, np.zeros((self.n, 0)), np.zeros((self.n, 0)))


__all__ = ["MEMORY", "ProductForm", "LimitedMemoryBFGS", "lifted_problem", "pairs_to_factors"]
