"""Control interpolation on nodal values: PCHIP (4.52)-(4.57), linear, constant; the CVP's
controls (``KINDS``, the first the default: PCHIP).

Pure, batched functions: nodal values ``U`` have shape (B, N) (or (N,)) over
shared node times ``t_nodes`` (N,).  Evaluation clamps ``t`` to the node range.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ocp.hermite import hermite_basis

KINDS = ("pchip", "pchip_smooth", "linear", "constant")


def pchip_slopes(t_nodes: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Nodal derivatives D_j of the shape-preserving PCHIP (Fritsch-Carlson).

    Interior: weighted harmonic mean of the neighbouring secants, zero at local
    extrema; ends: the three-point shape-preserving formula (as MATLAB's
    ``pchip`` and scipy's ``PchipInterpolator``).  These are the D_j of (4.52).
    """
    t = np.asarray(t_nodes, dtype=float)
    U = np.atleast_2d(np.asarray(U, dtype=float))
    h = np.diff(t)
    delta = np.diff(U, axis=1) / h
    D = np.zeros_like(U)
    n = t.size
    if n == 2:
        D[:, 0] = D[:, 1] = delta[:, 0]
        return D
    w1 = 2.0 * h[1:] + h[:-1]
    w2 = h[1:] + 2.0 * h[:-1]
    dl, dr = delta[:, :-1], delta[:, 1:]
    same = (dl * dr) > 0.0
    # a secant near zero (or below the smallest normal) sends w/d to inf: the harmonic mean is 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        hm = (w1 + w2) / (w1 / dl + w2 / dr)
    D[:, 1:-1] = np.where(same, hm, 0.0)

    def end(h0, h1, d0, d1):
        d = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
        d = np.where(np.sign(d) != np.sign(d0), 0.0, d)
        return np.where((np.sign(d0) != np.sign(d1)) & (np.abs(d) > 3.0 * np.abs(d0)), 3.0 * d0, d)

    D[:, 0] = end(h[0], h[1], delta[:, 0], delta[:, 1])
    D[:, -1] = end(h[-1], h[-2], delta[:, -1], delta[:, -2])
    return D


#: end-slope branches of PCHIP: the three-point value, zero, three times the end secant
END_THREE_POINT, END_ZERO, END_CLIPPED = 0, 1, 2
#: rows of :func:`branch_rows` per end slope (after the N-1 secant rows)
ROWS_PER_END = 2


@dataclass(frozen=True)
class PchipBranch:
    """Which formula each PCHIP slope uses: a *piece* of the nodal-value space.

    ``sigma[i]`` (+1 or -1) is the sign taken for the secant between nodes i and i+1 (a zero
    secant belongs to both signs), 0 for a secant held at zero (u_i = u_i+1, a face where
    several pieces meet); an interior slope is the harmonic mean where the two neighbouring
    signs agree and are not 0, and zero otherwise (4.53).  ``ends`` holds the branch of
    the first and last slope (``END_THREE_POINT``, ``END_ZERO``, ``END_CLIPPED``).  On its
    piece (:func:`branch_rows`) the branch formula equals PCHIP and is smooth in the nodal
    values; it extends smoothly beyond it.
    """
    sigma: tuple
    ends: tuple

    def with_secant(self, i: int, sign: int) -> "PchipBranch":
        """The same branch with secant ``i`` taken as ``sign`` (+1, -1, or 0: held at zero)."""
        sig = list(self.sigma)
        sig[i] = int(sign)
        ends = list(self.ends)
        for k, j in enumerate((0, len(sig) - 1) if ends else ()):
            if j == i and sign == 0:
                ends[k] = END_ZERO
            elif j == i and self.sigma[i] == 0:
                ends[k] = END_THREE_POINT
        return PchipBranch(tuple(sig), tuple(ends))

    def flipped(self, row: int) -> "PchipBranch":
        """The neighbouring piece across constraint ``row`` of :func:`branch_rows`."""
        n_sec = len(self.sigma)
        if row < n_sec:
            return self.with_secant(row, -self.sigma[row])
        e, r = divmod(row - n_sec, ROWS_PER_END)
        ends = list(self.ends)
        if ends[e] == END_THREE_POINT:
            ends[e] = END_ZERO if r == 0 else END_CLIPPED
        else:
            ends[e] = END_THREE_POINT
        return PchipBranch(self.sigma, tuple(ends))


