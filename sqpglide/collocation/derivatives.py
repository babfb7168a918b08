"""Sparse first and second derivatives of the LG collocation NLP.

The NLP of :class:`~sqpglide.collocation.transcription.LGTranscription` is separable: every
nonlinear term is a function of one collocation point's (x_i, u_i, t_i) -- the dynamics
F_i = f(x_i, u_i, t_i) in the defects (Eq. 11) and in the Gauss quadrature of each interval's end
state (Eq. 12), and the path functions g(x_i, u_i, t_i) (Eq. 14) -- plus the terminal functions
of x_f.  So the Jacobian is assembled from per-point Jacobians of f and g, obtained by central
differences with one perturbation pair per state and control component applied to *all* points at
once (n_x + n_u vectorized evaluations for the whole mesh), and the Hessian of the Lagrangian
is a sum of small blocks, one per point in (x_i, u_i, t_f), obtained by second differences
of each point's multiplier-weighted sum of f and g (the free final time scales every F_i, so
it couples with every point; leaving that coupling out made the SCP crawl on the SUGV).  What
the Hessian leaves out: the curvature of the terminal objective and stop function in x_f (both
linear for the range problem).

Row and column order are those of ``LGTranscription.evaluate``; the dense forward-difference
``LGTranscription.jacobian`` is the reference they are tested against.
"""
from __future__ import annotations

import weakref

import numpy as np
import scipy.sparse as sp

from ..ocp.differences import central_differences


def point_layout(tr) -> dict:
    """Index maps of the collocation points (a view of ``tr.layout``): interval, position,
    column of x_i and u_i in z."""
    lay = tr.layout
    return {"k": lay.interval, "i": lay.index, "xcol": lay.xcol, "ucol": lay.ucol}


def _point_functions(ocp, X, U, t):
    """f and the path functions at every point: (M, nx) and (M, n_path)."""
    F = ocp.dynamics(X, U, t)
    G = np.stack([pc.fun(X, U, t) for pc in ocp.path], axis=1) if ocp.path else np.zeros((X.shape[0], 0))
    return F, G


def point_jacobians(tr, z, h: float = 1e-6):
    """Per-point derivatives w.r.t. the *scaled* point variables (x/x_scale, u/u_scale) and t,
    by central differences (each a vectorized evaluation over all points; error O(h^2), so
    that the linearized defects stay accurate to ~1e-10 -- the L1 merit sums thousands of rows).

    Returns F (M, nx), G (M, ng), JF (M, nx, nx+nu), JG (M, ng, nx+nu), Ft (M, nx), Gt (M, ng).
    """
    pts = tr.points(z)
    return _derivatives_at(tr.ocp, pts["X"], pts["U"], pts["t"], h)


def _derivatives_at(ocp, X, U, t, h: float = 1e-6):
    """f, g and their central-difference derivatives w.r.t. scaled (x, u) and t at the rows of
    (X, U, t): see :func:`point_jacobians`."""
    F, G = _point_functions(ocp, X, U, t)
    nx, nu = ocp.n_x, ocp.n_u
    M = X.shape[0]
    JF = np.empty((M, nx, nx + nu))
    JG = np.empty((M, G.shape[1], nx + nu))
    for j in range(nx + nu):
        Xp, Up, Xm, Um = X.copy(), U.copy(), X.copy(), U.copy()
        if j < nx:
            step = h * np.maximum(1.0, np.abs(X[:, j] / ocp.x_scale[j]))
            Xp[:, j] += step * ocp.x_scale[j]
            Xm[:, j] -= step * ocp.x_scale[j]
        else:
            step = h * np.maximum(1.0, np.abs(U[:, j - nx] / ocp.u_scale[j - nx]))
            Up[:, j - nx] += step * ocp.u_scale[j - nx]
            Um[:, j - nx] -= step * ocp.u_scale[j - nx]
        Fp, Gp = _point_functions(ocp, Xp, Up, t)
        Fm, Gm = _point_functions(ocp, Xm, Um, t)
        JF[:, :, j] = (Fp - Fm) / (2 * step[:, None])
        JG[:, :, j] = (Gp - Gm) / (2 * step[:, None])
    ht = h * np.maximum(1.0, np.abs(t))
    Fp, Gp = _point_functions(ocp, X, U, t + ht)
    Fm, Gm = _point_functions(ocp, X, U, t - ht)
    return F, G, JF, JG, (Fp - Fm) / (2 * ht[:, None]), (Gp - Gm) / (2 * ht[:, None])


