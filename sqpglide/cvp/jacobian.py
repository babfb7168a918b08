"""The CVP NLP's first derivatives, interval by interval: by structured forward differences
(:class:`DifferenceAssembly`, the thesis' choice and the default) or exactly
(:class:`TangentAssembly`, ``CVPOptions.sensitivities="exact"``).

Both fill the same objects: the objective gradient, the constraint Jacobians and, per shooting
interval, its :class:`~sqpglide.sqp.hessian.Element` share (the variables its integration depends
on and the rows it moves).  They differ in how a row's derivative along one variable is
obtained; :class:`JacobianAssembly` declares those hooks and does the bookkeeping once.

* Differences: every variable of an interval perturbs its start state or its half-step controls,
  the interval is integrated again (all of them in one batched call), and each row is differenced.
* Exact: the tangent flights (the derivative of the RK4 recursion itself, the discrete
  variational equations, :mod:`sqpglide.ocp.tangents`) give each row's derivative through the
  row's own linearization: the continuity rows read the tangent end state; the stop (Eqs.
  4.31-4.34) is the root tau of Delta(H(tau)) = 0 on the cubic Hermite interpolant H of the
  crossing step, so by the implicit function theorem dtau = -Delta_x dH / (Delta_x H_tau) with
  dH the interpolant of the tangent states and of the tangent derivatives (df = f_x dx + f_u du)
  and x_f, u_f, t_s following; the path rows are the path functions' directional derivatives at
  their samples (the samples after the stop at the stopping state's tangent); the ends' functions
  (objective, boundary rows) by their Jacobian at (x_0, x_f, t_s).  The PCHIP control map's
  derivative is exact in both (:func:`sqpglide.cvp.interpolation.slope_jacobian`, one-sided at a
  kink on the branch in use).
"""
from __future__ import annotations

import numpy as np

from ..ocp.differences import central_differences
from ..ocp.hermite import hermite_basis, hermite_basis_slope, step_quadratic, step_quadratic_slope
from ..ocp.tangents import Tangents
from ..sqp.hessian import Element


def element(variables, grad, rows, piece=None) -> Element:
    """One interval's :class:`Element` from its gradient share and its (rows, block) lists."""
    def stack(parts, k):
        if not parts:
            return np.zeros(0, dtype=int), np.zeros((0, k))
        return np.concatenate([r for r, _ in parts]), np.vstack([b for _, b in parts])
    eq_rows, jac_eq = stack(rows["eq"], variables.size)
    ineq_rows, jac_ineq = stack(rows["ineq"], variables.size)
    return Element(variables, grad, eq_rows, jac_eq, ineq_rows, jac_ineq, piece)