def _end_three_point(h0, h1, d0, d1):
    return ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)


def pchip_branch(t_nodes, u) -> PchipBranch:
    """The branch PCHIP itself takes at the nodal values ``u`` (N,)."""
    t = np.asarray(t_nodes, dtype=float)
    u = np.asarray(u, dtype=float)
    h = np.diff(t)
    delta = np.diff(u) / h
    sigma = tuple(1 if d >= 0 else -1 for d in delta)
    ends = []
    if t.size >= 3:
        for h0, h1, d0, d1 in ((h[0], h[1], delta[0], delta[1]), (h[-1], h[-2], delta[-1], delta[-2])):
            d = _end_three_point(h0, h1, d0, d1)
            if np.sign(d) != np.sign(d0):
                ends.append(END_ZERO)
            elif np.sign(d0) != np.sign(d1) and abs(d) > 3.0 * abs(d0):
                ends.append(END_CLIPPED)
            else:
                ends.append(END_THREE_POINT)
    b = PchipBranch(sigma, tuple(ends))
    # a zero end secant belongs to both signs: take the one whose piece holds u
    n_sec = len(sigma)
    for k, i in enumerate((0, n_sec - 1) if t.size >= 3 else ()):
        end_rows = slice(n_sec + ROWS_PER_END * k, n_sec + ROWS_PER_END * (k + 1))
        if delta[i] == 0.0 and np.any(branch_rows(t, b)[end_rows] @ u < 0.0):
            b = b.flipped(i)
    return b


def _real_or_complex(U) -> np.ndarray:
    """U as a 2-D float array, or complex if it is complex (complex-step derivatives)."""
    U = np.atleast_2d(np.asarray(U))
    return U.astype(complex if np.iscomplexobj(U) else float)


def pchip_slopes_branch(t_nodes, U, branch: PchipBranch) -> np.ndarray:
    """The slopes D_j of (4.52) with the formulas fixed by ``branch`` (smooth in U; complex U
    for a complex-step derivative, the formula choices by the real part)."""
    t = np.asarray(t_nodes, dtype=float)
    U = _real_or_complex(U)
    h = np.diff(t)
    delta = np.diff(U, axis=1) / h
    D = np.zeros_like(U)
    if t.size == 2:
        D[:, 0] = D[:, 1] = delta[:, 0]
        return D
    sig = np.asarray(branch.sigma)
    w1 = 2.0 * h[1:] + h[:-1]
    w2 = h[1:] + 2.0 * h[:-1]
    dl, dr = delta[:, :-1], delta[:, 1:]
    # the harmonic mean in product form, (w1 + w2) dl dr / (w1 dr + w2 dl), smooth across the
    # piece's faces; beyond its corner dl = dr = 0 (denominator of the wrong sign) it is zero
    den = (w1 * dr + w2 * dl) * sig[1:]
    ok = den.real > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        hm = np.where(ok, (w1 + w2) * dl * dr * sig[1:] / np.where(ok, den, 1.0), 0.0)
    D[:, 1:-1] = np.where((sig[:-1] == sig[1:]) & (sig[1:] != 0), hm, 0.0)
    for k, (col, h0, h1, d0, d1) in enumerate(((0, h[0], h[1], delta[:, 0], delta[:, 1]),
                                               (-1, h[-1], h[-2], delta[:, -1], delta[:, -2]))):
        b = branch.ends[k]
        D[:, col] = (_end_three_point(h0, h1, d0, d1) if b == END_THREE_POINT
                     else 0.0 if b == END_ZERO else 3.0 * d0)
    return D


