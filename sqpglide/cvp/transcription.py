"""Control vector parameterization by multiple shooting, with the stopping manifold.

Decision variables (scaled): the nodal controls U (N x n_u) on the CVP grid and,
for multiple shooting, the dynamic states at the interior shooting nodes.
Shooting intervals run between CVP nodes over the whole horizon [0, t_m].

The stop (Eqs. 4.31-4.34): t_s is the first crossing of Delta(x) = 0 along
the composed trajectory -- an implicit function of the variables.  It is found
inside the crossing step by the cubic Hermite interpolant of the RK4 states,
so t_s and the stopping state are smooth functions of the variables.

Intervals after the stop: the model is continued smoothly below the manifold
(for the SUGV: the density's tangent line below ground), so every interval is
integrated over its full length, its continuity constraints stay smooth and
are satisfied as usual, and nothing changes discontinuously as t_s moves
across a node.  Path constraints are sampled at fixed step points; a sample
later than t_s takes the stopping state instead (clipping), so each path
constraint row is continuous in t_s and the post-stop flight is never
constrained.  Quadrature states (R, aleph) are not shot: their interval
increments are summed.  A constraint Delta(x(t_m)) <= 0 asks for the stop
within the horizon.

Sensitivities: forward differences, each perturbed variable re-integrating
only the intervals it acts on (its shooting interval; for a nodal control,
the intervals its interpolant reaches), all perturbed intervals of one
Jacobian in a single batched integrator call.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..ocp.hermite import hermite_state as _hermite
from ..ocp.hermite import step_quadratic
from .interpolation import (branch_rows, interpolate, interpolation_matrices, nodal_slopes, pchip_branch,
                            slope_jacobian)
from ..ocp.lowering import boundary_rows, interior_rows
from ..ocp.verify import repeated_at_final_time
from ..ocp.options import preferred
from ..ocp.problem import OCP
from ..ocp.tangents import Tangents
from .jacobian import DifferenceAssembly, TangentAssembly, ends_jacobian
from .layout import CVPLayout, build_layout
from .options import CVPOptions, cvp_settings

#: smoothing of "pchip_smooth" relative to a typical secant (control scale over a mean interval):
#: secants well below it get the centred-secant Hermite slope (smooth), larger ones PCHIP's
EPS_FACTOR = 0.3


#: inner points of a step at which the stop function's Hermite interpolant is examined for a dip
DIP_SAMPLES = 7


def _first_root(stop, x0, x1, f0, f1, dt, tau_neg, rows, iters: int = 40):
    """Bisection for the zero of the stop function along the Hermite interpolant on
    [0, tau_neg] (>= 0 at 0, < 0 at tau_neg), for the items ``rows``; tau_neg elsewhere."""
    lo, hi = np.zeros(tau_neg.size), np.array(tau_neg, dtype=float)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        neg = stop(_hermite(x0, x1, f0, f1, dt, mid)) < 0
        hi = np.where(neg & rows, mid, hi)
        lo = np.where(~neg & rows, mid, lo)
    return hi


def _quad_u(u0, um, u1, s):
    return step_quadratic(u0, um, u1, s[:, None])


@dataclass
class _Interval:
    j: int
    T0: float
    T1: float
    n: int
    dt: float
    deps: np.ndarray       # control nodes its interpolant depends on
    samples: np.ndarray    # step indices of its path samples
    t_half: np.ndarray     # half-step times
    #: samples between step points (sample refinement): their step k, fraction tau of the step,
    #: and which of the rows of a sample each has (bool (m, rows per sample))
    between_k: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    between_tau: np.ndarray = field(default_factory=lambda: np.zeros(0))
    between_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))

    def n_rows(self, per_sample: int) -> int:
        """Its path rows: every row at each step sample, the selected ones at the others."""
        return self.samples.size * per_sample + int(self.between_rows.sum())


def extra_sample_rows(ocp: OCP, extra) -> tuple[np.ndarray, np.ndarray]:
    """The extra samples of a transcription as (times, path-constraint index of each): from a
    sequence of times (every path constraint at each) or a mapping of constraint names to
    times."""
    if isinstance(extra, dict):
        names = [pc.name for pc in ocp.path]
        unknown = [k for k in extra if k not in names]
        if unknown:
            raise ValueError(f"extra_samples: no path constraint named {', '.join(map(repr, unknown))} "
                             f"(the problem has {', '.join(names) or 'none'})")
        pairs = [(float(t), names.index(k)) for k, ts in extra.items() for t in np.ravel(ts)]
    else:
        times = np.ravel(np.asarray(extra, dtype=float))
        pairs = [(float(t), q) for t in times for q in range(len(ocp.path))]
    times = np.array([t for t, _ in pairs], dtype=float)
    if times.size and not np.all(np.isfinite(times)):
        raise ValueError("extra_samples: sample times must be finite")
    return times, np.array([q for _, q in pairs], dtype=int)


def interior_shooting_intervals(ocp: OCP, nodes, bidx) -> np.ndarray:
    """The shooting intervals whose start is each interior time (``OCP.interior_times``): the
    state there is the interval's shooting state, a variable.  Each time must be a shooting
    node (:func:`sqpglide.cvp.solve.solve_cvp` adds it to the grid)."""
    starts = np.asarray(nodes, dtype=float)[np.asarray(bidx)]
    out = []
    for t in ocp.interior_times:
        hit = np.flatnonzero(np.isclose(starts, t, rtol=0.0, atol=1e-9 * ocp.t_max))
        if hit.size == 0 or hit[0] == 0:
            raise ValueError(f"nodes: the interior time {t:g} is not a shooting node (with "
                             "shooting='multiple' every node is one)")
        out.append(int(hit[0]))
    return np.array(out, dtype=int)


def shooting_nodes(shooting, N: int) -> np.ndarray:
    """The CVP nodes that start a shooting interval (and the last node): every node for
    ``"multiple"``, the ends for ``"single"``, every k-th for an integer k."""
    if shooting == "multiple":
        return np.arange(N)
    if shooting == "single":
        return np.array([0, N - 1])
    if isinstance(shooting, (int, np.integer)) and not isinstance(shooting, bool) and shooting >= 1:
        return np.unique(np.r_[np.arange(0, N, shooting), N - 1])
    raise ValueError(f"shooting: 'multiple', 'single' or a positive integer, got {shooting!r}")


class CVPTranscription:
    """The NLP of a CVP transcription of ``ocp`` on the node grid ``nodes``.

    ``options``: :class:`.options.CVPOptions` (or a dict of them over the problem's preferred
    ones; time spans on this transcription's horizon): ``kind``, ``shooting`` (``"multiple"``,
    a shooting node at every CVP node, ``"single"``, or an integer k: one every k CVP nodes),
    ``dt_max`` (the RK4 step bound), ``samples`` (``"dense"``: path constraints sampled at every
    RK4 step during the first ``dense_window`` seconds, where the short period of the release
    transient lives and sparser samples alias it, and every ``sample_dt`` seconds after;
    ``"nodes"``: at the CVP nodes only, a coarse reading of the thesis setup: what happens
    between nodes shows in the dense check).
    ``extra_samples``: times at which the path constraints are checked as well (a sequence of
    times for all of them, or a mapping from constraint names to times; between two RK4
    step points, on the cubic Hermite interpolant of the states there, the control on the
    quadratic through its three samples in that step), as sample refinement adds them
    (:func:`sqpglide.cvp.solve.solve_cvp`).
    """

    def __init__(self, ocp: OCP, nodes, options: CVPOptions | dict | None = None, *, extra_samples=(),
                 fd_step: float = 1e-7, smooth_eps: float = EPS_FACTOR):
        opts = preferred(ocp, CVPOptions, options)
        kind, shooting, samples = opts.kind, opts.shooting, opts.samples
        self.samples = samples
        self.ocp = ocp
        self.nodes = np.asarray(nodes, dtype=float)
        N = self.nodes.size
        if N < 2 or np.any(np.diff(self.nodes) <= 0):
            raise ValueError("nodes: need at least two strictly increasing node times")
        if not (math.isclose(self.nodes[0], 0.0, abs_tol=1e-12) and math.isclose(self.nodes[-1], ocp.t_max)):
            raise ValueError("nodes: the grid must span [0, t_max]")
        self.kind = kind
        # smoothing of "pchip_smooth": 1e-3 of a typical secant (control scale over a mean interval)
        self.eps = smooth_eps * float(np.max(ocp.u_scale)) / (ocp.t_max / (N - 1))
        self.bidx = bidx = shooting_nodes(shooting, N)
        self.shooting = shooting
        self.dyn = ocp.dynamic_states
        self.quad = np.array(ocp.quadrature, dtype=int)
        self.fd_step = fd_step
        self.sensitivities = opts.sensitivities
        self._tangents = None
        self.n_tangent_integrations = 0
        self._rows_per_sample = [
            (k, lohi)
            for k, pc in enumerate(ocp.path)
            for lohi in ("lo", "hi")
            if np.isfinite(pc.lower if lohi == "lo" else pc.upper)
        ]
        self.extra_samples = extra_sample_rows(ocp, extra_samples)
        #: no path sample at t_f where a path constraint there repeats a terminal equality
        #: (:func:`sqpglide.ocp.verify.repeated_at_final_time`): two active rows, one gradient
        self.end_sampled = not repeated_at_final_time(ocp)
        spans = cvp_settings(ocp, N, opts)
        self.intervals: list[_Interval] = [
            self._interval(j, spans["dt_max"], spans["sample_dt"], spans["dense_window"], samples)
            for j in range(bidx.size - 1)]
        self.M = len(self.intervals)
        # per interval, the control at its half steps as a linear map of nodal values and slopes
        self._weights = [interpolation_matrices(self.nodes, iv.t_half, kind) for iv in self.intervals]
        #: free initial states: their columns come after the shooting states
        self.free0 = ocp.free_initial
        self.bnd = boundary_rows(ocp)
        #: the interior-time constraints' rows, after the boundary rows
        self.inner = interior_rows(ocp)
        self.layout: CVPLayout = build_layout(
            N, ocp.n_u, self.dyn.size, self.free0.size, [iv.deps for iv in self.intervals],
            [iv.n_rows(len(self._rows_per_sample)) for iv in self.intervals], ocp.stop is not None,
            self.bnd.m_eq, self.bnd.m_ineq, self.inner.m_eq, self.inner.m_ineq)
        self.n_var, self.m_eq, self.m_ineq = self.layout.n_var, self.layout.m_eq, self.layout.m_ineq
        self.interior_intervals = interior_shooting_intervals(ocp, self.nodes, bidx)
        #: the columns of the (dynamic) states at the interior times, (J, n_dyn)
        self.interior_cols = self.layout.scol[self.interior_intervals]
        self._cache_eval = None
        self._cache_jac = None
        self.branch = None
        self.n_integrations = 0

    def _interval(self, j: int, dt_max: float, sample_dt: float, dense_window: float,
                  samples: str) -> _Interval:
        """Shooting interval j: its RK4 steps (at most ``dt_max``), its path samples (every step
        in the dense window, every ``sample_dt`` after, and its end, but not t_f where
        ``end_sampled`` is False; or the CVP nodes inside it) and the control nodes its
        interpolant depends on."""
        bidx, N = self.bidx, self.nodes.size
        T0, T1 = self.nodes[bidx[j]], self.nodes[bidx[j + 1]]
        n = max(1, int(math.ceil((T1 - T0) / dt_max - 1e-9)))
        dt = (T1 - T0) / n
        every = max(1, int(round(sample_dt / dt)))
        steps = np.arange(1, n + 1)
        t_steps = T0 + steps * dt
        if samples == "dense":
            ks = steps[(t_steps <= dense_window + 1e-9) | (steps % every == 0) | (steps == n)]
        else:   # the CVP nodes inside (T0, T1] only
            inner = self.nodes[(self.nodes > T0 + 1e-12) & (self.nodes <= T1 + 1e-12)]
            ks = np.unique(np.clip(np.round((inner - T0) / dt).astype(int), 1, n))
        if j == 0:
            ks = np.r_[0, ks]
        if j == self.bidx.size - 2 and not self.end_sampled:
            ks = ks[ks != n]
        bk, btau, brows = self._between(T0, T1, n, dt, ks)
        deps = np.arange(max(0, bidx[j] - 1), min(N, bidx[j + 1] + 2))
        return _Interval(j, T0, T1, n, dt, deps, ks, T0 + 0.5 * dt * np.arange(2 * n + 1), bk, btau, brows)

    def _between(self, T0: float, T1: float, n: int, dt: float, ks):
        """The extra samples in (T0, T1] that are not step samples already: step k, fraction tau
        in (0, 1) and the rows of each (those of its path constraint); an extra time within 1e-9 of
        a step point that is no sample is taken between steps at that end."""
        times, which = self.extra_samples
        inside = (times > T0) & (times <= T1)
        pos = np.clip((times[inside] - T0) / dt, 0.0, float(n))
        k = np.minimum(np.floor(pos), n - 1).astype(int)
        tau = pos - k
        on_sample = (np.isclose(tau, 0.0, atol=1e-9) & np.isin(k, ks)) | (np.isclose(tau, 1.0, atol=1e-9)
                                                                           & np.isin(k + 1, ks))
        tau = np.clip(tau, 1e-9, 1.0 - 1e-9)
        owner = np.array([q for q, _ in self._rows_per_sample], dtype=int)
        rows = owner[None, :] == which[inside][:, None]
        keep = ~on_sample & rows.any(axis=1)
        return k[keep], tau[keep], rows[keep]

    # -- variables -----------------------------------------------------------
    def split(self, z):
        """(U (N, n_u) in physical units, S (M-1, n_dyn) physical) from scaled z."""
        z = np.asarray(z, dtype=float)
        lay = self.layout
        U = z[lay.ucol] * self.ocp.u_scale
        S = z[lay.scol[1:]] * self.ocp.x_scale[self.dyn]
        return U, S

    def interior_states(self, z) -> np.ndarray:
        """The states at the interior times, (J, n_x): the shooting states there (quadrature
        components zero: :func:`sqpglide.cvp.solve.solve_cvp` refuses interior-time terms with
        quadrature states)."""
        X = np.zeros((self.interior_intervals.size, self.ocp.n_x))
        X[:, self.dyn] = np.asarray(z, dtype=float)[self.interior_cols] * self.ocp.x_scale[self.dyn]
        return X

    def interior_cost(self, z) -> float:
        """The interior-time cost at z in the OCP's units (zero without interior times)."""
        if not self.interior_intervals.size or self.ocp.interior_cost is None:
            return 0.0
        return float(self.ocp.interior_cost(self.interior_states(z)))

    def interior_rows(self, z) -> np.ndarray:
        """The interior-time constraints' (equality rows, inequality rows) at z."""
        return self.inner.rows(self.interior_states(z))

    def objective_value(self, z) -> float:
        """The NLP's objective at z in the OCP's units: the objective at (x_f, t_s) plus the
        interior-time cost."""
        ev = self.evaluate(z)
        return float(self.ocp.objective(ev["x_f"], ev["t_s"])) + self.interior_cost(z)

    def initial_state(self, z) -> np.ndarray:
        """x(0) at scaled variables z: ``ocp.x0`` with its free components from z."""
        x = self.ocp.x0.copy()
        x[self.free0] = np.asarray(z, dtype=float)[self.layout.x0_cols] * self.ocp.x_scale[self.free0]
        return x

    def join(self, U, S=None, x0=None) -> np.ndarray:
        """Scaled variables of nodal controls U, shooting states S and initial state x0 (default
        ``ocp.x0``)."""
        U = np.asarray(U, dtype=float).reshape(self.nodes.size, self.ocp.n_u)
        zu = (U / self.ocp.u_scale).ravel()
        zs = (np.asarray(S) / self.ocp.x_scale[self.dyn]).ravel() if self.M > 1 else np.zeros(0)
        x0 = self.ocp.x0 if x0 is None else np.asarray(x0, dtype=float)
        return np.r_[zu, zs, x0[self.free0] / self.ocp.x_scale[self.free0]]

    def blocks(self) -> list[np.ndarray]:
        """Disjoint variable blocks, one per CVP node: its nodal controls and, at a shooting node,
        the shooting state there (the block-diagonal Hessian structure of multiple shooting)."""
        lay = self.layout
        out = [list(cols) for cols in lay.ucol]
        for j in range(1, self.M):
            out[self.bidx[j]] += list(lay.scol[j])
        out[0] += list(lay.x0_cols)           # free initial states: the first node
        return [np.array(b, dtype=int) for b in out]

    # -- PCHIP pieces ------------------------------------------------------------
    def set_branch(self, branches) -> None:
        """Fix the PCHIP slope formulas (one :class:`PchipBranch` per control, or None for
        PCHIP's own choice); clears the evaluation caches."""
        if branches is not None:
            if self.kind != "pchip":
                raise ValueError(f"branches: only for kind 'pchip', not {self.kind!r}")
            branches = list(branches)
            if len(branches) != self.ocp.n_u:
                raise ValueError(f"branches: expected {self.ocp.n_u}, got {len(branches)}")
        self.branch = branches
        self._cache_eval = self._cache_jac = None

    def natural_branch(self, z) -> list:
        """The branch PCHIP takes at the nodal controls of z, per control."""
        U, _ = self.split(z)
        return [pchip_branch(self.nodes, U[:, c]) for c in range(self.ocp.n_u)]

    def piece_rows(self, branches) -> tuple[np.ndarray, list]:
        """Unit rows G (scaled variables) of the piece {G z >= 0} of ``branches`` and, per row,
        (control, row of :func:`branch_rows`) to flip it with ``PchipBranch.flipped``."""
        rows, owner = [], []
        for c, b in enumerate(branches):
            G = branch_rows(self.nodes, b) * self.ocp.u_scale[c]
            for r, g in enumerate(G):
                norm = np.linalg.norm(g)
                if norm == 0.0:
                    continue
                a = np.zeros(self.n_var)
                a[self.layout.ucol[:, c]] = g / norm
                rows.append(a)
                owner.append((c, r))
        return (np.array(rows) if rows else np.zeros((0, self.n_var))), owner

    def bounds(self) -> list:
        ocp = self.ocp
        lo = np.tile(ocp.u_lower / ocp.u_scale, self.nodes.size)
        hi = np.tile(ocp.u_upper / ocp.u_scale, self.nodes.size)
        lo0 = ocp.x0_lower[self.free0] / ocp.x_scale[self.free0]
        hi0 = ocp.x0_upper[self.free0] / ocp.x_scale[self.free0]

        def b(v):
            return float(v) if np.isfinite(v) else None
        return ([(float(a), float(c)) for a, c in zip(lo, hi)] + [(None, None)] * self.layout.scol[1:].size
                + [(b(a), b(c)) for a, c in zip(lo0, hi0)])

    def initial_guess(self, U, x0=None) -> np.ndarray:
        """Scaled variables for nodal controls ``U`` and initial state ``x0`` (default
        ``ocp.x0``) with consistent shooting states (one forward pass)."""
        U = np.asarray(U, dtype=float).reshape(self.nodes.size, self.ocp.n_u)
        x0 = self.ocp.x0.copy() if x0 is None else np.asarray(x0, dtype=float).copy()
        x = x0.copy()
        S = []
        for iv in self.intervals[:-1]:
            Xs, _ = self._integrate([iv], x[None], self._controls([iv], U[None]))
            x = Xs[0][0, iv.n].copy()
            x[self.quad] = 0.0
            S.append(x[self.dyn])
        return self.join(U, np.array(S) if S else None, x0)

    # -- integration -----------------------------------------------------------
    def _controls(self, ivs, U):
        """Half-step control samples (B, 2 n_max + 1, n_u) of one item per (interval, nodal
        values U[b] (N, n_u)), Eq. (4.52): the slopes once for the batch, then one product per
        interval; past its own 2n + 1 samples a row repeats its last."""
        B, _, nu = U.shape
        out = np.empty((B, 2 * max(iv.n for iv in ivs) + 1, nu))
        which = np.array([iv.j for iv in ivs])
        for c in range(nu):
            Uc = U[:, :, c]
            D = nodal_slopes(self.nodes, Uc, self.kind, self.eps,
                             None if self.branch is None else self.branch[c])
            for j in np.unique(which):
                rows = np.flatnonzero(which == j)
                Wu, Wd = self._weights[j]
                u = Uc[rows] @ Wu.T if D is None else Uc[rows] @ Wu.T + D[rows] @ Wd.T
                out[rows, :u.shape[1], c] = u
                out[rows, u.shape[1]:, c] = u[:, -1:]
        return out

    def _control_sensitivities(self, U) -> list:
        """Per interval, (n_u, 2n + 1, N): the derivative of its half-step controls (4.52) with
        respect to each nodal value of the same control, in physical units.  The slopes' part
        is exact (:func:`sqpglide.cvp.interpolation.slope_jacobian`), so the Jacobian's forward
        differences see only the smooth flight, not the curvature of PCHIP near a kink."""
        dD = [slope_jacobian(self.nodes, U[:, c], self.kind, self.eps,
                             None if self.branch is None else self.branch[c]) for c in range(self.ocp.n_u)]
        return [np.stack([Wu + Wd @ d for d in dD]) for Wu, Wd in self._weights]

    def _integrate(self, ivs, x_start, u):
        """Integrate one item per (interval, start state, half-step controls u[b], padded to
        the longest interval); returns the lists of X and of each item's own controls."""
        B = len(ivs)
        X = self.ocp.integrate(np.asarray(x_start, dtype=float), np.array([iv.T0 for iv in ivs]),
                               np.array([iv.dt for iv in ivs]), np.array([iv.n for iv in ivs]), u)
        self.n_integrations += B
        return [X[b : b + 1, : ivs[b].n + 1] for b in range(B)], [
            u[b : b + 1, : 2 * ivs[b].n + 1] for b in range(B)
        ]

    def _integrate_groups(self, groups):
        """groups: list of (interval, x_start (k, nx), half-step controls (k, 2n + 1, nu)); one
        kernel call for all."""
        ivs, xs, owner = [], [], []
        for g, (iv, x_start, _) in enumerate(groups):
            ivs += [iv] * x_start.shape[0]
            xs.append(x_start)
            owner += [g] * x_start.shape[0]
        if not ivs:
            return []
        width = 2 * max(iv.n for iv in ivs) + 1
        u = np.concatenate([np.concatenate([c, np.repeat(c[:, -1:], width - c.shape[1], axis=1)], axis=1)
                            for _, _, c in groups])
        Xs, us = self._integrate(ivs, np.concatenate(xs), u)
        out = []
        owner = np.array(owner)
        for g in range(len(groups)):
            idx = np.flatnonzero(owner == g)
            out.append((np.concatenate([Xs[i] for i in idx]), np.concatenate([us[i] for i in idx])))
        return out

    # -- per-interval quantities ---------------------------------------------
    def _dips(self, iv, X, u, D):
        """Crossings the step points do not show: steps where the stop function is >= 0 at both
        ends but its cubic Hermite interpolant dips below zero (a touch of the manifold).  Only
        the steps next to a discrete local minimum of D smaller than its change to the
        neighbours are examined, at DIP_SAMPLES inner points.  Per item: (found, step k, the
        first negative sample's tau)."""
        ocp = self.ocp
        B, n1 = D.shape
        found = np.zeros(B, dtype=bool)
        k_out, tau_out = np.zeros(B, dtype=int), np.ones(B)
        if n1 < 3:
            return found, k_out, tau_out
        inner = D[:, 1:-1]
        change = np.maximum(np.abs(D[:, :-2] - inner), np.abs(D[:, 2:] - inner))
        cand = (inner >= 0) & (inner <= D[:, :-2]) & (inner <= D[:, 2:]) & (inner < change)
        taus = (np.arange(DIP_SAMPLES) + 1.0) / (DIP_SAMPLES + 1.0)
        for b, km in zip(*np.nonzero(cand)):
            if found[b] and km + 1 >= k_out[b]:
                continue
            for k in (km, km + 1):                  # the steps before and after the minimum
                x0, x1 = X[b, k], X[b, k + 1]
                t0 = iv.T0 + k * iv.dt
                f0 = ocp.dynamics(x0[None], u[b, 2 * k][None], np.array([t0]))[0]
                f1 = ocp.dynamics(x1[None], u[b, 2 * k + 2][None], np.array([t0 + iv.dt]))[0]
                xs = _hermite(x0[None], x1[None], f0[None], f1[None], np.full(taus.size, iv.dt), taus)
                neg = np.flatnonzero(ocp.stop(xs) < 0)
                if neg.size:
                    found[b], k_out[b], tau_out[b] = True, k, taus[neg[0]]
                    break
        return found, k_out, tau_out

    def _crossing(self, iv, X, u, require=False):
        """Stop inside interval ``iv`` for each item: (found, tau-step, t_s, x_f, u_f).  A
        crossing is a sign change of the stop function between two steps, or a dip below zero
        between them (:meth:`_dips`); the first of them along the interval counts."""
        ocp = self.ocp
        D = ocp.stop(X)                                    # (B, n+1)
        B = X.shape[0]
        cross = (D[:, :-1] >= 0) & (D[:, 1:] < 0)
        found = cross.any(axis=1)
        k = np.where(found, np.argmax(cross, axis=1), np.where(D[:, -1] >= 0, iv.n - 1, 0))
        dip, k_dip, tau_dip = self._dips(iv, X, u, D)
        use_dip = dip & (~found | (k_dip < k))
        found = found | dip
        k = np.where(use_dip, k_dip, k)
        if not require and not found.any():
            return found, None
        rows = np.arange(B)
        x0, x1 = X[rows, k], X[rows, k + 1]
        t0 = iv.T0 + k * iv.dt
        u0, um, u1 = u[rows, 2 * k], u[rows, 2 * k + 1], u[rows, 2 * k + 2]
        f0 = ocp.dynamics(x0, u0, t0)
        f1 = ocp.dynamics(x1, u1, t0 + iv.dt)
        dtv = np.full(B, iv.dt)
        d0, d1 = D[rows, k], D[rows, k + 1]
        tau = np.where(np.abs(d0 - d1) > 0, d0 / np.where(d0 != d1, d0 - d1, 1.0), 0.5)
        if use_dip.any():                   # the first root of a dip: bisection on [0, tau_neg]
            tau = np.where(use_dip, _first_root(ocp.stop, x0, x1, f0, f1, dtv, tau_dip, use_dip), tau)
        for _ in range(30):
            g = ocp.stop(_hermite(x0, x1, f0, f1, dtv, tau))
            eps = 1e-6
            gp = (
                ocp.stop(_hermite(x0, x1, f0, f1, dtv, tau + eps))
                - ocp.stop(_hermite(x0, x1, f0, f1, dtv, tau - eps))
            ) / (2 * eps)
            step = np.where(gp != 0, g / np.where(gp != 0, gp, 1.0), 0.0)
            tau = tau - step
            if np.all(np.abs(step) < 1e-13):
                break
        xf = _hermite(x0, x1, f0, f1, dtv, tau)
        uf = _quad_u(u0, um, u1, tau)
        return found, (tau, t0 + tau * iv.dt, xf, uf, k)

    def _sample_values(self, iv, X, u, clip=None, offset=None):
        """Path-constraint rows (scaled, >= 0 feasible) of interval ``iv`` for each item."""
        xs, us, ts = self.sample_points(iv, X, u, clip, offset)
        vals = {}

        def row(k, lohi):
            pc = self.ocp.path[k]
            if k not in vals:
                vals[k] = pc.fun(xs, us, np.broadcast_to(ts, xs.shape[:2]))
            v = vals[k]
            return ((v - pc.lower) if lohi == "lo" else (pc.upper - v)) / pc.scale
        return self.stack_rows(iv, X.shape[0], row)

    def sample_points(self, iv, X, u, clip=None, offset=None):
        """The states (B, m, n_x), controls (B, m, n_u) and times (m,) of interval ``iv``'s path
        samples for each item: the step samples, then those between steps; quadrature states
        shifted by ``offset``, the samples after the stop ``clip`` = (t_s, x_f, u_f) at the
        stopping state."""
        ks = iv.samples
        xs = X[:, ks].copy()
        us = u[:, 2 * ks].copy()
        ts = iv.T0 + ks * iv.dt
        if iv.between_k.size:
            xb, ub, tb = self._between_states(iv, X, u)
            xs, us, ts = np.concatenate([xs, xb], axis=1), np.concatenate([us, ub], axis=1), np.r_[ts, tb]
        if offset is not None and self.quad.size:
            xs[:, :, self.quad] += offset[:, None, :]
        if clip is not None:
            t_s, xf, uf = clip
            late = ts[None, :] > t_s[:, None]
            xs = np.where(late[:, :, None], xf[:, None, :], xs)
            us = np.where(late[:, :, None], uf[:, None, :], us)
        return xs, us, ts

    def stack_rows(self, iv, B: int, row) -> np.ndarray:
        """Interval ``iv``'s path rows (B, rows) from ``row(k, "lo" | "hi") -> (B, m)``, the row of
        path constraint k at every sample: sample-major at the step samples, then the selected
        rows of the samples between steps."""
        rows = [row(k, lohi) for k, lohi in self._rows_per_sample]
        if not rows:
            return np.zeros((B, 0))
        out = np.stack(rows, axis=2)                               # (B, samples, rows per sample)
        n_step = iv.samples.size
        steps = out[:, :n_step].reshape(B, -1)                     # sample-major
        return np.concatenate([steps, out[:, n_step:][:, iv.between_rows]], axis=1) \
            if iv.between_k.size else steps

    def _between_states(self, iv, X, u):
        """States (B, m, n_x), controls (B, m, n_u) and times (m,) at interval ``iv``'s samples
        between step points: the cubic Hermite interpolant of the step's end states and
        derivatives, and the quadratic through the step's three control samples."""
        k, tau = iv.between_k, iv.between_tau
        B, m = X.shape[0], k.size
        t0, t1 = iv.T0 + k * iv.dt, iv.T0 + (k + 1) * iv.dt
        u0, um, u1 = u[:, 2 * k], u[:, 2 * k + 1], u[:, 2 * k + 2]
        f0 = self.ocp.dynamics(X[:, k], u0, np.broadcast_to(t0, (B, m)))
        f1 = self.ocp.dynamics(X[:, k + 1], u1, np.broadcast_to(t1, (B, m)))
        flat = lambda a: a.reshape(B * m, -1)
        taus = np.tile(tau, B)
        xb = _hermite(flat(X[:, k]), flat(X[:, k + 1]), flat(f0), flat(f1), np.full(B * m, iv.dt), taus)
        ub = _quad_u(flat(u0), flat(um), flat(u1), taus)
        return xb.reshape(B, m, -1), ub.reshape(B, m, -1), iv.T0 + (k + tau) * iv.dt

    def stop_profile(self, z) -> tuple[np.ndarray, np.ndarray]:
        """The stop function Delta(x) (Eq. 4.31) along the NLP's trajectory at scaled variables z:
        (times, values) at the RK4 step points before the NLP's stop t_s (needs a stop)."""
        e = self.evaluate(z)
        t = np.concatenate([iv.T0 + iv.dt * np.arange(X.shape[1]) for iv, X in zip(self.intervals, e["X"])])
        D = np.concatenate([self.ocp.stop(X[0]) for X in e["X"]])
        keep = t < e["t_s"]
        return t[keep], D[keep]

    # -- evaluation ------------------------------------------------------------
    def evaluate(self, z) -> dict:
        """Objective, constraints and the stop at scaled variables z (cached)."""
        z = np.asarray(z, dtype=float)
        if self._cache_eval is not None and np.array_equal(self._cache_eval[0], z):
            return self._cache_eval[1]
        ocp = self.ocp
        U, S = self.split(z)
        starts = [self.initial_state(z)]
        for j in range(self.M - 1):
            x = np.zeros(ocp.n_x)
            x[self.dyn] = S[j]
            starts.append(x)
        u = self._controls(self.intervals, np.repeat(U[None], self.M, axis=0))
        res = self._integrate_groups([(iv, starts[j][None], u[j:j + 1, :2 * iv.n + 1])
                                      for j, iv in enumerate(self.intervals)])
        Xs = [r[0] for r in res]
        us = [r[1] for r in res]
        out = self._assemble(U, S, Xs, us, starts[0])
        if self.interior_intervals.size:
            out["f"] += self.interior_cost(z) / ocp.objective_scale
        if self.inner.constraints:
            e, i = self.interior_rows(z)
            out["ceq"], out["cin"] = np.r_[out["ceq"], e], np.r_[out["cin"], i]
        out["X"], out["u"] = Xs, us
        self._cache_eval = (z.copy(), out)
        return out

    def terminal(self, x0, xf, tf) -> np.ndarray:
        """The functions of the ends, for B items: (B, 1 + m_beq + m_bineq) -- the scaled
        objective, then the boundary equality and inequality rows at (x0, x_f, t_f)."""
        out = np.empty((xf.shape[0], 1 + self.bnd.m_eq + self.bnd.m_ineq))
        for b in range(xf.shape[0]):
            out[b] = self.ends_values(x0[b], xf[b], float(tf[b]))
        return out

    def ends_values(self, x0, xf, tf) -> np.ndarray:
        """The functions of the ends at one point (x0, x_f, t_f): the scaled objective, then the
        boundary equality and inequality rows (complex where the point is, for the complex step
        of the exact sensitivities)."""
        e, i = self.bnd.rows(x0, xf, tf)
        return np.r_[self.ocp.objective(xf, tf) / self.ocp.objective_scale, e, i]

    def _assemble(self, U, S, Xs, us, x0):
        ocp = self.ocp
        M = self.M
        quad_inc = np.array([X[0, -1, self.quad] for X in Xs]) if self.quad.size else np.zeros((M, 0))
        offsets = np.vstack([np.zeros((1, self.quad.size)), np.cumsum(quad_inc, axis=0)])
        # first crossing along the composed trajectory
        crossing = None
        if ocp.stop is not None:
            for j, iv in enumerate(self.intervals):
                found, data = self._crossing(iv, Xs[j], us[j])
                if found[0]:
                    crossing = (j, data)
                    break
        step = None             # the stop's step and its fraction tau there
        if crossing is None:
            j_s = M - 1
            xf = Xs[-1][:, -1].copy()
            t_s = np.array([ocp.t_max])
            uf = us[-1][:, -1].copy()
            stopped = False
        else:
            j_s, (tau, t_s, xf, uf, k_s) = crossing
            stopped, step = True, (int(k_s[0]), float(tau[0]))
        xf_full = xf.copy()
        if self.quad.size:
            xf_full[:, self.quad] += offsets[j_s]
        term = self.terminal(x0[None], xf_full, t_s)[0]
        f = term[0]
        clip = (t_s, xf_full, uf)
        cin = [
            self._sample_values(iv, Xs[j], us[j], clip, offsets[j][None])
            for j, iv in enumerate(self.intervals)
        ]
        if ocp.stop is not None:
            cin.append(np.array([[-float(ocp.stop(Xs[-1][0, -1])) / ocp.stop_scale]]))
        cin.append(term[1 + self.bnd.m_eq:])
        ceq = [(S[j] - Xs[j][0, -1, self.dyn]) / ocp.x_scale[self.dyn] for j in range(M - 1)]
        ceq.append(term[1:1 + self.bnd.m_eq])
        return {"f": f, "ceq": np.concatenate(ceq), "cin": np.concatenate([c.ravel() for c in cin]),
                "t_s": float(t_s[0]), "x_f": xf_full[0], "x_0": x0, "u_f": uf[0], "stopped": stopped,
                "j_s": j_s, "offsets": offsets, "quad_inc": quad_inc, "terminal": term, "stop_step": step}

    # -- Jacobian ---------------------------------------------------------------
    def jacobian(self, z) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(grad f, J_eq, J_ineq) (cached), by ``sensitivities``: structured forward differences
        (each variable re-integrates only the intervals it acts on, ``CVPLayout.interval_cols``,
        all of them in one batched integrator call) or exactly (one tangent integration per
        interval, :mod:`sqpglide.cvp.jacobian`)."""
        z = np.asarray(z, dtype=float)
        if self._cache_jac is not None and np.array_equal(self._cache_jac[0], z):
            return self._cache_jac[1]
        base = self.evaluate(z)
        h = self.fd_step * np.maximum(1.0, np.abs(z))
        if self.sensitivities == "exact":
            asm = TangentAssembly(self, base, self.tangents, ends_jacobian(self, base, self.tangents))
            flights, starts = self._tangent_flights(z, base)
        else:
            asm = DifferenceAssembly(self, base, h)
            groups = self._perturbed(z, base, h)
            flights, starts = self._integrate_groups(groups), [g[1] for g in groups]
        asm.continuity_identity()
        pieces = self.element_pieces(z)
        elements = []
        for j, iv in enumerate(self.intervals):
            vs = self.layout.interval_cols[j]
            if vs.size:
                elements.append(asm.interval(j, iv, vs, flights[j], starts[j], pieces[j]))
        if self.interior_intervals.size:
            elements.append(asm.interior(z, h))
        out = (asm.g, asm.Je, asm.Ji)
        self._cache_jac = (z.copy(), out, elements)
        return out

    def central_jacobian(self, z, h: float = 1e-6) -> np.ndarray:
        """The stacked (grad f; J_eq; J_ineq) by central differences of :meth:`evaluate` with the
        step h in every scaled variable: the reference the sensitivities are checked against
        (two evaluations per variable, each integrating every interval)."""
        def f(zz):
            e = self.evaluate(zz)
            return np.r_[e["f"], e["ceq"], e["cin"]]
        z = np.asarray(z, dtype=float)
        return np.column_stack([(f(z + h * e) - f(z - h * e)) / (2 * h) for e in np.eye(z.size)])

    @property
    def tangents(self) -> Tangents:
        """The problem's directional derivatives for the exact sensitivities (chosen once per
        transcription: :class:`sqpglide.ocp.tangents.Tangents`)."""
        if self._tangents is None:
            self._tangents = Tangents(self.ocp)
        return self._tangents

    def directions(self, z) -> list:
        """Per interval, the derivatives of its start state (D, n_x) and of its half-step controls
        (D, 2n + 1, n_u) with respect to each of its D variables (``CVPLayout.interval_cols``,
        per unit of the scaled variable): a shooting state or free initial state moves the start,
        a nodal control the controls along their exact derivative (:meth:`_control_sensitivities`)."""
        ocp, lay = self.ocp, self.layout
        U, _ = self.split(z)
        dudU = self._control_sensitivities(U)
        out = []
        for j, iv in enumerate(self.intervals):
            vs = lay.interval_cols[j]
            dx0 = np.zeros((vs.size, ocp.n_x))
            du = np.zeros((vs.size, 2 * iv.n + 1, ocp.n_u))
            starts = lay.x0_cols if j == 0 else lay.scol[j]
            states = self.free0 if j == 0 else self.dyn
            for b, v in enumerate(vs):
                owner = lay.control_of(v)
                if owner is not None:
                    node, c = owner
                    du[b, :, c] = ocp.u_scale[c] * dudU[j][c, :, node]
                else:
                    i = int(np.flatnonzero(starts == v)[0])
                    dx0[b, states[i]] = ocp.x_scale[states[i]]
            out.append((dx0, du))
        return out

    def _tangent_flights(self, z, base) -> tuple[list, list]:
        """Per interval, the tangent flights (dX (D, n + 1, n_x), du (D, 2n + 1, n_u)) of its
        variables, all intervals in one tangent integration, and their start tangents."""
        dirs = self.directions(z)
        ivs, M = self.intervals, self.M
        D = max(d[0].shape[0] for d in dirs)
        W = 2 * max(iv.n for iv in ivs) + 1
        nx, nu = self.ocp.n_x, self.ocp.n_u
        x0 = np.array([base["X"][j][0, 0] for j in range(M)])
        u = np.empty((M, W, nu))
        dx0 = np.zeros((M, D, nx))
        du = np.zeros((M, D, W, nu))
        for j, iv in enumerate(ivs):
            uj = base["u"][j][0]
            u[j, :uj.shape[0]], u[j, uj.shape[0]:] = uj, uj[-1]
            d = dirs[j][0].shape[0]
            dx0[j, :d] = dirs[j][0]
            du[j, :d, :uj.shape[0]] = dirs[j][1]
        dX = self.tangents.flight(x0, np.array([iv.T0 for iv in ivs]), np.array([iv.dt for iv in ivs]),
                                  np.array([iv.n for iv in ivs]), u, dx0, du)
        self.n_tangent_integrations += M
        flights = [(dX[j, :dirs[j][0].shape[0], :iv.n + 1], dirs[j][1]) for j, iv in enumerate(ivs)]
        return flights, [d[0] for d in dirs]

    def _perturbed(self, z, base, h) -> list:
        """Per interval, (interval, perturbed start states, perturbed half-step controls): one
        item per variable of ``CVPLayout.interval_cols``.  A nodal control perturbs an
        interval's controls along their exact derivative (:meth:`_control_sensitivities`); the
        flight's response to it is the forward difference."""
        ocp, lay = self.ocp, self.layout
        U, _ = self.split(z)
        dudU = self._control_sensitivities(U)
        groups = []
        for j, iv in enumerate(self.intervals):
            vs = lay.interval_cols[j]
            xst = np.empty((vs.size, ocp.n_x))
            uv = np.repeat(base["u"][j], vs.size, axis=0)
            for b, v in enumerate(vs):
                owner = lay.control_of(v)
                if owner is not None:
                    node, c = owner
                    uv[b, :, c] += h[v] * ocp.u_scale[c] * dudU[j][c, :, node]
                zp = z.copy()
                zp[v] += h[v]
                if j == 0:
                    xst[b] = self.initial_state(zp)
                else:
                    xst[b] = 0.0
                    xst[b, self.dyn] = self.split(zp)[1][j - 1]
            groups.append((iv, xst, uv))
        return groups

    def stop_crossing(self, iv, X, u):
        """The stop inside interval ``iv`` for each item (found or not): (tau, t_s, x_f, u_f, the
        step it is in)."""
        return self._crossing(iv, X, u, require=True)[1]

    def sample_values(self, iv, X, u, clip=None, offset=None):
        """Path-constraint rows (scaled, >= 0 feasible) of interval ``iv`` for each item, the
        samples after the stop ``clip`` = (t_s, x_f, u_f) taking the stopping state."""
        return self._sample_values(iv, X, u, clip, offset)

    def element_pieces(self, z) -> list:
        """Per shooting interval, the PCHIP formulas (Eqs. 4.53-4.57) its interpolant uses at z:
        the signs of the secants its slopes depend on, and the end branches it reaches (the
        fixed branch when one is set).  None for the smooth kinds."""
        if self.kind != "pchip":
            return [None] * self.M
        branches = self.branch if self.branch is not None else self.natural_branch(z)
        N = self.nodes.size
        out = []
        for j in range(self.M):
            a, b = int(self.bidx[j]), int(self.bidx[j + 1])
            lo, hi = max(0, a - 1), min(N - 1, b + 1)     # secants lo..hi-1 reach its slopes
            key = []
            for br in branches:
                sec = tuple(br.sigma[lo:hi])
                ends = (br.ends[0] if a == 0 and br.ends else None,
                        br.ends[1] if b == N - 1 and br.ends else None)
                key.append((sec, ends))
            out.append(tuple(key))
        return out

    def elements(self, z) -> list:
        """The element functions of the NLP at z, one per shooting interval
        (:class:`sqpglide.sqp.hessian.Element`): the variables its integration depends on (its
        shooting state, the nodal controls its interpolant reaches) and its share of the
        objective gradient and of the constraint Jacobians.  The shares sum to
        :meth:`jacobian`, up to the continuity rows' identity part, which is linear."""
        self.jacobian(z)
        return self._cache_jac[2]

    def sparse_jacobian(self, z) -> tuple:
        """(J_eq, J_ineq) as scipy.sparse CSC matrices, assembled from the elements' blocks
        (:meth:`elements`) and the continuity rows' identity part: the same values as
        :meth:`jacobian`, with the multiple-shooting sparsity."""
        els = self.elements(z)
        parts = {"eq": ([], [], []), "ineq": ([], [], [])}
        for e in els:
            for kind, rows, block in (("eq", e.eq_rows, e.jac_eq), ("ineq", e.ineq_rows, e.jac_ineq)):
                if rows.size:
                    r, c = np.meshgrid(rows, e.variables, indexing="ij")
                    parts[kind][0].append(r.ravel())
                    parts[kind][1].append(c.ravel())
                    parts[kind][2].append(block.ravel())
        lay = self.layout
        if lay.m_continuity:         # d(continuity_j)/d(S_{j+1}) = I (scaled)
            parts["eq"][0].append(lay.continuity_rows.ravel())
            parts["eq"][1].append(lay.scol[1:].ravel())
            parts["eq"][2].append(np.ones(lay.m_continuity))
        out = []
        for kind, m in (("eq", self.m_eq), ("ineq", self.m_ineq)):
            r, c, v = parts[kind]
            if not r:
                out.append(sp.csc_matrix((m, self.n_var)))
                continue
            out.append(sp.csc_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))),
                                     shape=(m, self.n_var)))     # duplicates are summed
        return tuple(out)

    # -- NLP in scipy's convention ------------------------------------------------
    def nlp(self, sparse: bool = False) -> dict:
        """``fun, jac, bounds, constraints`` for sqpglide.minimize or scipy SLSQP (same inputs);
        ``sparse``: the constraint Jacobians as scipy.sparse CSC (:meth:`sparse_jacobian`)."""
        cons = []
        jac_eq = (lambda z: self.sparse_jacobian(z)[0]) if sparse else (lambda z: self.jacobian(z)[1])
        jac_in = (lambda z: self.sparse_jacobian(z)[1]) if sparse else (lambda z: self.jacobian(z)[2])
        if self.m_eq:
            cons.append({"type": "eq", "fun": lambda z: self.evaluate(z)["ceq"], "jac": jac_eq})
        if self.m_ineq:
            cons.append({"type": "ineq", "fun": lambda z: self.evaluate(z)["cin"], "jac": jac_in})
        return {"fun": lambda z: self.evaluate(z)["f"], "jac": lambda z: self.jacobian(z)[0],
                "bounds": self.bounds(), "constraints": cons}

    def control(self, z):
        """The control history u(t) (callable) of scaled variables z."""
        U, _ = self.split(z)
        nodes, kind, eps = self.nodes, self.kind, self.eps
        if self.ocp.n_u == 1:
            return lambda t: interpolate(nodes, U[:, 0], t, kind, eps)
        return lambda t: np.stack(
            [interpolate(nodes, U[:, c], t, kind, eps) for c in range(U.shape[1])], axis=-1
        )
