"""Multi-interval Legendre-Gauss collocation of an :class:`~sqpglide.ocp.problem.OCP` (Appendix A.2).

Mesh: intervals [s_k, s_k+1] of the normalized horizon [0, 1] with their own number of LG
points N_k (h and p).  Variables per interval: the state at its start (except the first, which
is x0) and states and controls at its N_k LG points; for a problem with a stopping manifold the
final time t_f is a variable as well (GPOPS' free final time: t = t_f (s_k + (tau + 1)(s_k+1 - s_k)/2)).
Constraints: the collocation defects (Eq. 11) on every interval; continuity of the state
between intervals, each interval's end state by Gauss quadrature (Eq. 12); path constraints at
the LG points (Eq. 14); for a stopping manifold Delta(x(t_f)) = 0 and Delta >= 0 at the LG points
(the first crossing).  Jacobians by forward differences of the vectorized constraint function.

Optional *check points* (``path_checks``, per interval): the path constraints are imposed in
addition at the N + 1 midpoints between consecutive entries of (-1, tau_1, ..., tau_N, 1) and at
the interval's end, on its state and control polynomials (Eqs. 7-8).  Eq. (14) holds the bounds only at
the LG points; an arc that rides a bound (the load factor of the SUGV optimum) overshoots it
between them, and these rows are what a dense re-simulation sees.  They are appended after all
other inequality rows.  The last interval's end, t_f, is left out where a path constraint
there repeats a terminal equality (:func:`sqpglide.ocp.verify.repeated_at_final_time`): the two
rows would be active together with the same gradient.
"""
from __future__ import annotations

import numpy as np

from ..ocp.lowering import boundary_rows, interior_rows
from ..ocp.verify import repeated_at_final_time
from ..ocp.problem import OCP
from .layout import LGLayout, build_layout
from .legendre_gauss import lagrange_interp_matrix, lg_collocation


def check_matrices(c: dict, end: bool = True) -> dict:
    """Check points of one interval (the midpoints between consecutive entries of
    (-1, tau_1..tau_N, 1), and its end tau = 1 unless ``end`` is False) and the interpolation
    matrices of its state and control polynomials there: ``tau`` (N+2 or N+1,), ``Lx`` (., N+1)
    on (x_start, X_1..X_N), ``Lu`` (., N) on U."""
    ext = np.r_[-1.0, c["tau"], 1.0]
    tau = 0.5 * (ext[:-1] + ext[1:])
    if end:
        tau = np.r_[tau, 1.0]
    Lu = lagrange_interp_matrix(c["tau"], tau) if c["tau"].size > 1 else np.ones((tau.size, 1))
    return {"tau": tau, "Lx": lagrange_interp_matrix(c["support"], tau), "Lu": Lu}


def path_rows(ocp: OCP, X, U, t, margins=None) -> list:
    """Scaled path-constraint rows at the points (X, U, t), >= 0 when satisfied: per
    constraint (v - lower)/scale then (upper - v)/scale, finite bounds only (Eq. 14), each less
    its ``margins[q]`` (a back-off in units of the constraint's scale; default none)."""
    return bound_rows(ocp, [pc.fun(X, U, t) for pc in ocp.path], margins)


def bound_rows(ocp: OCP, values, margins=None) -> list:
    """:func:`path_rows` from the path functions' values (one array per constraint)."""
    rows = []
    for q, (pc, v) in enumerate(zip(ocp.path, values)):
        m = 0.0 if margins is None else float(margins[q])
        if np.isfinite(pc.lower):
            rows.append((v - pc.lower) / pc.scale - m)
        if np.isfinite(pc.upper):
            rows.append((pc.upper - v) / pc.scale - m)
    return rows


def _margins(margins, n_intervals: int, n_path: int) -> np.ndarray:
    """Validated per-interval back-offs of the path constraints, (n_intervals, n_path) >= 0."""
    if margins is None:
        return np.zeros((n_intervals, n_path))
    m = np.asarray(margins, dtype=float)
    if m.shape != (n_intervals, n_path) or not np.all(np.isfinite(m)) or np.any(m < 0):
        raise ValueError(f"path_margins: finite values >= 0, one row per interval and one column per path "
                         f"constraint ({n_intervals} x {n_path}), got shape {m.shape}")
    return m


def interior_fractions(ocp: OCP) -> np.ndarray:
    """The interior times of ``ocp`` (``OCP.interior_times``) as fractions of its fixed t_f."""
    return np.asarray(ocp.interior_times, dtype=float) / float(ocp.t_max)