class JacobianAssembly:
    """The Jacobian of one point under assembly: ``g``, ``Je``, ``Ji`` (the whole NLP's) and, per
    interval, its :class:`Element` share.  ``base``: the transcription's evaluation at the point.

    A subclass supplies the derivative blocks, each (rows, variables of the interval):
    :meth:`continuity_block`, :meth:`ends` (the ends' functions and the stop's clip),
    :meth:`sample_block`, :meth:`later_block`, :meth:`stop_block`.  ``flights`` is what the
    subclass integrated for the interval (perturbed flights or tangent flights)."""

    def __init__(self, tr, base: dict):
        self.tr, self.base = tr, base
        self.lay = tr.layout
        self.g = np.zeros(tr.n_var)
        self.Je = np.zeros((tr.m_eq, tr.n_var))
        self.Ji = np.zeros((tr.m_ineq, tr.n_var))

    # -- bookkeeping ----------------------------------------------------------------------
    def continuity_identity(self) -> None:
        """The analytic part: d(continuity_j)/d(S_{j+1}) = I (scaled)."""
        for j in range(self.tr.M - 1):
            self.Je[self.lay.continuity_rows[j], self.lay.scol[j + 1]] = 1.0

    def add(self, kind: str, rows, vs, block, el) -> None:
        """Add ``block`` (rows, vs) to J_eq or J_ineq and to the element's rows."""
        J = self.Je if kind == "eq" else self.Ji
        J[np.ix_(rows, vs)] += block
        el[kind].append((np.asarray(rows), block))

    def add_terminal(self, vs, d, el) -> None:
        """The ends' functions' derivatives ``d`` (variables, 1 + m_beq + m_bineq): objective
        gradient, boundary rows."""
        self.g[vs] += d[:, 0]
        nbe = self.tr.bnd.m_eq
        for rows, block, kind in ((self.lay.boundary_eq_rows, d[:, 1:1 + nbe].T, "eq"),
                                  (self.lay.boundary_ineq_rows, d[:, 1 + nbe:].T, "ineq")):
            if rows.size:
                self.add(kind, rows, vs, block, el)

    def interval(self, j: int, iv, vs, flights, x0s, piece) -> Element:
        """Every row interval j's variables ``vs`` move; ``x0s``: what the subclass needs of their
        initial states (the first interval's perturbed or tangent ones)."""
        tr, base = self.tr, self.base
        g_before = self.g[vs].copy()
        el = {"eq": [], "ineq": []}
        if j < tr.M - 1:
            self.add("eq", self.lay.continuity_rows[j], vs, self.continuity_block(j, vs, flights), el)
        clip = self.ends(j, iv, vs, flights, x0s, el)
        rows = self.lay.interval_path_rows(j)
        own = self.sample_block(j, iv, vs, flights, clip)
        self.Ji[rows, vs] += own
        el["ineq"].append((np.arange(rows.start, rows.stop), own))
        if j == base["j_s"] and base["stopped"]:
            for jj in range(j + 1, tr.M):
                rows = self.lay.interval_path_rows(jj)
                later = self.later_block(jj, vs, clip)
                self.Ji[rows, vs] += later
                el["ineq"].append((np.arange(rows.start, rows.stop), later))
        if j == tr.M - 1 and tr.ocp.stop is not None:
            block = self.stop_block(vs, flights)
            self.Ji[self.lay.stop_row, vs] += block
            el["ineq"].append((np.array([self.lay.stop_row]), block[None]))
        return element(np.asarray(vs), self.g[vs] - g_before, el, piece)

    def interior(self, z, h) -> Element:
        """The element of what reads the states at the interior times: the interior-time
        cost's gradient and the interior-time constraints' rows in the shooting states there
        (central differences with steps ``h``; neither needs an integration)."""
        tr, lay = self.tr, self.lay
        cols = tr.interior_cols.ravel()
        grad = central_differences(tr.interior_cost, z, cols, h[cols]) / tr.ocp.objective_scale
        self.g[cols] += grad
        el = {"eq": [], "ineq": []}
        if tr.inner.constraints:
            D = central_differences(lambda v: np.r_[tr.interior_rows(v)], z, cols, h[cols])
            m_e = tr.inner.m_eq
            for kind, rows, block in (("eq", lay.interior_eq_rows, D[:m_e]), ("ineq", lay.interior_ineq_rows,
                                                                             D[m_e:])):
                if rows.size:
                    self.add(kind, rows, cols, block, el)
        return element(cols, grad, el)

    # -- hooks ---------------------------------------------------------------------------
    def continuity_block(self, j, vs, flights) -> np.ndarray:
        raise NotImplementedError

    def ends(self, j, iv, vs, flights, x0s, el):
        raise NotImplementedError

    def sample_block(self, j, iv, vs, flights, clip) -> np.ndarray:
        raise NotImplementedError

    def later_block(self, jj, vs, clip) -> np.ndarray:
        raise NotImplementedError

    def stop_block(self, vs, flights) -> np.ndarray:
        raise NotImplementedError