def _stop_gradients(stop, X, h=1e-6):
    """Gradient of the (vectorized) stop function at every point, (M, nx), central differences
    with one perturbation pair per state component for all points at once."""
    G = np.empty_like(X)
    for j in range(X.shape[1]):
        step = h * np.maximum(1.0, np.abs(X[:, j]))
        Xp, Xm = X.copy(), X.copy()
        Xp[:, j] += step
        Xm[:, j] -= step
        G[:, j] = (stop(Xp) - stop(Xm)) / (2 * step)
    return G


def _grad_terminal(fun, xf, h=1e-6):
    g = np.empty(xf.size)
    for j in range(xf.size):
        s = h * max(1.0, abs(xf[j]))
        xp, xm = xf.copy(), xf.copy()
        xp[j] += s
        xm[j] -= s
        g[j] = (float(fun(xp)) - float(fun(xm))) / (2 * s)
    return g


#: the constant defect triplets of each live transcription (:func:`_defect_constant_triplets`)
_CONSTANT_TRIPLETS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _defect_constant_triplets(tr):
    """The differentiation-matrix entries of the defects (Eq. 11), which do not depend on z:
    row (p, s) has D_k[i, 0] on interval k's start state s and D_k[i, 1 + j] on LG state (j, s).
    Built once per transcription (every Jacobian of a solve needs them)."""
    if tr not in _CONSTANT_TRIPLETS:
        _CONSTANT_TRIPLETS[tr] = _constant_triplets(tr)
    return _CONSTANT_TRIPLETS[tr]


def _constant_triplets(tr):
    lay = tr.layout
    r, c, v = [], [], []
    for k in range(lay.n_intervals):
        D = tr.colloc[k]["D"]                                   # (N, N + 1)
        sup = lay.support_cols(k)                               # (N + 1, nx)
        rows = lay.defect_rows[lay.interval_points(k)]          # (N, nx)
        shape = (D.shape[0], D.shape[1], lay.n_x)
        r.append(np.broadcast_to(rows[:, None, :], shape).ravel())
        c.append(np.broadcast_to(sup[None, :, :], shape).ravel())
        v.append(np.broadcast_to(D[:, :, None], shape).ravel())
    r, c, v = np.concatenate(r), np.concatenate(c), np.concatenate(v)
    keep = c >= 0                                               # a given x0 is not a variable
    return r[keep], c[keep], v[keep]


def _end_state_terms(tr, dFz, dFtf, w):
    """Derivatives of each interval's end state by quadrature (Eq. 12), x_end = start + sum_i
    w_i dt/2 F_i, w.r.t. its point columns: (M, nx, nx + nu) and t_f (M, nx), per point."""
    return w[:, None, None] * dFz, w[:, None] * dFtf


def sparse_jacobian(tr, z, h: float = 1e-6, base: dict | None = None):
    """Objective gradient and sparse (CSR) Jacobians of ceq and cin, in evaluate's order
    (rows and columns from :class:`.layout.LGLayout`).  ``base``: ``tr.evaluate(z)`` when the
    caller has it already (it is not evaluated again)."""
    ocp, lay = tr.ocp, tr.layout
    nx = ocp.n_x
    z = np.asarray(z, dtype=float)
    base = tr.evaluate(z) if base is None else base
    F, G, JF, JG, Ft, Gt = point_jacobians(tr, z, h)
    tf = tr.t_f(z)
    pts = tr.points(z)
    pcols = np.hstack([lay.xcol, lay.ucol])                            # (M, nx + nu)
    dFz, dFtf = _quadrature_terms(tr, F, JF, Ft, pts, tf)
    Ez, Etf = _end_state_terms(tr, dFz, dFtf, pts["w"])
    eq = _defect_triplets(tr, dFz, dFtf, pcols)
    inner = _continuity_triplets(tr, Ez, Etf, pcols, eq)
    xf_cols, xf_der = _final_state_map(tr, Ez, Etf, pcols, ~inner)
    g, gphi = _objective_gradient(tr, base["x_f"], tf, xf_cols, xf_der)
    if ocp.interior_cost is not None:
        _interior_gradient(tr, z, g, h)
    gst = None
    if ocp.stop is not None:
        gst = _grad_terminal(lambda x: ocp.stop(x), base["x_f"]) / ocp.stop_scale
        _append(eq, np.full(xf_cols.size, lay.stop_row), xf_cols, xf_der @ gst)
    ri, ci, vi = _path_triplets(tr, JG, Gt, pts["t"], tf, pcols)
    if ocp.stop is not None:
        GS = _stop_gradients(ocp.stop, pts["X"])
        ri.append(np.repeat(lay.stop_rows, nx)); ci.append(lay.xcol.ravel())
        vi.append((GS * ocp.x_scale / ocp.stop_scale).ravel())
    _check_triplets(tr, z, ri, ci, vi, h)
    gb = _boundary_triplets(tr, base, xf_cols, xf_der, eq, (ri, ci, vi), h)
    if tr.inner.constraints:
        _interior_row_triplets(tr, z, eq, (ri, ci, vi), h)
    Je = _csr(*eq, (base["ceq"].size, tr.n_var))
    Ji = _csr(ri, ci, vi, (base["cin"].size, tr.n_var))
    return g, Je, Ji, {"gphi": gphi, "gstop": gst, "gboundary": gb, "xf_cols": xf_cols, "xf_der": xf_der}


