"""Batched fixed-step RK4 integrator with the stopping event h = 0 (4.31)-(4.34).

The kernel is compiled with numba and runs the trajectories of a batch in
parallel.  Each trajectory b has its own start time t0[b], step dt[b] and step
count nsteps[b]; the elevator is given as samples on the half-step grid
u[b, j] = de(t0[b] + j dt[b]/2), j = 0..2 nsteps[b] (what RK4 evaluates), so the
integrator is independent of how the control is parameterized.

With ``stop=True`` a trajectory ends at the first crossing of h = 0 (Eq. 4.33):
the crossing step is shortened to the root of h(tau), found by safeguarded
Newton iterations on the RK4 step length itself (controls interpolated
quadratically inside the step), so the stop is consistent with the integrator
to ~1e-9 m in altitude and is a smooth function of the inputs.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .model.jacobian import derivative_jacobian
from .model.longitudinal import NO_TABLE, STILL_AIR, derivatives_in_wind

REASON_END = 0      # reached the end of the horizon (t_m)
REASON_GROUND = 1   # crossed h = 0


@njit(cache=True)
def _f(x, t, de, p, w, table, out):
    d = derivatives_in_wind(x[0], x[1], x[2], x[3], x[5], t, de, p, w, table)
    for i in range(7):
        out[i] = d[i]


@njit(cache=True)
def _rk4_step(x, t, h, u0, um, u1, p, w, table, k1, k2, k3, k4, tmp, out):
    _f(x, t, u0, p, w, table, k1)
    for i in range(7):
        tmp[i] = x[i] + 0.5 * h * k1[i]
    _f(tmp, t + 0.5 * h, um, p, w, table, k2)
    for i in range(7):
        tmp[i] = x[i] + 0.5 * h * k2[i]
    _f(tmp, t + 0.5 * h, um, p, w, table, k3)
    for i in range(7):
        tmp[i] = x[i] + h * k3[i]
    _f(tmp, t + h, u1, p, w, table, k4)
    for i in range(7):
        out[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def _quad(u0, um, u1, s):
    # quadratic through (0, u0), (1/2, um), (1, u1)
    return (2.0 * (s - 0.5) * (s - 1.0) * u0 - 4.0 * s * (s - 1.0) * um
            + 2.0 * s * (s - 0.5) * u1)


@njit(cache=True)
def _ground_crossing(x, t, xn, h, u0, um, u1, p, w, table, k1, k2, k3, k4, tmp, xt):
    """The step fraction tau at which h = 0 inside an RK4 step from x (h >= 0) to xn (h < 0):
    safeguarded Newton on the RK4 step of length tau (Eqs. 4.31-4.34), bisection where Newton
    leaves the bracket.  Returns (tau, the control there); ``xt`` holds the state at tau."""
    lo = 0.0
    hi = h
    tau = h * x[5] / (x[5] - xn[5])
    ue = u1
    for it in range(50):
        s = tau / h
        ue = _quad(u0, um, u1, s)
        _rk4_step(x, t, tau, u0, _quad(u0, um, u1, 0.5 * s), ue, p, w, table, k1, k2, k3, k4, tmp, xt)
        ht = xt[5]
        if ht > 0.0:
            lo = tau
        else:
            hi = tau
        if abs(ht) < 1e-10 or hi - lo < 1e-13:
            break
        # the Newton slope leaves a vertical wind out; the bracket keeps the root either way
        hdot = xt[0] * np.sin(xt[3] - xt[1])
        tn = tau - ht / hdot if hdot < 0.0 else 0.5 * (lo + hi)
        if not (lo < tn < hi):
            tn = 0.5 * (lo + hi)
        tau = tn
    return tau, ue


@njit(cache=True)
def _hold(X, b, first, x):
    """Rows ``first`` to the last of item b hold the state x (a trajectory shorter than the
    longest of its batch)."""
    for j in range(first, X.shape[1]):
        for i in range(7):
            X[b, j, i] = x[i]


@njit(cache=True, parallel=True)
def integrate_kernel(x0, t0, dt, nsteps, u, p, w, table, stop, store, X, x_end, t_end, u_end, n_out,
                     reason):
    """Integrate B trajectories; see the module docstring.

    Outputs: ``X[b, j]`` the state after j steps (rows 0..n_out[b]; the last
    row is the stopping state when reason[b] == REASON_GROUND; the rows after it hold
    that last state, as :func:`sqpglide.ocp.problem.rk4_batch` holds a shorter trajectory)
    if ``store``;
    ``x_end``, ``t_end``, ``u_end`` the final state, time and control.
    """
    B = x0.shape[0]
    for b in prange(B):
        k1 = np.empty(7)
        k2 = np.empty(7)
        k3 = np.empty(7)
        k4 = np.empty(7)
        tmp = np.empty(7)
        x = x0[b].copy()
        xn = np.empty(7)
        xt = np.empty(7)
        h = dt[b]
        n = nsteps[b]
        if store:
            for i in range(7):
                X[b, 0, i] = x[i]
        reason[b] = REASON_END
        n_out[b] = n
        t_end[b] = t0[b] + n * h
        u_end[b] = u[b, 2 * n]
        for k in range(n):
            u0 = u[b, 2 * k]
            um = u[b, 2 * k + 1]
            u1 = u[b, 2 * k + 2]
            tk = t0[b] + k * h
            _rk4_step(x, tk, h, u0, um, u1, p, w, table, k1, k2, k3, k4, tmp, xn)
            if stop and xn[5] < 0.0 and x[5] >= 0.0:
                tau, ue = _ground_crossing(x, tk, xn, h, u0, um, u1, p, w, table, k1, k2, k3, k4, tmp, xt)
                for i in range(7):
                    x[i] = xt[i]
                reason[b] = REASON_GROUND
                n_out[b] = k + 1
                t_end[b] = t0[b] + k * h + tau
                u_end[b] = ue
                if store:
                    for i in range(7):
                        X[b, k + 1, i] = x[i]
                break
            for i in range(7):
                x[i] = xn[i]
            if store:
                for i in range(7):
                    X[b, k + 1, i] = x[i]
        for i in range(7):
            x_end[b, i] = x[i]
        if store:
            _hold(X, b, n_out[b] + 1, x)


def integrate(x0, t0, dt, nsteps, u, p, stop=True, store=True, wind=None):
    """Python entry to :func:`integrate_kernel`; allocates and returns the outputs.

    Shapes: x0 (B, 7), t0/dt/nsteps (B,), u (B, >= 2 max(nsteps) + 1).  ``wind``: a
    :class:`sqpglide.sugv.wind.Wind` (None: still air), evaluated at each stage's time.
    Returns a dict with ``X`` (B, max(nsteps)+1, 7) or None, ``x_end``,
    ``t_end``, ``u_end``, ``n_out``, ``reason``.
    """
    x0 = np.ascontiguousarray(np.atleast_2d(x0), dtype=np.float64)
    B = x0.shape[0]
    t0 = np.ascontiguousarray(np.broadcast_to(np.asarray(t0, dtype=np.float64), (B,)))
    dt = np.ascontiguousarray(np.broadcast_to(np.asarray(dt, dtype=np.float64), (B,)))
    nsteps = np.ascontiguousarray(np.broadcast_to(np.asarray(nsteps, dtype=np.int64), (B,)))
    u = np.ascontiguousarray(np.atleast_2d(u), dtype=np.float64)
    if u.shape[0] != B or u.shape[1] < 2 * nsteps.max() + 1:
        raise ValueError("u: need shape (B, 2*max(nsteps)+1) of half-step control samples")
    nmax = int(nsteps.max())
    X = np.empty((B, nmax + 1, 7)) if store else np.empty((1, 1, 7))
    x_end = np.empty((B, 7))
    t_end = np.empty(B)
    u_end = np.empty(B)
    n_out = np.empty(B, dtype=np.int64)
    reason = np.empty(B, dtype=np.int64)
    w, table = (STILL_AIR, NO_TABLE) if wind is None else (wind.components, wind.table)
    integrate_kernel(x0, t0, dt, nsteps, u, np.ascontiguousarray(p, dtype=np.float64),
                     np.ascontiguousarray(w, dtype=np.float64), np.ascontiguousarray(table, dtype=np.float64),
                     bool(stop), bool(store), X, x_end, t_end, u_end, n_out, reason)
    return {"X": X if store else None, "x_end": x_end, "t_end": t_end, "u_end": u_end,
            "n_out": n_out, "reason": reason}


@njit(cache=True)
def _tangent_stage(x, dx, de, dde, p, F, A, Bu, dF, k, dk):
    """One RK4 stage and its tangent: k = f(x, de), dk = A dx + Bu dde per direction (A's
    zero columns R and aleph skipped)."""
    derivative_jacobian(x, de, p, F, A, Bu, dF)
    for i in range(7):
        k[i] = F[i]
    for d in range(dx.shape[0]):
        for i in range(7):
            s = Bu[i] * dde[d]
            for m in (0, 1, 2, 3, 5):
                s += A[i, m] * dx[d, m]
            dk[d, i] = s


#: the RK4 stages' offsets (in steps) and their control samples (in half steps)
STAGE_C = np.array([0.0, 0.5, 0.5, 1.0])
STAGE_U = np.array([0, 1, 1, 2])


@njit(cache=True, parallel=True)
def tangent_kernel(x0, dt, nsteps, u, dx0, du, dh, nd, p, dX):
    """The derivative of the RK4 recursion of :func:`integrate_kernel` (``stop=False``) along
    ``nd[b]`` directions per item: start-state directions dx0 (B, D, 7), half-step elevator
    directions du (B, D, W) and step directions dh (B, D) (a time-scaled horizon moves the step).
    Every stage's tangent is the model's Jacobian (:mod:`.model.jacobian`) applied to the
    stage's own tangent, so dX (B, D, max(nsteps) + 1, 7) is the exact derivative of the
    discrete flight (the discrete variational equations)."""
    B = x0.shape[0]
    for b in prange(B):
        D = nd[b]
        F = np.empty(7)
        A = np.empty((7, 7))
        Bu = np.empty(7)
        dF = np.empty((3, 5))
        ks = np.zeros((4, 7))
        dks = np.zeros((4, D, 7))
        x = x0[b].copy()
        dx = dx0[b, :D].copy()
        xs = np.empty(7)
        dxs = np.empty((D, 7))
        dde = np.empty(D)
        h = dt[b]
        n = nsteps[b]
        for d in range(D):
            for i in range(7):
                dX[b, d, 0, i] = dx[d, i]
        for k in range(n):
            for s in range(4):
                j = 2 * k + STAGE_U[s]
                c = STAGE_C[s]
                for i in range(7):
                    xs[i] = x[i] + c * h * ks[s - 1, i] if s > 0 else x[i]
                for d in range(D):
                    dde[d] = du[b, d, j]
                    for i in range(7):
                        dxs[d, i] = (dx[d, i] + c * (dh[b, d] * ks[s - 1, i] + h * dks[s - 1, d, i])
                                     if s > 0 else dx[d, i])
                _tangent_stage(xs, dxs, u[b, j], dde, p, F, A, Bu, dF, ks[s], dks[s])
            for i in range(7):
                x[i] = x[i] + h / 6.0 * (ks[0, i] + 2.0 * ks[1, i] + 2.0 * ks[2, i] + ks[3, i])
            for d in range(D):
                for i in range(7):
                    ksum = ks[0, i] + 2.0 * ks[1, i] + 2.0 * ks[2, i] + ks[3, i]
                    dksum = dks[0, d, i] + 2.0 * dks[1, d, i] + 2.0 * dks[2, d, i] + dks[3, d, i]
                    dx[d, i] = dx[d, i] + dh[b, d] / 6.0 * ksum + h / 6.0 * dksum
                    dX[b, d, k + 1, i] = dx[d, i]
        for j in range(n + 1, dX.shape[2]):
            for d in range(D):
                for i in range(7):
                    dX[b, d, j, i] = dx[d, i]


def integrate_tangent(x0, dt, nsteps, u, dx0, du, dh, p) -> np.ndarray:
    """Python entry to :func:`tangent_kernel`: x0 (B, 7), dt/nsteps (B,), u (B, W) half-step
    elevators, dx0 (B, D, 7), du (B, D, W), dh (B, D) -> dX (B, D, max(nsteps) + 1, 7)."""
    x0 = np.ascontiguousarray(np.atleast_2d(x0), dtype=np.float64)
    B = x0.shape[0]
    dt = np.ascontiguousarray(np.broadcast_to(np.asarray(dt, dtype=np.float64), (B,)))
    nsteps = np.ascontiguousarray(np.broadcast_to(np.asarray(nsteps, dtype=np.int64), (B,)))
    dx0 = np.ascontiguousarray(dx0, dtype=np.float64)
    D = dx0.shape[1]
    u = np.ascontiguousarray(u, dtype=np.float64)
    if u.shape[0] != B or u.shape[1] < 2 * nsteps.max() + 1:
        raise ValueError("u: need shape (B, 2*max(nsteps)+1) of half-step control samples")
    dX = np.empty((B, D, int(nsteps.max()) + 1, 7))
    tangent_kernel(x0, dt, nsteps, u, dx0, np.ascontiguousarray(du, dtype=np.float64),
                   np.ascontiguousarray(dh, dtype=np.float64), np.full(B, D, dtype=np.int64),
                   np.ascontiguousarray(p, dtype=np.float64), dX)
    return dX