class DifferenceAssembly(JacobianAssembly):
    """Forward differences: ``flights`` are the perturbed (X, u) of the interval's variables,
    ``h`` the steps, ``x0s`` the perturbed initial states of the first interval."""

    def __init__(self, tr, base: dict, h: np.ndarray):
        super().__init__(tr, base)
        self.h = h

    def interval(self, j: int, iv, vs, flights, x0s, piece) -> Element:
        if j > 0:
            x0s = np.repeat(self.base["x_0"][None], vs.size, 0)
        return super().interval(j, iv, vs, flights, x0s, piece)

    def continuity_block(self, j, vs, flights) -> np.ndarray:
        """Continuity row j: the interval's end state against the next shooting state."""
        tr, dyn = self.tr, self.tr.dyn
        X, _ = flights
        dend = (X[:, -1][:, dyn] - self.base["X"][j][0, -1, dyn]) / tr.ocp.x_scale[dyn]
        return -(dend / self.h[vs][:, None]).T

    def terminal(self, vs, x0s, xfs, tfs, el) -> None:
        """Objective and boundary rows of perturbed ends."""
        d = (self.tr.terminal(x0s, xfs, tfs) - self.base["terminal"][None]) / self.h[vs][:, None]
        self.add_terminal(vs, d, el)

    def ends(self, j, iv, vs, flights, x0s, el):
        """The objective and the boundary rows as far as interval j moves them; returns the
        clip of its samples (the perturbed stop in the stop's interval)."""
        tr, base = self.tr, self.base
        X, u = flights
        offset = base["offsets"][j][None]
        if j == base["j_s"]:
            if base["stopped"]:
                _, t_s, xf, uf, _ = tr.stop_crossing(iv, X, u)
            else:           # no stop: the final state of the last interval
                t_s, xf, uf = np.full(vs.size, tr.ocp.t_max), X[:, -1], None
            xf_full = xf.copy()
            if tr.quad.size:
                xf_full[:, tr.quad] += offset
            self.terminal(vs, x0s, xf_full, t_s, el)
            return (t_s, xf_full, uf) if base["stopped"] else None
        # the ends see interval j < j_s through the quadrature states, and interval 0 through
        # the free initial states
        quad_seen = j < base["j_s"] and tr.quad.size
        if quad_seen or (j == 0 and tr.free0.size):
            xfp = np.repeat(base["x_f"][None], vs.size, 0)
            if quad_seen:
                xfp[:, tr.quad] += X[:, -1][:, tr.quad] - base["quad_inc"][j][None]
            self.terminal(vs, x0s, xfp, np.full(vs.size, base["t_s"]), el)
        return (np.full(vs.size, base["t_s"]), np.repeat(base["x_f"][None], vs.size, 0),
                np.repeat(base["u_f"][None], vs.size, 0))

    def sample_block(self, j, iv, vs, flights, clip) -> np.ndarray:
        """Interval j's own path rows.  A row of an interval after the stop also depends,
        through the stopping state, on the variables of the stop's interval (``later_block``)."""
        base, rows = self.base, self.lay.interval_path_rows(j)
        X, u = flights
        vals = self.tr.sample_values(iv, X, u, clip, np.repeat(base["offsets"][j][None], vs.size, 0))
        return ((vals - base["cin"][rows][None]) / self.h[vs][:, None]).T

    def later_block(self, jj, vs, clip) -> np.ndarray:
        """The clipped rows of interval jj after the stop follow the stopping state."""
        tr, base = self.tr, self.base
        rows = self.lay.interval_path_rows(jj)
        vals = tr.sample_values(tr.intervals[jj], np.repeat(base["X"][jj], vs.size, 0),
                                np.repeat(base["u"][jj], vs.size, 0), clip,
                                np.repeat(base["offsets"][jj][None], vs.size, 0))
        return ((vals - base["cin"][rows][None]) / self.h[vs][:, None]).T

    def stop_block(self, vs, flights) -> np.ndarray:
        """The row asking for the stop within the horizon (the last interval's end)."""
        ocp, r = self.tr.ocp, self.lay.stop_row
        X, _ = flights
        dv = -ocp.stop(X[:, -1]) / ocp.stop_scale
        return (dv - self.base["cin"][r]) / self.h[vs]