def _append(triplets, rows, cols, vals) -> None:
    """Add one (rows, columns, values) part to a (re, ce, ve) triplet list."""
    triplets[0].append(rows); triplets[1].append(cols); triplets[2].append(vals)


def _quadrature_terms(tr, F, JF, Ft, pts, tf):
    """d(dt/2 F_i)/d(scaled x_i, u_i) (M, nx, nx + nu) and d(dt/2 F_i)/d(scaled t_f) (M, nx)."""
    half = 0.5 * pts["dt"]
    dFz = JF * half[:, None, None]
    if not tr.free_time:
        return dFz, np.zeros_like(F)
    dFtf = (0.5 * pts["ds"][:, None] * F + half[:, None] * Ft * (pts["t"] / tf)[:, None]) * tr.ocp.t_max
    return dFz, dFtf


def _defect_triplets(tr, dFz, dFtf, pcols) -> tuple:
    """The equality triplets of the collocation defects: the constant part, then
    -d(dt/2 F_i)/d(point i) scaled by 1/xs (and the t_f column)."""
    lay, xs = tr.layout, tr.ocp.x_scale
    nx, nu = tr.ocp.n_x, tr.ocp.n_u
    r0, c0, v0 = _defect_constant_triplets(tr)
    eq = ([r0], [c0], [v0])
    _append(eq, np.repeat(lay.defect_rows, nx + nu, axis=1).ravel(), np.tile(pcols, (1, nx)).ravel(),
            (-dFz / xs[None, :, None]).ravel())
    if tr.free_time:
        _append(eq, lay.defect_rows.ravel(), np.full(lay.n_points * nx, lay.i_tf), (-dFtf / xs).ravel())
    return eq


def _continuity_triplets(tr, Ez, Etf, pcols, eq) -> np.ndarray:
    """The continuity rows x_start(k+1) - x_end(k) into ``eq``; returns which points belong to
    intervals 0..K-2 (their end states enter a continuity row)."""
    lay, xs = tr.layout, tr.ocp.x_scale
    nx, nu = tr.ocp.n_x, tr.ocp.n_u
    last = lay.n_intervals - 1
    inner = lay.interval < last
    if last == 0:
        return inner
    cr = lay.continuity_rows                                       # (K-1, nx)
    _append(eq, cr.ravel(), lay.start_cols[1:].ravel(), np.ones(cr.size))
    _append(eq, cr[1:].ravel(), lay.start_cols[1:last].ravel(), -np.ones(cr[1:].size))
    if lay.x0_cols.size:                                           # x_end(0) on a free x0
        _append(eq, cr[0][lay.x0_free], lay.x0_cols, -np.ones(lay.x0_cols.size))
    rows_p = cr[lay.interval[inner]]                               # (Mi, nx)
    _append(eq, np.repeat(rows_p, nx + nu, axis=1).ravel(), np.tile(pcols[inner], (1, nx)).ravel(),
            (-Ez[inner] / xs[None, :, None]).ravel())
    if tr.free_time:
        _append(eq, rows_p.ravel(), np.full(rows_p.size, lay.i_tf), (-Etf[inner] / xs).ravel())
    return inner


def _final_state_map(tr, Ez, Etf, pcols, lp):
    """x_f = the last interval's end state: d x_f / d z as (columns, (n, nx) derivatives)."""
    lay, nx = tr.layout, tr.ocp.n_x
    xf_cols = [pcols[lp].ravel()]
    xf_der = [Ez[lp].transpose(0, 2, 1).reshape(-1, nx)]
    start = lay.start_cols[lay.n_intervals - 1]
    xf_cols.append(start[start >= 0]); xf_der.append(np.diag(tr.ocp.x_scale)[start >= 0])
    if tr.free_time:
        xf_cols.append(np.array([lay.i_tf])); xf_der.append(Etf[lp].sum(axis=0)[None])
    return np.concatenate(xf_cols), np.vstack(xf_der)


