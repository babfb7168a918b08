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

import numpy as np
import scipy.sparse as sp


def point_layout(tr) -> dict:
    """Index maps of the collocation points: interval, position, column of x_i and u_i in z."""
    nx, nu = tr.ocp.n_x, tr.ocp.n_u
    k_of, i_of, xcol, ucol = [], [], [], []
    for k, ((_, Xs, Us), N) in enumerate(zip(tr.layout, tr.degrees)):
        for i in range(N):
            k_of.append(k)
            i_of.append(i)
            xcol.append(Xs.start + i * nx + np.arange(nx))
            ucol.append(Us.start + i * nu + np.arange(nu))
    return {"k": np.array(k_of), "i": np.array(i_of), "xcol": np.array(xcol), "ucol": np.array(ucol)}


def _points(tr, z):
    """All collocation points stacked: X (M, nx), U (M, nu), t (M,), dt (M,), w (M,) and x_f."""
    parts = tr.unpack(z)
    X = np.vstack([p[1] for p in parts])
    U = np.vstack([p[2] for p in parts])
    t = np.concatenate([p[3] for p in parts])
    dt = np.concatenate([np.full(p[1].shape[0], p[4]) for p in parts])
    w = np.concatenate([c["w"] for c in tr.colloc])
    return parts, X, U, t, dt, w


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
    _, X, U, t, _, _ = _points(tr, z)
    return _derivatives_at(tr.ocp, X, U, t, h)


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


def sparse_jacobian(tr, z, h: float = 1e-6):
    """Objective gradient and sparse (CSR) Jacobians of ceq and cin, in evaluate's order."""
    ocp = tr.ocp
    nx, nu = ocp.n_x, ocp.n_u
    xs = ocp.x_scale
    tmax = ocp.t_max
    z = np.asarray(z, dtype=float)
    base = tr.evaluate(z)
    F, G, JF, JG, Ft, Gt = point_jacobians(tr, z, h)
    tf = tr._tf(z)
    lay = point_layout(tr)
    parts = tr.unpack(z)
    GS = _stop_gradients(ocp.stop, np.vstack([p[1] for p in parts])) if ocp.stop is not None else None
    # derivative of dt/2 F_i w.r.t. the scaled point variables and z_tf (per point)
    dt_pt = np.concatenate([np.full(N, p[4]) for p, N in zip(parts, tr.degrees)])
    ds_pt = np.concatenate([np.full(N, tr.s[k + 1] - tr.s[k]) for k, N in enumerate(tr.degrees)])
    t_pt = np.concatenate([p[3] for p in parts])
    half = 0.5 * dt_pt
    dFz = JF * half[:, None, None]                                     # d(dt/2 F)/d(scaled x, u)
    dFtf = (0.5 * ds_pt[:, None] * F + half[:, None] * Ft * (t_pt / tf)[:, None]) * tmax if tr.free_time \
        else np.zeros_like(F)
    starts = np.cumsum([0] + list(tr.degrees))

    re, ce, ve = [], [], []            # equality triplets
    ri, ci, vi = [], [], []            # inequality triplets
    row_e = 0
    row_i = 0
    dxf = {}                           # d x_f / d z, as {column: vector (nx,)} accumulated
    for k, ((st, Xs, Us), c) in enumerate(zip(tr.layout, tr.colloc)):
        N = tr.degrees[k]
        pts = np.arange(starts[k], starts[k + 1])
        D = c["D"]
        # defects: rows (i, s), scaled by 1/xs_s
        for i in range(N):
            p = pts[i]
            cols = np.r_[lay["xcol"][p], lay["ucol"][p]]
            for s_ in range(nx):
                r = row_e + i * nx + s_
                if st is not None:
                    re.append(r); ce.append(st.start + s_); ve.append(D[i, 0])
                re.extend([r] * N)
                ce.extend((Xs.start + np.arange(N) * nx + s_).tolist())
                ve.extend(D[i, 1:].tolist())
                re.extend([r] * (nx + nu))
                ce.extend(cols.tolist())
                ve.extend((-dFz[p, s_] / xs[s_]).tolist())
                if tr.free_time:
                    re.append(r); ce.append(tr.i_tf); ve.append(-dFtf[p, s_] / xs[s_])
        row_e += N * nx
        # the interval's end state by quadrature (Eq. 12): x_end = start + sum_i w_i dt/2 F_i
        end = {}                                   # column -> d x_end (unscaled) / d z
        if st is not None:
            for s_ in range(nx):
                end.setdefault(st.start + s_, np.zeros(nx))[s_] += xs[s_]
        for i in range(N):
            p = pts[i]
            cols = np.r_[lay["xcol"][p], lay["ucol"][p]]
            for j, col in enumerate(cols):
                end.setdefault(col, np.zeros(nx))
                end[col] += c["w"][i] * dFz[p, :, j]
            if tr.free_time:
                end.setdefault(tr.i_tf, np.zeros(nx))
                end[tr.i_tf] += c["w"][i] * dFtf[p]
        if k + 1 < len(tr.layout):
            nxt = tr.layout[k + 1][0]
            for s_ in range(nx):
                re.append(row_e + s_); ce.append(nxt.start + s_); ve.append(1.0)
            for col, vec in end.items():
                for s_ in range(nx):
                    if vec[s_] != 0.0:
                        re.append(row_e + s_); ce.append(col); ve.append(-vec[s_] / xs[s_])
            row_e += nx
        else:
            dxf = end
        # path constraints at the points (Eq. 14)
        for q, pc in enumerate(ocp.path):
            for sign, bound in ((1.0, pc.lower), (-1.0, pc.upper)):
                if not np.isfinite(bound):
                    continue
                for i in range(N):
                    p = pts[i]
                    cols = np.r_[lay["xcol"][p], lay["ucol"][p]]
                    vals = sign * JG[p, q] / pc.scale
                    nz = vals != 0.0
                    ri.extend([row_i + i] * int(nz.sum()))
                    ci.extend(cols[nz].tolist())
                    vi.extend(vals[nz].tolist())
                    if tr.free_time and Gt[p, q] != 0.0:
                        ri.append(row_i + i); ci.append(tr.i_tf)
                        vi.append(sign * Gt[p, q] * t_pt[p] / tf * tmax / pc.scale)
                row_i += N
        if ocp.stop is not None:
            for i in range(N):
                p = pts[i]
                gs = GS[p]
                for s_ in range(nx):
                    if gs[s_] != 0.0:
                        ri.append(row_i + i)
                        ci.append(lay["xcol"][p][s_])
                        vi.append(gs[s_] * xs[s_] / ocp.stop_scale)
            row_i += N
    row_i = _check_rows(tr, z, parts, row_i, ri, ci, vi, h)
    xf = base["x_f"]
    g = np.zeros(tr.n_var)
    gphi = _grad_terminal(lambda x: ocp.objective(x, tf), xf) / ocp.objective_scale
    for col, vec in dxf.items():
        g[col] += gphi @ vec
    if tr.free_time:
        dphi_dtf = (float(ocp.objective(xf, tf * (1 + 1e-6))) - float(ocp.objective(xf, tf * (1 - 1e-6)))) / (
            2e-6 * tf
        )
        g[tr.i_tf] += dphi_dtf * tmax / ocp.objective_scale
    if ocp.stop is not None:
        gst = _grad_terminal(lambda x: ocp.stop(x), xf) / ocp.stop_scale
        for col, vec in dxf.items():
            val = gst @ vec
            if val != 0.0:
                re.append(row_e); ce.append(col); ve.append(val)
        row_e += 1
    Je = sp.csr_matrix((ve, (re, ce)), shape=(base["ceq"].size, tr.n_var))
    Ji = sp.csr_matrix((vi, (ri, ci)), shape=(base["cin"].size, tr.n_var))
    Je.sum_duplicates()
    Ji.sum_duplicates()
    return g, Je, Ji, {"gphi": gphi, "gstop": gst if ocp.stop is not None else None}