def branch_rows(t_nodes, branch: PchipBranch) -> np.ndarray:
    """Rows G of the piece {G u >= 0} of ``branch`` (linear in the nodal values u).

    First N-1 rows: sigma_i (u_i+1 - u_i) >= 0 (for sigma_i = 0: u_i+1 - u_i >= 0, and a last
    block of rows u_i - u_i+1 >= 0 holds it at zero).  Then two rows per end (first, last): for the
    three-point branch, sigma_0 d >= 0 and (where the end secants differ in sign)
    sigma_0 (3 d_0 - d) >= 0; for the zero branch, -sigma_0 d >= 0 (and 0 >= 0); for the
    clipped branch, sigma_0 (d - 3 d_0) >= 0 (and 0 >= 0).  d is the three-point value.
    """
    t = np.asarray(t_nodes, dtype=float)
    N = t.size
    h = np.diff(t)
    rows = []
    held = []
    for i, s in enumerate(branch.sigma):
        r = np.zeros(N)
        r[i], r[i + 1] = (-s, s) if s != 0 else (-1.0, 1.0)
        rows.append(r)
        if s == 0:
            held.append(-r)
    if N >= 3:
        for k, (i0, i1, i2, h0, h1) in enumerate(
            ((0, 1, 2, h[0], h[1]), (N - 1, N - 2, N - 3, h[-1], h[-2]))
        ):
            s0 = branch.sigma[0] if k == 0 else -branch.sigma[-1]    # sign of the secant away from the end
            s1 = branch.sigma[1] if k == 0 else -branch.sigma[-2]
            d0 = np.zeros(N); d0[i0], d0[i1] = -1.0 / h0, 1.0 / h0
            d1 = np.zeros(N); d1[i1], d1[i2] = -1.0 / h1, 1.0 / h1
            d = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
            b = branch.ends[k]
            if s0 == 0:
                rows += [np.zeros(N), np.zeros(N)]
            elif b == END_THREE_POINT:
                rows += [s0 * d, s0 * (3.0 * d0 - d) if s0 != s1 else np.zeros(N)]
            elif b == END_ZERO:
                rows += [-s0 * d, np.zeros(N)]
            else:
                rows += [s0 * (d - 3.0 * d0), np.zeros(N)]
    return np.array(rows + held)


def min_node_step(U: np.ndarray) -> np.ndarray:
    """Smallest |U_j+1 - U_j| over the nodes, per batch row: the distance of the nodal values
    from a kink of PCHIP.  Where a secant of (4.53) is zero the slopes at both its ends switch
    branch (harmonic mean / zero), so the interpolant is only piecewise smooth in the nodal
    values there, and an optimizer that stops with a step near zero sits on such a kink."""
    U = np.atleast_2d(np.asarray(U, dtype=float))
    return np.min(np.abs(np.diff(U, axis=1)), axis=1)


def smooth_pchip_slopes(t_nodes: np.ndarray, U: np.ndarray, eps: float) -> np.ndarray:
    """PCHIP slopes made smooth in the nodal values (for gradient-based optimization).

    Exact PCHIP switches its slope to zero where neighbouring secants change
    sign, so the control is only a piecewise-smooth function of the nodal
    values and an SQP can stall on the switch.  Here the harmonic mean
    (w1 + w2) dl dr / (w1 dr + w2 dl) is written with regularized sign tests,
    s+ = (s + sqrt(s^2 + eps^4))/2 for s = dl dr, |x| ~ sqrt(x^2 + eps^2); the
    end slopes are the end secants.  Where both secants are well above ``eps``
    it equals PCHIP's interior slope; where they are well below, it tends to
    their average (the centred-secant Hermite slope, linear in the data), so
    the overshoot past the nodal values there is of the size of the secants
    times the interval.  ``eps`` is in units of control per time.
    """
    t = np.asarray(t_nodes, dtype=float)
    U = _real_or_complex(U)
    h = np.diff(t)
    delta = np.diff(U, axis=1) / h
    D = np.empty_like(U)
    D[:, 0] = delta[:, 0]
    D[:, -1] = delta[:, -1]
    if t.size > 2:
        w1 = 2.0 * h[1:] + h[:-1]
        w2 = h[1:] + 2.0 * h[:-1]
        dl, dr = delta[:, :-1], delta[:, 1:]
        s = dl * dr
        s_plus = 0.5 * (s + np.sqrt(s * s + eps ** 4))
        absl, absr = np.sqrt(dl * dl + eps * eps), np.sqrt(dr * dr + eps * eps)
        ssum = dl + dr
        sgn = ssum / np.sqrt(ssum * ssum + eps * eps)
        D[:, 1:-1] = (w1 + w2) * s_plus * sgn / (w1 * absr + w2 * absl)
    return D