def _objective_gradient(tr, xf, tf, xf_cols, xf_der):
    """The scaled objective's gradient (and its gradient in x_f, ``gphi``)."""
    ocp, lay = tr.ocp, tr.layout
    g = np.zeros(tr.n_var)
    gphi = _grad_terminal(lambda x: ocp.objective(x, tf), xf) / ocp.objective_scale
    np.add.at(g, xf_cols, xf_der @ gphi)
    if tr.free_time:
        dphi_dtf = (float(ocp.objective(xf, tf * (1 + 1e-6))) - float(ocp.objective(xf, tf * (1 - 1e-6)))) / (
            2e-6 * tf
        )
        g[lay.i_tf] += dphi_dtf * ocp.t_max / ocp.objective_scale
    return g, gphi


def _interior_gradient(tr, z, g, h) -> None:
    """Adds the interior-time cost's gradient (central differences in the scaled states) to g."""
    ocp = tr.ocp
    cols = tr.interior_cols.ravel()
    psi = lambda v: float(ocp.interior_cost(tr.interior_states(v))) / ocp.objective_scale
    g[cols] += central_differences(psi, z, cols, h * np.maximum(1.0, np.abs(z[cols])))


def _interior_row_triplets(tr, z, eq, ineq, h) -> None:
    """Append the Jacobian triplets of the interior-time constraints' rows: central differences
    in the scaled states at the interior times (variables of their own)."""
    lay = tr.layout
    cols = tr.interior_cols.ravel()
    m_e = tr.inner.m_eq
    z = np.asarray(z, dtype=float)
    D = central_differences(lambda v: np.r_[tr.inner.rows(tr.interior_states(v))], z, cols,
                            h * np.maximum(1.0, np.abs(z[cols])))
    for part, r, block in ((eq, lay.interior_eq_rows, D[:m_e]), (ineq, lay.interior_ineq_rows, D[m_e:])):
        if r.size:
            _append(part, np.repeat(r, cols.size), np.tile(cols, r.size), block.ravel())


def _boundary_rows_derivatives(tr, x0, xf, tf, h):
    """Central differences of the stacked boundary rows (equalities, then inequalities) w.r.t.
    x0 (m, nx), x_f (m, nx) and t_f (m,)."""
    def rows(a, b, t):
        e, i = tr.bnd.rows(a, b, t)
        return np.r_[e, i]
    nx = x0.size
    D0, Df = np.zeros((tr.bnd.m_eq + tr.bnd.m_ineq, nx)), np.zeros((tr.bnd.m_eq + tr.bnd.m_ineq, nx))
    for j in range(nx):
        for D, base, which in ((D0, x0, 0), (Df, xf, 1)):
            s = h * max(1.0, abs(base[j]))
            p, m = base.copy(), base.copy()
            p[j] += s
            m[j] -= s
            args_p = (p, xf) if which == 0 else (x0, p)
            args_m = (m, xf) if which == 0 else (x0, m)
            D[:, j] = (rows(*args_p, tf) - rows(*args_m, tf)) / (2 * s)
    st = h * max(1.0, abs(tf))
    Dt = (rows(x0, xf, tf + st) - rows(x0, xf, tf - st)) / (2 * st)
    return D0, Df, Dt


def _boundary_triplets(tr, base, xf_cols, xf_der, eq, ineq, h):
    """Append the Jacobian triplets of the boundary rows (on the free x0 columns, on x_f
    through ``xf_cols``/``xf_der`` and on t_f); returns their derivatives w.r.t. x_f
    (m, nx), or None without boundary rows."""
    lay, ocp = tr.layout, tr.ocp
    m_e, m = tr.bnd.m_eq, tr.bnd.m_eq + tr.bnd.m_ineq
    if not m:
        return None
    D0, Df, Dt = _boundary_rows_derivatives(tr, base["x_0"], base["x_f"], base["t_f"], h)
    rows = np.r_[lay.boundary_eq_rows, lay.boundary_ineq_rows]
    for part, sel in ((eq, slice(0, m_e)), (ineq, slice(m_e, m))):
        r = rows[sel]
        if not r.size:
            continue
        vf = xf_der @ Df[sel].T                                       # (n_cols, m_part)
        part[0].append(np.tile(r, xf_cols.size)); part[1].append(np.repeat(xf_cols, r.size))
        part[2].append(vf.ravel())
        if lay.x0_cols.size:
            v0 = D0[sel][:, lay.x0_free] * ocp.x_scale[lay.x0_free]     # (m_part, n_free)
            part[0].append(np.repeat(r, lay.x0_cols.size)); part[1].append(np.tile(lay.x0_cols, r.size))
            part[2].append(v0.ravel())
        if tr.free_time:
            part[0].append(r); part[1].append(np.full(r.size, lay.i_tf)); part[2].append(Dt[sel] * ocp.t_max)
    return Df