def _check_rows(tr, z, parts, row_i, ri, ci, vi, h):
    """Append the Jacobian triplets of the check-point path rows (after all other inequality
    rows): g(Lx S, Lu U, t) with the interval's interpolation matrices.  Returns the next row."""
    if not tr.n_check_points:
        return row_i
    ocp = tr.ocp
    nx, nu = ocp.n_x, ocp.n_u
    Xc, Uc, tc, kc = tr.check_points(z, parts)
    _, _, _, JG, _, Gt = _derivatives_at(ocp, Xc, Uc, tc, h)
    tf = tr._tf(z)
    p0 = 0
    for k in np.unique(kc):
        ch = tr.checks[k]
        st, Xs, Us = tr.layout[k]
        n_c, N = ch["tau"].size, tr.degrees[k]
        pts = np.arange(p0, p0 + n_c)
        p0 += n_c
        # columns of the interval's (scaled) support states and controls, and d(point)/d(column)
        xcols = [] if st is None else [st.start + np.arange(nx)]
        xcols += [Xs.start + i * nx + np.arange(nx) for i in range(N)]
        Lx = ch["Lx"] if st is not None else ch["Lx"][:, 1:]
        xcols = np.array(xcols)                                   # (n_support, nx)
        ucols = np.array([Us.start + i * nu + np.arange(nu) for i in range(N)])
        for q, pc in enumerate(ocp.path):
            for sign, bound in ((1.0, pc.lower), (-1.0, pc.upper)):
                if not np.isfinite(bound):
                    continue
                for a, p in enumerate(pts):
                    r = row_i + a
                    gx = sign * JG[p, q, :nx] / pc.scale
                    gu = sign * JG[p, q, nx:] / pc.scale
                    vx = Lx[a][:, None] * gx[None, :]                 # (n_support, nx)
                    vu = ch["Lu"][a][:, None] * gu[None, :]
                    ri.extend([r] * (vx.size + vu.size))
                    ci.extend(xcols.ravel().tolist()); ci.extend(ucols.ravel().tolist())
                    vi.extend(vx.ravel().tolist()); vi.extend(vu.ravel().tolist())
                    if tr.free_time and Gt[p, q] != 0.0:
                        ri.append(r); ci.append(tr.i_tf)
                        vi.append(sign * Gt[p, q] * tc[p] / tf * ocp.t_max / pc.scale)
                row_i += n_c
    return row_i