def interpolate(t_nodes, U, t, kind: str = KINDS[0], eps: float | None = None,
                branch: PchipBranch | None = None) -> np.ndarray:
    """Evaluate the control through nodal values ``U`` at times ``t``.

    ``kind="pchip"`` is Eq. (4.52): u = b0 u_j + b1 u_j+1 + nabla (bt0 D_j + bt1 D_j+1)
    with nabla = t_j+1 - t_j (4.53).  It stays inside [min U, max U] on every
    interval, so nodal values inside a box give a control inside the box.
    ``kind="pchip_smooth"`` uses :func:`smooth_pchip_slopes` with ``eps``
    (default 0.3 max|U| / mean interval, as the CVP transcription uses).  Returns shape
    (B, len(t)) for 2-D ``U`` and (len(t),) for 1-D ``U``.  ``branch`` (PCHIP only) fixes the
    slope formulas (:class:`PchipBranch`): on its piece the result equals PCHIP.
    """
    t_nodes = np.asarray(t_nodes, dtype=float)
    U_in = np.asarray(U, dtype=float)
    U2 = np.atleast_2d(U_in)
    t = np.clip(np.asarray(t, dtype=float), t_nodes[0], t_nodes[-1])
    if kind not in KINDS:
        raise ValueError(f"kind: unknown interpolation '{kind}' (choose from {', '.join(KINDS)})")
    j = np.clip(np.searchsorted(t_nodes, t, side="right") - 1, 0, t_nodes.size - 2)
    if kind == "constant":
        jj = np.where(t >= t_nodes[-1], t_nodes.size - 1, j)
        out = U2[:, jj]
    else:
        nab = t_nodes[j + 1] - t_nodes[j]
        lam = (t - t_nodes[j]) / nab
        if kind == "linear":
            out = U2[:, j] * (1.0 - lam) + U2[:, j + 1] * lam
        else:
            D = nodal_slopes(t_nodes, U2, kind, eps, branch)
            b0, b1, bt0, bt1 = hermite_basis(lam)
            out = b0 * U2[:, j] + b1 * U2[:, j + 1] + nab * (bt0 * D[:, j] + bt1 * D[:, j + 1])
    return out[0] if U_in.ndim == 1 else out


def _smooth_eps(t_nodes, U) -> float:
    """The default smoothing of "pchip_smooth": 0.3 max|U| over a mean interval."""
    t_nodes = np.asarray(t_nodes, dtype=float)
    mean_interval = (t_nodes[-1] - t_nodes[0]) / (t_nodes.size - 1)
    return 0.3 * max(float(np.max(np.abs(np.real(U)))), 1e-12) / mean_interval


def nodal_slopes(t_nodes, U, kind: str = KINDS[0], eps: float | None = None,
                 branch: PchipBranch | None = None):
    """The slopes D (B, N) that :func:`interpolate` uses for nodal values ``U`` (B, N): PCHIP's
    (4.53) (with ``branch``: its formulas fixed), the smoothed ones, or None for "linear" and
    "constant" (no slope term)."""
    if kind == "pchip":
        return pchip_slopes(t_nodes, U) if branch is None else pchip_slopes_branch(t_nodes, U, branch)
    if kind == "pchip_smooth":
        return smooth_pchip_slopes(t_nodes, U, _smooth_eps(t_nodes, U) if eps is None else eps)
    return None