def _csr(r, c, v, shape):
    if not r:
        return sp.csr_matrix(shape)
    A = sp.csr_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=shape)
    A.sum_duplicates()
    A.eliminate_zeros()
    return A


def _path_triplets(tr, JG, Gt, t_pt, tf, pcols):
    """Triplets of the path rows at the LG points (Eq. 14), as lists of arrays."""
    ocp, lay = tr.ocp, tr.layout
    if not lay.path_q.size:
        return [], [], []
    scale = np.array([pc.scale for pc in ocp.path])[lay.path_q]
    fac = lay.path_sign / scale                                        # (n_prow,)
    n = pcols.shape[1]
    vals = JG[:, lay.path_q, :] * fac[None, :, None]                   # (M, n_prow, n)
    ri = [np.repeat(lay.path_rows, n, axis=1).ravel()]
    ci = [np.tile(pcols, (1, lay.path_q.size)).ravel()]
    vi = [vals.ravel()]
    if tr.free_time:
        ri.append(lay.path_rows.ravel()); ci.append(np.full(lay.path_rows.size, lay.i_tf))
        vi.append((Gt[:, lay.path_q] * fac[None] * (t_pt / tf * ocp.t_max)[:, None]).ravel())
    return ri, ci, vi


def _check_triplets(tr, z, ri, ci, vi, h):
    """Append the Jacobian triplets of the check-point path rows: g(Lx S, Lu U, t) with the
    interval's interpolation matrices."""
    lay = tr.layout
    if not lay.check_interval.size:
        return
    ocp = tr.ocp
    nx = ocp.n_x
    Xc, Uc, tc, kc = tr.check_points(z)
    _, _, _, JG, _, Gt = _derivatives_at(ocp, Xc, Uc, tc, h)
    scale = np.array([pc.scale for pc in ocp.path])[lay.path_q]
    fac = lay.path_sign / scale
    gx = JG[:, lay.path_q, :nx] * fac[None, :, None]                 # (C, n_prow, nx)
    gu = JG[:, lay.path_q, nx:] * fac[None, :, None]                 # (C, n_prow, nu)
    tf = tr.t_f(z)
    for k in np.unique(kc):
        sel = np.flatnonzero(kc == k)
        ch = tr.checks[k]
        rows = lay.check_rows[sel]                                    # (n_c, n_prow)
        sup = lay.support_cols(k)                                     # (n_s, nx)
        Lx = ch["Lx"]                                                 # (n_c, n_s)
        ucols = lay.ucol[lay.interval_points(k)]                      # (N, nu)
        vx = Lx[:, None, :, None] * gx[sel][:, :, None, :]            # (n_c, npr, n_s, nx)
        vu = ch["Lu"][:, None, :, None] * gu[sel][:, :, None, :]      # (n_c, npr, N, nu)
        cx = np.tile(sup.ravel(), rows.size)
        keep = cx >= 0                                                # a given x0 is not a variable
        ri.append(np.repeat(rows.ravel(), sup.size)[keep]); ci.append(cx[keep])
        vi.append(vx.ravel()[keep])
        ri.append(np.repeat(rows.ravel(), ucols.size)); ci.append(np.tile(ucols.ravel(), rows.size))
        vi.append(vu.ravel())
        if tr.free_time:
            ri.append(rows.ravel()); ci.append(np.full(rows.size, lay.i_tf))
            vi.append((Gt[sel][:, lay.path_q] * fac[None] * (tc[sel] / tf * ocp.t_max)[:, None]).ravel())