class TangentAssembly(JacobianAssembly):
    """Exact first derivatives: ``flights`` are the tangent flights (dX (D, n + 1, n_x),
    du (D, 2n + 1, n_u)) of the interval's D variables (per unit of each scaled variable),
    ``x0s`` their initial-state tangents (D, n_x); ``tangents`` the problem's directional
    derivatives (:class:`sqpglide.ocp.tangents.Tangents`)."""

    def __init__(self, tr, base: dict, tangents: Tangents, ends_jacobian: np.ndarray):
        super().__init__(tr, base)
        self.tangents = tangents
        #: the ends' functions' Jacobian at (x_0, x_f, t_s): (1 + m_b, 2 n_x + 1)
        self.T = ends_jacobian

    def continuity_block(self, j, vs, flights) -> np.ndarray:
        dX, _ = flights
        dyn = self.tr.dyn
        return -(dX[:, -1][:, dyn] / self.tr.ocp.x_scale[dyn]).T

    def terminal(self, vs, dx0, dxf, dtf, el) -> None:
        nx = self.tr.ocp.n_x
        T = self.T
        d = dx0 @ T[:, :nx].T + dxf @ T[:, nx:2 * nx].T + dtf[:, None] * T[:, 2 * nx][None]
        self.add_terminal(vs, d, el)

    def ends(self, j, iv, vs, flights, x0s, el):
        """As :meth:`DifferenceAssembly.ends`, by the tangents; returns the clip (the base stop)
        and its tangent (dt_s, dx_f, du_f) in the stop's interval, else no tangent."""
        tr, base = self.tr, self.base
        dX, du = flights
        D = vs.size
        dx0 = x0s if j == 0 else np.zeros((D, tr.ocp.n_x))
        clip = (base["t_s"], base["x_f"], base["u_f"])
        if j == base["j_s"]:
            if base["stopped"]:
                dts, dxf, duf = self.stop_tangent(j, iv, dX, du)
            else:
                dts, dxf, duf = np.zeros(D), dX[:, -1], None
            self.terminal(vs, dx0, dxf, dts, el)
            return (clip, (dts, dxf, duf)) if base["stopped"] else None
        quad_seen = j < base["j_s"] and tr.quad.size
        if quad_seen or (j == 0 and tr.free0.size):
            dxf = np.zeros((D, tr.ocp.n_x))
            if quad_seen:
                dxf[:, tr.quad] = dX[:, -1][:, tr.quad]
            self.terminal(vs, dx0, dxf, np.zeros(D), el)
        return (clip, None)

    def stop_tangent(self, j, iv, dX, du):
        """(dt_s, dx_f, du_f) of the stop (Eqs. 4.31-4.34) in interval j along the tangent
        flights: the implicit function theorem on Delta(H(tau)) = 0, H the cubic Hermite
        interpolant (4.54-4.57) of the crossing step (see the module docstring)."""
        tr, base, tg = self.tr, self.base, self.tangents
        X, u = base["X"][j][0], base["u"][j][0]
        k, tau = base["stop_step"]
        t0 = iv.T0 + k * iv.dt
        u0, um, u1 = u[2 * k], u[2 * k + 1], u[2 * k + 2]
        f0 = tr.ocp.dynamics(X[k][None], u0[None], np.array([t0]))[0]
        f1 = tr.ocp.dynamics(X[k + 1][None], u1[None], np.array([t0 + iv.dt]))[0]
        df0 = tg.dynamics(X[k], u0, t0, dX[:, k], du[:, 2 * k])
        df1 = tg.dynamics(X[k + 1], u1, t0 + iv.dt, dX[:, k + 1], du[:, 2 * k + 2])
        b0, b1, bt0, bt1 = hermite_basis(tau)
        h = iv.dt
        xf = b0 * X[k] + b1 * X[k + 1] + h * (bt0 * f0 + bt1 * f1)
        dH = b0 * dX[:, k] + b1 * dX[:, k + 1] + h * (bt0 * df0 + bt1 * df1)
        s0, s1, st0, st1 = hermite_basis_slope(tau)
        H_tau = s0 * X[k] + s1 * X[k + 1] + h * (st0 * f0 + st1 * f1)
        slope = float(tg.stop(xf, H_tau))
        dtau = -tg.stop(np.broadcast_to(xf, dH.shape), dH) / slope
        dxf = dH + dtau[:, None] * H_tau[None]
        duf = (step_quadratic(du[:, 2 * k], du[:, 2 * k + 1], du[:, 2 * k + 2], tau)
               + dtau[:, None] * step_quadratic_slope(u0, um, u1, tau)[None])
        return h * dtau, dxf, duf

    def sample_tangents(self, iv, X, u, dX, du, clip, dclip):
        """The tangents (D, m, n_x), (D, m, n_u) of interval ``iv``'s sample states and controls
        (:meth:`CVPTranscription.sample_points`) along the tangent flights dX, du; the samples
        after the stop follow the stopping state's tangent ``dclip``."""
        tg = self.tangents
        ks = iv.samples
        dxs, dus = dX[:, ks], du[:, 2 * ks]
        ts = iv.T0 + ks * iv.dt
        if iv.between_k.size:
            k, tau = iv.between_k, iv.between_tau
            t0 = iv.T0 + k * iv.dt
            df0 = tg.dynamics(X[k], u[2 * k], t0, dX[:, k], du[:, 2 * k])
            df1 = tg.dynamics(X[k + 1], u[2 * k + 2], t0 + iv.dt, dX[:, k + 1], du[:, 2 * k + 2])
            b0, b1, bt0, bt1 = (c[:, None] for c in hermite_basis(tau))
            dxb = b0 * dX[:, k] + b1 * dX[:, k + 1] + iv.dt * (bt0 * df0 + bt1 * df1)
            dub = step_quadratic(du[:, 2 * k], du[:, 2 * k + 1], du[:, 2 * k + 2], tau[:, None])
            dxs, dus = np.concatenate([dxs, dxb], axis=1), np.concatenate([dus, dub], axis=1)
            ts = np.r_[ts, iv.T0 + (k + tau) * iv.dt]
        if clip is not None:
            late = (ts > clip[0])[None, :, None]
            _, dxf, duf = dclip if dclip is not None else (None, None, None)
            dxs = np.where(late, 0.0 if dxf is None else dxf[:, None, :], dxs)
            dus = np.where(late, 0.0 if duf is None else duf[:, None, :], dus)
        return dxs, dus

    def path_block(self, iv, j, vs, dX, du, clip, dclip) -> np.ndarray:
        """Interval ``iv``'s path rows' derivatives (rows, D) along tangent flights."""
        tr, base = self.tr, self.base
        X, u = base["X"][j], base["u"][j]
        one = None if clip is None else (np.array([clip[0]]), clip[1][None], clip[2][None])
        xs, us, ts = tr.sample_points(iv, X, u, one, base["offsets"][j][None])
        dxs, dus = self.sample_tangents(iv, X[0], u[0], dX, du, clip, dclip)
        D = vs.size
        vals = {}

        def row(k, lohi):
            pc = tr.ocp.path[k]
            if k not in vals:
                vals[k] = self.tangents.path(k, xs, us, ts, dxs, dus)
            return (vals[k] if lohi == "lo" else -vals[k]) / pc.scale
        return tr.stack_rows(iv, D, row).T

    def sample_block(self, j, iv, vs, flights, clip) -> np.ndarray:
        dX, du = flights
        base_clip, dclip = clip if clip is not None else (None, None)
        return self.path_block(iv, j, vs, dX, du, base_clip, dclip)

    def later_block(self, jj, vs, clip) -> np.ndarray:
        base_clip, dclip = clip
        iv = self.tr.intervals[jj]
        D = vs.size
        dX = np.zeros((D, iv.n + 1, self.tr.ocp.n_x))
        du = np.zeros((D, 2 * iv.n + 1, self.tr.ocp.n_u))
        return self.path_block(iv, jj, vs, dX, du, base_clip, dclip)

    def stop_block(self, vs, flights) -> np.ndarray:
        dX, _ = flights
        ocp = self.tr.ocp
        x_end = self.base["X"][-1][0, -1]
        return -self.tangents.stop(np.broadcast_to(x_end, dX[:, -1].shape), dX[:, -1]) / ocp.stop_scale


def ends_jacobian(tr, base: dict, tangents: Tangents) -> np.ndarray:
    """The Jacobian (1 + m_b, 2 n_x + 1) of the ends' functions (the scaled objective, the
    boundary rows) in (x_0, x_f, t_s) at the base point: by complex step where they are
    complex-safe (checked once per transcription, :meth:`Tangents.ends_rule`), else central
    differences."""
    nx = tr.ocp.n_x

    def fun(x0, xf, tf):
        return tr.ends_values(x0, xf, tf)
    args = (np.asarray(base["x_0"], dtype=float), np.asarray(base["x_f"], dtype=float), float(base["t_s"]))
    rng = np.random.default_rng(1)
    dirs = (rng.standard_normal(nx) * tr.ocp.x_scale, rng.standard_normal(nx) * tr.ocp.x_scale,
            float(rng.standard_normal()) * tr.ocp.t_max)
    rule = tangents.ends_rule(fun, args, dirs)
    cols = []
    for a in range(2 * nx + 1):
        e = np.zeros(2 * nx + 1)
        e[a] = 1.0
        cols.append(rule(fun, args, (e[:nx], e[nx:2 * nx], float(e[-1]))))
    return np.column_stack(cols)