def point_weights(tr, nu_e, lam_i, gphi=None, gstop=None):
    """Multipliers folded onto each point: mu (M, nx) on f and eta (M, ng) on the path functions,
    for the Lagrangian f + nu'ceq - lam'cin.  The x_f terms use the objective gradient ``gphi``
    (scaled, w.r.t. unscaled x_f) and the final stop row's multiplier times ``gstop``, the scaled
    gradient of the stop function at x_f (both as returned in ``sparse_jacobian``'s info)."""
    ocp = tr.ocp
    nx = ocp.n_x
    xs = ocp.x_scale
    M = sum(tr.degrees)
    mu = np.zeros((M, nx))
    eta = np.zeros((M, len(ocp.path)))
    re = ri = 0
    p0 = 0
    nk = len(tr.layout)
    for k, (c, N) in enumerate(zip(tr.colloc, tr.degrees)):
        nd = nu_e[re:re + N * nx].reshape(N, nx)
        re += N * nx
        mu[p0:p0 + N] -= nd / xs
        if k + 1 < nk:
            ncont = nu_e[re:re + nx]
            re += nx
            mu[p0:p0 + N] -= c["w"][:, None] * ncont[None, :] / xs
        else:
            wt = np.zeros(nx) if gphi is None else np.array(gphi, dtype=float)
            if ocp.stop is not None and gstop is not None:
                wt = wt + nu_e[-1] * np.asarray(gstop)
            mu[p0:p0 + N] += c["w"][:, None] * wt[None, :]
        for q, pc in enumerate(ocp.path):
            if np.isfinite(pc.lower):
                eta[p0:p0 + N, q] -= lam_i[ri:ri + N] / pc.scale
                ri += N
            if np.isfinite(pc.upper):
                eta[p0:p0 + N, q] += lam_i[ri:ri + N] / pc.scale
                ri += N
        if ocp.stop is not None:
            ri += N                     # Delta(x_i) >= 0 rows: linear for the shipped problems
        p0 += N
    return mu, eta


def hessian_blocks(tr, z, mu, eta, h: float = 1e-4) -> np.ndarray:
    """Second differences of phi_i = (dt_i/2) mu_i.f(x_i, u_i, t_i) + eta_i.g(x_i, u_i, t_i)
    w.r.t. the scaled point variables and, with a free final time, the scaled t_f (which enters
    through dt_i and t_i): (M, n, n) with n = nx + nu (+ 1), symmetrized.  The Lagrangian's
    Hessian is the sum of these blocks embedded at (x_i, u_i, t_f), so convexifying every block
    keeps the sum convex (partially separable convexification)."""
    ocp = tr.ocp
    nx, nu = ocp.n_x, ocp.n_u
    _, X, U, t, dt, _ = _points(tr, z)
    tf = tr._tf(z)
    frac_t, frac_dt = t / tf, dt / tf
    cols = [X / ocp.x_scale, U / ocp.u_scale]
    if tr.free_time:
        cols.append(np.full((X.shape[0], 1), z[tr.i_tf]))
    Z0 = np.hstack(cols)
    n = Z0.shape[1]

    def phi(Zs):
        Xp, Up = Zs[:, :nx] * ocp.x_scale, Zs[:, nx:nx + nu] * ocp.u_scale
        tfp = Zs[:, nx + nu] * ocp.t_max if tr.free_time else tf
        F, G = _point_functions(ocp, Xp, Up, frac_t * tfp)
        return np.sum(0.5 * (frac_dt * tfp)[:, None] * mu * F, axis=1) + np.sum(eta * G, axis=1)

    steps = h * np.maximum(1.0, np.abs(Z0))
    f0 = phi(Z0)
    f1 = np.empty((Z0.shape[0], n))
    E = [np.zeros_like(Z0) for _ in range(n)]
    for j in range(n):
        E[j][:, j] = steps[:, j]
        f1[:, j] = phi(Z0 + E[j])
    H = np.empty((Z0.shape[0], n, n))
    for j in range(n):
        for l in range(j, n):
            f2 = phi(Z0 + E[j] + E[l])
            H[:, j, l] = H[:, l, j] = (f2 - f1[:, j] - f1[:, l] + f0) / (steps[:, j] * steps[:, l])
    return H