def point_weights(tr, nu_e, lam_i, gphi=None, gstop=None, gboundary=None):
    """Multipliers folded onto each point: mu (M, nx) on f and eta (M, ng) on the path functions,
    for the Lagrangian f + nu'ceq - lam'cin.  The x_f terms use the objective gradient ``gphi``
    (scaled, w.r.t. unscaled x_f), the final stop row's multiplier times ``gstop``, the scaled
    gradient of the stop function at x_f, and the boundary rows' multipliers times their
    derivatives ``gboundary`` w.r.t. x_f (all as returned in ``sparse_jacobian``'s info).
    The stop rows Delta(x_i) >= 0 and the boundary rows carry no curvature of their own."""
    ocp, lay = tr.ocp, tr.layout
    xs = ocp.x_scale
    w = np.concatenate([c["w"] for c in tr.colloc])
    nu_e, lam_i = np.asarray(nu_e, dtype=float), np.asarray(lam_i, dtype=float)
    mu = -nu_e[lay.defect_rows] / xs
    last = lay.n_intervals - 1
    inner = lay.interval < last
    if last > 0:
        mu[inner] -= w[inner, None] * nu_e[lay.continuity_rows[lay.interval[inner]]] / xs
    wt = np.zeros(lay.n_x) if gphi is None else np.array(gphi, dtype=float)
    if ocp.stop is not None and gstop is not None:
        wt = wt + nu_e[lay.stop_row] * np.asarray(gstop)
    wt = wt + boundary_weight(tr, nu_e, lam_i, gboundary)
    mu[~inner] += w[~inner, None] * wt[None, :]
    eta = np.zeros((lay.n_points, len(ocp.path)))
    scale = np.array([pc.scale for pc in ocp.path])
    for r, (q, sign) in enumerate(zip(lay.path_q, lay.path_sign)):
        eta[:, q] -= sign * lam_i[lay.path_rows[:, r]] / scale[q]
    return mu, eta


def boundary_weight(tr, nu_e, lam_i, gboundary) -> np.ndarray:
    """The boundary rows' share of the Lagrangian's gradient w.r.t. x_f, (nx,): nu' dB_eq/dx_f
    - lam' dB_in/dx_f (zero without boundary rows)."""
    lay = tr.layout
    if gboundary is None:
        return np.zeros(lay.n_x)
    m_e = lay.boundary_eq_rows.size
    return (np.asarray(nu_e)[lay.boundary_eq_rows] @ gboundary[:m_e]
            - np.asarray(lam_i)[lay.boundary_ineq_rows] @ gboundary[m_e:])


def hessian_blocks(tr, z, mu, eta, h: float = 1e-4) -> np.ndarray:
    """Second differences of phi_i = (dt_i/2) mu_i.f(x_i, u_i, t_i) + eta_i.g(x_i, u_i, t_i)
    w.r.t. the scaled point variables and, with a free final time, the scaled t_f (which enters
    through dt_i and t_i): (M, n, n) with n = nx + nu (+ 1), symmetrized.  The Lagrangian's
    Hessian is the sum of these blocks embedded at (x_i, u_i, t_f), so convexifying every block
    keeps the sum convex (partially separable convexification)."""
    ocp = tr.ocp
    nx, nu = ocp.n_x, ocp.n_u
    pts = tr.points(z)
    X, U, t, dt = pts["X"], pts["U"], pts["t"], pts["dt"]
    tf = tr.t_f(z)
    frac_t, frac_dt = t / tf, dt / tf
    cols = [X / ocp.x_scale, U / ocp.u_scale]
    if tr.free_time:
        cols.append(np.full((X.shape[0], 1), z[tr.i_tf]))
    Z0 = np.hstack(cols)

    def phi(Zs):
        Xp, Up = Zs[:, :nx] * ocp.x_scale, Zs[:, nx:nx + nu] * ocp.u_scale
        tfp = Zs[:, nx + nu] * ocp.t_max if tr.free_time else tf
        F, G = _point_functions(ocp, Xp, Up, frac_t * tfp)
        return np.sum(0.5 * (frac_dt * tfp)[:, None] * mu * F, axis=1) + np.sum(eta * G, axis=1)

    return second_differences(phi, Z0, h)


def second_differences(phi, Z0: np.ndarray, h: float) -> np.ndarray:
    """Hessians of the row-wise function ``phi`` ((M, n) -> (M,)) at every row of Z0 by forward
    second differences with steps h max(1, |Z0|), one vectorized evaluation per pair: (M, n, n)."""
    n = Z0.shape[1]
    steps = h * np.maximum(1.0, np.abs(Z0))
    f0 = phi(Z0)
    f1 = np.empty((Z0.shape[0], n))
    E = [np.zeros_like(Z0) for _ in range(n)]
    for j in range(n):
        E[j][:, j] = steps[:, j]
        f1[:, j] = phi(Z0 + E[j])
    H = np.empty((Z0.shape[0], n, n))
    for j in range(n):
        for m in range(j, n):
            f2 = phi(Z0 + E[j] + E[m])
            H[:, j, m] = H[:, m, j] = (f2 - f1[:, j] - f1[:, m] + f0) / (steps[:, j] * steps[:, m])
    return H