def interior_intervals(ocp: OCP, mesh_fractions) -> np.ndarray:
    """The intervals whose start state is the state at each interior time (each time must be a
    mesh point: :func:`sqpglide.collocation.solve.solve_collocation` puts it there)."""
    fr = interior_fractions(ocp)
    s = np.asarray(mesh_fractions, dtype=float)
    k = np.searchsorted(s, fr - 1e-12)
    k = np.minimum(k, s.size - 1)
    if fr.size and not np.allclose(s[k], fr, rtol=0.0, atol=1e-12):
        missing = [float(t) for t, hit in zip(ocp.interior_times, np.isclose(s[k], fr, rtol=0.0, atol=1e-12))
                   if not hit]
        raise ValueError(f"mesh_fractions: the interior times {missing} are not mesh points")
    return k.astype(int)


class LGTranscription:
    def __init__(self, ocp: OCP, mesh_fractions, degrees, t_guess: float | None = None, fd_step: float = 1e-7,
                 path_checks=False, path_margins=None):
        s = np.asarray(mesh_fractions, dtype=float)
        if s.ndim != 1 or s.size < 2 or s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
            raise ValueError("mesh_fractions: increasing values from 0 to 1")
        degrees = list(np.broadcast_to(np.asarray(degrees, dtype=int), (s.size - 1,)))
        if min(degrees) < 1:
            raise ValueError("degrees: at least one LG point per interval")
        self.ocp, self.s, self.degrees = ocp, s, degrees
        self.free_time = ocp.stop is not None or ocp.free_final_time
        self.t_guess = ocp.final_time_guess() if t_guess is None else float(t_guess)
        self.bnd = boundary_rows(ocp)
        #: the interior-time constraints' rows, after the boundary rows
        self.inner = interior_rows(ocp)
        self.colloc = [lg_collocation(N) for N in degrees]
        self.fd_step = fd_step
        checks = np.asarray(path_checks, dtype=bool)
        if checks.ndim > 1 or checks.size not in (1, s.size - 1):
            raise ValueError(f"path_checks: one flag for all intervals or one per interval ({s.size - 1}), "
                             f"got {checks.size}")
        checks = np.broadcast_to(checks.ravel(), (s.size - 1,))
        self.path_checks = [bool(c) for c in checks] if ocp.path else [False] * (s.size - 1)
        last = s.size - 2
        end = not (self.path_checks[last] and repeated_at_final_time(ocp))
        self.checks = [check_matrices(c, end=end or k < last) if on else None
                       for k, (c, on) in enumerate(zip(self.colloc, self.path_checks))]
        self.path_margins = _margins(path_margins, s.size - 1, len(ocp.path))
        self.layout: LGLayout = build_layout(
            ocp, degrees, [0 if c is None else c["tau"].size for c in self.checks], self.free_time,
            (self.bnd.m_eq, self.bnd.m_ineq), (self.inner.m_eq, self.inner.m_ineq))
        self.i_tf, self.n_var = self.layout.i_tf, self.layout.n_var
        self.interior_intervals = interior_intervals(ocp, s)
        #: the columns of the states at the interior times, (J, n_x)
        self.interior_cols = self.layout.start_cols[self.interior_intervals]
        self._cache = None

    @property
    def n_check_points(self) -> int:
        return int(sum(c["tau"].size for c in self.checks if c is not None))

    def check_points(self, z, parts=None):
        """States, controls and times at the check points of all checked intervals, stacked
        (interval order), and the interval of each: (X, U, t, k)."""
        ocp = self.ocp
        parts = self.unpack(z) if parts is None else parts
        tf = self.t_f(z)
        Xs, Us, ts, ks = [np.zeros((0, ocp.n_x))], [np.zeros((0, ocp.n_u))], [np.zeros(0)], [np.zeros(0, int)]
        for k, ch in enumerate(self.checks):
            if ch is None:
                continue
            x0, X, U, _, dt = parts[k]
            Xs.append(ch["Lx"] @ np.vstack([x0, X]))
            Us.append(ch["Lu"] @ U)
            ts.append(tf * self.s[k] + (ch["tau"] + 1) * dt / 2)
            ks.append(np.full(ch["tau"].size, k))
        return np.vstack(Xs), np.vstack(Us), np.concatenate(ts), np.concatenate(ks)

    # -- variables --------------------------------------------------------------
    def t_f(self, z) -> float:
        """The final time of the NLP point z (s)."""
        return float(z[self.i_tf] * self.ocp.t_max) if self.free_time else float(self.ocp.t_max)

    def initial_state(self, z) -> np.ndarray:
        """x(0) at z: ``ocp.x0`` with its free components from z."""
        lay = self.layout
        x = self.ocp.x0.copy()
        x[lay.x0_free] = np.asarray(z, dtype=float)[lay.x0_cols] * self.ocp.x_scale[lay.x0_free]
        return x

    def interval_of(self, t, z) -> np.ndarray:
        """The mesh interval of each time t (s) for the NLP point z (clipped to the mesh)."""
        k = np.searchsorted(self.s * self.t_f(z), t, side="right") - 1
        return np.clip(k, 0, len(self.degrees) - 1)

    def points(self, z) -> dict:
        """All collocation points, stacked interval by interval (the layout's point order):
        states ``X`` (M, n_x) and controls ``U`` (M, n_u) unscaled, times ``t`` (M,), their
        interval's length ``dt`` (M,, s) and fraction ``ds`` of t_f, quadrature weights ``w``."""
        lay, ocp = self.layout, self.ocp
        tf = self.t_f(z)
        ds = np.diff(self.s)[lay.interval]
        tau = np.concatenate([c["tau"] for c in self.colloc])
        return {"X": z[lay.xcol] * ocp.x_scale, "U": z[lay.ucol] * ocp.u_scale,
                "t": tf * (self.s[lay.interval] + (tau + 1) * ds / 2), "dt": ds * tf, "ds": ds,
                "w": np.concatenate([c["w"] for c in self.colloc])}

    def unpack(self, z):
        """Per interval: (start state, X (N, nx), U (N, nu), times (N,), dt)."""
        ocp, lay = self.ocp, self.layout
        tf = self.t_f(z)
        out = []
        for k, c in enumerate(self.colloc):
            pts = lay.interval_points(k)
            x0 = self.initial_state(z) if k == 0 else z[lay.start_cols[k]] * ocp.x_scale
            X = z[lay.xcol[pts]] * ocp.x_scale
            U = z[lay.ucol[pts]] * ocp.u_scale
            dt = (self.s[k + 1] - self.s[k]) * tf
            t = tf * self.s[k] + (c["tau"] + 1) * dt / 2
            out.append((x0, X, U, t, dt))
        return out

    def objective_value(self, z) -> float:
        """The NLP's objective at z in the OCP's units (not divided by ``objective_scale``): the
        objective at (x_f, t_f), plus the interior-time cost."""
        return self.evaluate(z)["J"]

    def interior_states(self, z) -> np.ndarray:
        """The states at the interior times (``OCP.interior_times``): the start states of the
        intervals they begin, (J, n_x)."""
        return z[self.interior_cols] * self.ocp.x_scale

    def bounds(self):
        lo = np.full(self.n_var, -np.inf)
        hi = np.full(self.n_var, np.inf)
        ocp, lay = self.ocp, self.layout
        lo[lay.ucol] = ocp.u_lower / ocp.u_scale
        hi[lay.ucol] = ocp.u_upper / ocp.u_scale
        lo[lay.x0_cols] = ocp.x0_lower[lay.x0_free] / ocp.x_scale[lay.x0_free]
        hi[lay.x0_cols] = ocp.x0_upper[lay.x0_free] / ocp.x_scale[lay.x0_free]
        if self.free_time:
            lo[self.i_tf], hi[self.i_tf] = 1e-3, 1.0
            if ocp.free_final_time:
                lo[self.i_tf] = max(ocp.final_time[0] / ocp.t_max, 1e-3)
        return [
            (None if not np.isfinite(a) else float(a), None if not np.isfinite(b) else float(b))
            for a, b in zip(lo, hi)
        ]

    def initial_guess(self, u_const=None, t_f=None, control=None):
        """States from one forward RK4 pass, t_f as given (or t_guess); controls held at
        ``u_const`` (default: mid-box), or ``control(t)`` -> (n,) or (n, n_u), e.g. the control
        of a CVP solution (clipped to the box)."""
        ocp = self.ocp
        u = np.asarray(ocp.default_control() if u_const is None else u_const, dtype=float)

        def u_at(t):
            if control is None:
                return np.tile(u, (np.size(t), 1))
            return np.clip(
                np.asarray(control(t), dtype=float).reshape(np.size(t), ocp.n_u), ocp.u_lower, ocp.u_upper
            )

        tf = self.t_guess if t_f is None else float(t_f)
        z = np.zeros(self.n_var)
        if self.free_time:
            z[self.i_tf] = tf / ocp.t_max
        lay = self.layout
        z[lay.x0_cols] = ocp.x0[lay.x0_free] / ocp.x_scale[lay.x0_free]
        n = 2000
        h = tf / n
        X = ocp.integrate(ocp.x0[None], np.zeros(1), np.array([h]), np.array([n]),
                          u_at(0.5 * h * np.arange(2 * n + 1))[None])[0]
        tgrid = h * np.arange(n + 1)

        def states(ts):
            return np.stack([np.interp(ts, tgrid, X[:, i]) for i in range(ocp.n_x)], axis=1)
        # the point times in the same arithmetic as unpack (the refinement that follows is
        # sensitive to the last bit of the initial guess)
        tau = np.concatenate([c["tau"] for c in self.colloc])
        dt = ((self.s[1:] - self.s[:-1]) * tf)[lay.interval]
        t = tf * self.s[lay.interval] + (tau + 1) * dt / 2
        z[lay.xcol] = states(t) / ocp.x_scale
        z[lay.ucol] = u_at(t) / ocp.u_scale
        if lay.n_intervals > 1:
            z[lay.start_cols[1:]] = states(tf * self.s[1:-1]) / ocp.x_scale
        return z

    # -- NLP ----------------------------------------------------------------------
    def evaluate(self, z):
        """The NLP's objective and constraint rows at z (Eqs 11, 12, 14 and the stop): the
        dynamics, path and stop functions are evaluated once on all LG points, then cut into
        the rows of each interval in the layout's order."""
        z = np.asarray(z, dtype=float)
        if self._cache is not None and np.array_equal(self._cache[0], z):
            return self._cache[1]
        ocp = self.ocp
        parts = self.unpack(z)
        first = self.layout.first_point
        X_all = np.concatenate([p[1] for p in parts])
        U_all = np.concatenate([p[2] for p in parts])
        t_all = np.concatenate([p[3] for p in parts])
        F_all = ocp.dynamics(X_all, U_all, t_all)
        V_all = [pc.fun(X_all, U_all, t_all) for pc in ocp.path]
        H_all = ocp.stop(X_all) / ocp.stop_scale if ocp.stop is not None else None
        ceq, cin = [], []
        xf = None
        for k, ((x0, X, U, t, dt), c) in enumerate(zip(parts, self.colloc)):
            sl = slice(first[k], first[k] + X.shape[0])
            F = F_all[sl]
            S = np.vstack([x0, X])
            defect = c["D"] @ S - dt / 2 * F                            # (11)
            ceq.append((defect / ocp.x_scale).ravel())
            x_end = x0 + dt / 2 * (c["w"] @ F)                           # (12)
            if k + 1 < len(parts):
                ceq.append((parts[k + 1][0] - x_end) / ocp.x_scale)
            else:
                xf = x_end
            cin += bound_rows(ocp, [v[sl] for v in V_all], self.path_margins[k])   # (14)
            if H_all is not None:
                cin.append(H_all[sl])
        if self.n_check_points:
            Xc, Uc, tc, kc = self.check_points(z, parts)
            for k in np.unique(kc):
                sel = kc == k
                cin += path_rows(ocp, Xc[sel], Uc[sel], tc[sel], self.path_margins[k])
        tf = self.t_f(z)
        if ocp.stop is not None:
            ceq.append(np.atleast_1d(ocp.stop(xf) / ocp.stop_scale))
        x0 = parts[0][0]
        beq, bin_ = self.bnd.rows(x0, xf, tf)
        ieq, iin = self.inner.rows(self.interior_states(z)) if self.inner.constraints else (beq[:0], bin_[:0])
        ceq += [beq, ieq]
        cin += [bin_, iin]
        J = float(ocp.objective(xf, tf))
        if ocp.interior_cost is not None:
            J += float(ocp.interior_cost(self.interior_states(z)))
        out = {"f": J / ocp.objective_scale, "J": J, "ceq": np.concatenate(ceq),
               "cin": np.concatenate(cin), "x_f": xf, "t_f": tf, "x_0": x0}
        self._cache = (z.copy(), out)
        return out

    def jacobian(self, z):
        z = np.asarray(z, dtype=float)
        base = self.evaluate(z)
        h = self.fd_step * np.maximum(1.0, np.abs(z))
        g = np.empty(self.n_var)
        Je = np.empty((base["ceq"].size, self.n_var))
        Ji = np.empty((base["cin"].size, self.n_var))
        for j in range(self.n_var):
            zp = z.copy()
            zp[j] += h[j]
            self._cache = None
            e = self.evaluate(zp)
            g[j] = (e["f"] - base["f"]) / h[j]
            Je[:, j] = (e["ceq"] - base["ceq"]) / h[j]
            Ji[:, j] = (e["cin"] - base["cin"]) / h[j]
        self._cache = (z.copy(), base)
        return g, Je, Ji

    def nlp(self) -> dict:
        cache = {}

        def jac(z):
            key = z.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = self.jacobian(z)
            return cache[key]
        cons = [{"type": "eq", "fun": lambda z: self.evaluate(z)["ceq"], "jac": lambda z: jac(z)[1]}]
        if self.evaluate(self.initial_guess())["cin"].size:
            cons.append(
                {"type": "ineq", "fun": lambda z: self.evaluate(z)["cin"], "jac": lambda z: jac(z)[2]}
            )
        return {"fun": lambda z: self.evaluate(z)["f"], "jac": lambda z: jac(z)[0], "bounds": self.bounds(),
                "constraints": cons}