#: imaginary step of the complex-step derivative of the slopes (exact to rounding for any tiny step)
COMPLEX_STEP = 1e-30


def slope_jacobian(t_nodes, u, kind: str = KINDS[0], eps: float | None = None,
                   branch: PchipBranch | None = None) -> np.ndarray:
    """dD/du (N, N) of the slopes of :func:`nodal_slopes` at nodal values ``u`` (N,), by the
    complex step: exact to rounding, however close ``u`` is to a kink of PCHIP (4.53), where
    the harmonic mean's curvature grows like one over the secants and forward differences of
    it lose every digit.  PCHIP without ``branch`` takes the formulas it uses at ``u``
    (:func:`pchip_branch`): the derivative on the piece that holds u.  Zero for "linear" and
    "constant"."""
    u = np.asarray(u, dtype=float)
    N = u.size
    if kind in ("linear", "constant"):
        return np.zeros((N, N))
    if kind == "pchip" and branch is None:
        branch = pchip_branch(t_nodes, u)
    if kind == "pchip_smooth" and eps is None:
        eps = _smooth_eps(t_nodes, u)
    D = nodal_slopes(t_nodes, u[None, :] + 1j * COMPLEX_STEP * np.eye(N), kind, eps, branch)
    return D.imag.T / COMPLEX_STEP


def interpolation_matrices(t_nodes, t, kind: str = KINDS[0]):
    """Matrices (Wu, Wd), each (len(t), N), with u(t) = Wu @ u_nodes + Wd @ D for the nodal
    slopes D of :func:`nodal_slopes`: the Hermite form (4.52) of :func:`interpolate` with the
    basis (4.54)-(4.57) evaluated once (Wd is zero for "linear" and "constant").  The slopes
    are what makes PCHIP nonlinear in the nodal values; given them, u is linear."""
    if kind not in KINDS:
        raise ValueError(f"kind: unknown interpolation '{kind}' (choose from {', '.join(KINDS)})")
    t_nodes = np.asarray(t_nodes, dtype=float)
    t = np.clip(np.asarray(t, dtype=float), t_nodes[0], t_nodes[-1])
    j = np.clip(np.searchsorted(t_nodes, t, side="right") - 1, 0, t_nodes.size - 2)
    rows = np.arange(t.size)
    Wu = np.zeros((t.size, t_nodes.size))
    Wd = np.zeros_like(Wu)
    if kind == "constant":
        Wu[rows, np.where(t >= t_nodes[-1], t_nodes.size - 1, j)] = 1.0
        return Wu, Wd
    nab = t_nodes[j + 1] - t_nodes[j]
    lam = (t - t_nodes[j]) / nab
    if kind == "linear":
        Wu[rows, j], Wu[rows, j + 1] = 1.0 - lam, lam
        return Wu, Wd
    b0, b1, bt0, bt1 = hermite_basis(lam)
    Wu[rows, j], Wu[rows, j + 1] = b0, b1
    Wd[rows, j], Wd[rows, j + 1] = nab * bt0, nab * bt1
    return Wu, Wd


class NodalControl:
    """A control history given by nodal values on a time grid (callable in t)."""

    def __init__(self, t_nodes, values, kind: str = KINDS[0], eps: float | None = None):
        self.t_nodes = np.asarray(t_nodes, dtype=float)
        self.values = np.asarray(values, dtype=float)
        if self.t_nodes.ndim != 1 or self.t_nodes.size < 2:
            raise ValueError("t_nodes: need at least two node times")
        if np.any(np.diff(self.t_nodes) <= 0):
            raise ValueError("t_nodes: node times must be strictly increasing")
        if self.values.shape[-1] != self.t_nodes.size:
            raise ValueError("values: last dimension must match the number of nodes")
        if kind not in KINDS:
            raise ValueError(f"kind: unknown interpolation '{kind}' (choose from {', '.join(KINDS)})")
        self.kind = kind
        self.eps = eps

    def __call__(self, t):
        return interpolate(self.t_nodes, self.values, t, self.kind, self.eps)