def check_weights(tr, lam_i) -> np.ndarray:
    """The check rows' multipliers folded onto each check point, (C, ng), as ``eta`` of
    :func:`point_weights` for the LG points."""
    ocp, lay = tr.ocp, tr.layout
    lam_i = np.asarray(lam_i, dtype=float)
    eta = np.zeros((lay.check_interval.size, len(ocp.path)))
    scale = np.array([pc.scale for pc in ocp.path])
    for r, (q, sign) in enumerate(zip(lay.path_q, lay.path_sign)):
        eta[:, q] -= sign * lam_i[lay.check_rows[:, r]] / scale[q]
    return eta


def check_hessian_blocks(tr, z, eta_c, h: float = 1e-4) -> list:
    """Curvature of the check rows: for each checked interval k, the Hessian of
    sum_c eta_c . g(Lx S, Lu U, t_c) w.r.t. the interval's scaled support states S (its start
    state and LG states; not x0) and LG controls U, as (columns (n,), block (n, n)).

    The second differences of eta_c . g are taken at every check point w.r.t. its scaled
    (x, u) and mapped by the interpolation matrices, H_k = sum_c J_c' H_c J_c.  The dependence of
    t_c on a free final time is left out (the path functions of the shipped problems do not
    depend on t)."""
    ocp, lay = tr.ocp, tr.layout
    if not lay.check_interval.size or not ocp.path:
        return []
    nx, nu = ocp.n_x, ocp.n_u
    Xc, Uc, tc, kc = tr.check_points(z)
    Z0 = np.hstack([Xc / ocp.x_scale, Uc / ocp.u_scale])
    n = nx + nu

    def phi(Zs):
        Xs_, Us_ = Zs[:, :nx] * ocp.x_scale, Zs[:, nx:] * ocp.u_scale
        G = np.stack([pc.fun(Xs_, Us_, tc) for pc in ocp.path], axis=1)
        return np.sum(eta_c * G, axis=1)

    Hc = second_differences(phi, Z0, h)
    out = []
    for k in np.unique(kc):
        sel = kc == k
        ch = tr.checks[k]
        sup = lay.support_cols(k)                              # (n_s, nx)
        ucols = lay.ucol[lay.interval_points(k)]               # (N, nu)
        Lx, Lu = ch["Lx"], ch["Lu"]
        # J_c: d(scaled x_c, u_c) / d(scaled S, U), (n_c, n, n_s*nx + N*nu)
        n_c = Lx.shape[0]
        J = np.zeros((n_c, n, sup.size + ucols.size))
        for s_ in range(nx):
            J[:, s_, s_:sup.size:nx] = Lx
        for s_ in range(nu):
            J[:, nx + s_, sup.size + s_::nu] = Lu
        # sum_c J_c' H_c J_c as one product over the stacked (check point, variable) rows
        Jr = J.reshape(n_c * n, -1)
        Hk = Jr.T @ np.matmul(Hc[sel], J).reshape(n_c * n, -1)
        cols = np.r_[sup.ravel(), ucols.ravel()]
        keep = cols >= 0                                       # a given x0 is not a variable
        out.append((cols[keep], 0.5 * (Hk + Hk.T)[np.ix_(keep, keep)]))
    return out


def terminal_hessian_block(tr, z, nu_e, lam_i, info, h: float = 1e-4, base: dict | None = None,
                           objective: bool = True):
    """The curvature of the terminal functions, (columns, block): the Hessian of
    Phi(x_f, t_f) = f / f_scale + nu_stop stop / stop_scale + nu_b' B_eq - lam_b' B_in in
    (x_f, t_f) by second differences, mapped to z through d(x_f, t_f)/dz (``info["xf_cols"]``,
    ``info["xf_der"]`` of :func:`sparse_jacobian`): T' H_Phi T.  The curvature of the map itself
    is in the point blocks (:func:`point_weights`); the boundary rows' dependence on a free
    x_0 is left out.  ``base``: ``tr.evaluate(z)`` when the caller has it; ``objective=False``
    leaves f out (the restoration phase's Hessian of y'c alone)."""
    ocp, lay = tr.ocp, tr.layout
    nx = ocp.n_x
    nu_e, lam_i = np.asarray(nu_e, dtype=float), np.asarray(lam_i, dtype=float)
    e0 = tr.evaluate(z) if base is None else base
    x0 = e0["x_0"]

    def Phi(v):
        xf, tf = v[:nx], v[nx] * ocp.t_max if tr.free_time else ocp.t_max
        out = float(ocp.objective(xf, tf)) / ocp.objective_scale if objective else 0.0
        if ocp.stop is not None:
            out += nu_e[lay.stop_row] * float(np.atleast_1d(ocp.stop(xf))[0]) / ocp.stop_scale
        if tr.bnd.m_eq + tr.bnd.m_ineq:
            be, bi = tr.bnd.rows(x0, xf, tf)
            out += float(nu_e[lay.boundary_eq_rows] @ be) - float(lam_i[lay.boundary_ineq_rows] @ bi)
        return out

    v0 = np.r_[e0["x_f"], [z[tr.i_tf]] if tr.free_time else []]
    H = second_differences(lambda V: np.array([Phi(v) for v in V]), v0[None, :], h)[0]
    cols_xf, der = np.asarray(info["xf_cols"]), np.asarray(info["xf_der"])     # (n_c,), (n_c, nx)
    cols = np.unique(np.r_[cols_xf, [tr.i_tf] if tr.free_time else []].astype(int))
    T = np.zeros((cols.size, v0.size))
    np.add.at(T, (np.searchsorted(cols, cols_xf), slice(0, nx)), der)
    if tr.free_time:
        T[np.searchsorted(cols, tr.i_tf), nx] += 1.0
    B = T @ H @ T.T
    return cols, 0.5 * (B + B.T)


def block_matrix(tr, blocks: np.ndarray, prox: float, extra=()) -> sp.csc_matrix:
    """The block Hessian: one (nx+nu(+1)) block per point at its columns (and t_f), plus the
    ``extra`` (columns, block) pairs (the check rows' interval blocks), plus ``prox`` I."""
    lay = tr.layout
    cols = np.hstack([lay.xcol, lay.ucol])                  # (M, nx+nu)
    if blocks.shape[1] > cols.shape[1]:                     # the t_f column shared by all blocks
        cols = np.hstack([cols, np.full((cols.shape[0], 1), tr.i_tf)])
    n = cols.shape[1]
    rows = [np.repeat(cols, n, axis=1).ravel()]
    cc = [np.tile(cols, (1, n)).ravel()]
    vals = [blocks.reshape(blocks.shape[0], -1).ravel()]
    for c, B in extra:
        rows.append(np.repeat(c, c.size)); cc.append(np.tile(c, c.size)); vals.append(B.ravel())
    H = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cc))),
                      shape=(tr.n_var, tr.n_var))
    return (H + prox * sp.identity(tr.n_var)).tocsc()


def hessian_parts(tr, z, nu, lam, info, objective: bool = True):
    """The point blocks and the other (columns, block) parts of the Lagrangian's Hessian at z
    for multipliers (nu, lam), exact (second differences): the check rows' interval blocks and
    the interior-time cost's block; ``objective=False`` leaves the objective's curvature out
    (the Hessian of nu'c_eq - lam'c_ineq alone)."""
    mu, eta = point_weights(tr, nu, lam, info["gphi"] if objective else None, info["gstop"],
                            info.get("gboundary"))
    extra = check_hessian_blocks(tr, z, check_weights(tr, lam))
    cost = objective and tr.ocp.interior_cost is not None
    if tr.interior_intervals.size and (cost or tr.inner.constraints):
        extra.append(interior_hessian_block(tr, z, nu, lam, cost))
    return hessian_blocks(tr, z, mu, eta), extra


def interior_hessian_block(tr, z, nu, lam, cost: bool = True, h: float = 1e-4):
    """The curvature of what reads the states at the interior times, (columns, block): the
    Hessian of psi(X) / objective_scale (with ``cost``) + nu' C_eq(X) - lam' C_in(X) (the
    interior-time constraints' rows and multipliers) in the scaled states there, by second
    differences."""
    ocp, lay = tr.ocp, tr.layout
    cols = tr.interior_cols
    shape = cols.shape
    nu_i = np.asarray(nu, dtype=float)[lay.interior_eq_rows]
    lam_i = np.asarray(lam, dtype=float)[lay.interior_ineq_rows]

    def one(v):
        X = v.reshape(shape) * ocp.x_scale
        out = float(ocp.interior_cost(X)) / ocp.objective_scale if cost else 0.0
        if tr.inner.constraints:
            e, i = tr.inner.rows(X)
            out += float(nu_i @ e) - float(lam_i @ i)
        return out
    H = second_differences(lambda V: np.array([one(v) for v in V]), z[cols].reshape(1, -1), h)[0]
    return cols.ravel(), 0.5 * (H + H.T)
