"""Directional derivatives of a problem's functions and of its RK4 flight, for the CVP's exact
sensitivities (``CVPOptions.sensitivities="exact"``).

The flight's sensitivities are the derivative of the RK4 recursion itself (the discrete
variational equations, "internal numerical differentiation"): every RK4 stage of the tangent
integration is the directional derivative of the stage of the flight, so the result is the
exact derivative of the discretized shooting map, not of the ODE.

Each function of the problem (the dynamics, each path constraint, the stop, the ends' functions)
gets its directional derivatives (Jacobian-vector products) from the first of:

* ``"analytic"``: derivatives the problem supplies (:class:`Derivatives`, ``OCP.derivatives``);
* ``"complex_step"``: Im f(x + i h v) / h with h = 1e-30, exact to rounding, where the function
  is complex-safe: it takes complex arrays and its complex step agrees with central differences
  at a test point (:func:`complex_safe`; ``abs``, ``float()`` or a compiled kernel make it
  fail);
* ``"central_differences"``: (f(x + e v) - f(x - e v)) / (2 e), e = 1e-6 relative.

:class:`Tangents` makes the choice once per problem and reports it (``methods``).
"""
from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

#: the complex step (its imaginary part is never subtracted from anything, so any tiny step works)
CS_STEP = 1e-30
#: the central differences' step relative to the point's size over the direction's
CD_STEP = 1e-6
#: a complex step passes the safety check when it agrees with central differences to this (relative)
CS_CHECK_TOL = 1e-5
METHODS = ("analytic", "complex_step", "central_differences")


@dataclass(frozen=True)
class Derivatives:
    """Derivatives a problem supplies for the CVP's exact sensitivities (``OCP.derivatives``):
    each a directional derivative, vectorized over stacked points like the function it
    differentiates.  Fields left None are taken by complex step or central differences.

    Parameters
    ----------
    dynamics : callable, optional
        ``(x, u, t, dx, du, dt) -> (..., n_x)``: (df/dx) dx + (df/du) du + (df/dt) dt.
    path : mapping, optional
        Path-constraint name -> ``(x, u, t, dx, du, dt) -> (...)``.
    stop : callable, optional
        ``(x, dx) -> (...)``: (dDelta/dx) dx.
    tangent_integrator : callable, optional
        A compiled tangent of ``OCP.integrator``: ``(x0, t0, dt, nsteps, u, dx0, du, dh) -> dX``
        with x0 (B, n_x), dx0 (B, D, n_x), u (B, W, n_u), du (B, D, W, n_u), dh (B, D) the step's
        own derivative (a time-scaled horizon moves it), dX (B, D, max(nsteps) + 1, n_x).
    autonomous : bool
        The dynamics do not depend on t (then a time-scaled horizon keeps the tangent integrator,
        which is told the step's derivative but not the start time's).

    These are used on the problem as stated and through a time-scaled horizon; where the
    lowering rewrites the functions otherwise (static parameters, a running cost, no control)
    the rewritten ones are differentiated by complex step or central differences.
    """
    dynamics: Callable | None = None
    path: Mapping[str, Callable] = field(default_factory=dict)
    stop: Callable | None = None
    tangent_integrator: Callable | None = None
    autonomous: bool = False


def _complex_point(args, directions) -> list:
    """The arguments a + i h d (h = CS_STEP; an argument without a direction as it is)."""
    return [a if d is None else np.asarray(a, dtype=float) + 1j * CS_STEP * np.asarray(d, dtype=float)
            for a, d in zip(args, directions)]


def complex_step(fun, args, directions) -> np.ndarray:
    """Im fun(a + i h d, ...) / h: the directional derivative of ``fun`` at the real ``args``
    along ``directions`` (one per argument, None for an argument held fixed)."""
    return np.imag(np.asarray(fun(*_complex_point(args, directions)))) / CS_STEP


def central_difference(fun, args, directions) -> np.ndarray:
    """(fun(a + e d) - fun(a - e d)) / (2 e) with one step e per point (the leading axes of the
    first argument but its last): CD_STEP times the point's size over the direction's."""
    lead = np.shape(args[0])[:-1]
    size, dsize = np.zeros(lead), np.zeros(lead)
    for a, d in zip(args, directions):
        if d is not None:
            size = size + _point_size(np.asarray(a, dtype=float), len(lead))
            dsize = dsize + _point_size(np.asarray(d, dtype=float), len(lead))
    e = CD_STEP * (1.0 + size) / np.where(dsize > 0, dsize, 1.0)

    def shifted(sign):
        out = []
        for a, d in zip(args, directions):
            if d is None:
                out.append(a)
                continue
            d = np.asarray(d, dtype=float)
            step = e.reshape(e.shape + (1,) * max(d.ndim - e.ndim, 0)) if d.ndim >= e.ndim else e
            out.append(np.asarray(a, dtype=float) + sign * step * d)
        return out
    diff = np.asarray(fun(*shifted(1.0)), dtype=float) - np.asarray(fun(*shifted(-1.0)), dtype=float)
    scale = e.reshape(e.shape + (1,) * max(diff.ndim - e.ndim, 0)) if diff.ndim >= e.ndim else e
    return diff / (2.0 * scale)


def _point_size(a: np.ndarray, n_lead: int) -> np.ndarray:
    """max |a| over each point's own axes (those after the first ``n_lead``)."""
    a = np.abs(a)
    return a.max(axis=tuple(range(n_lead, a.ndim))) if a.ndim > n_lead else a


def complex_safe(fun, args, directions) -> bool:
    """Whether ``fun`` is complex-safe at ``args``: it takes complex arrays without raising, its
    real part is fun's value, and its complex step along ``directions`` agrees with central
    differences to CS_CHECK_TOL."""
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")       # a ComplexWarning is the failure looked for
            value = np.asarray(fun(*args), dtype=float)
            out = np.asarray(fun(*_complex_point(args, directions)))
            if not np.iscomplexobj(out) or out.shape != value.shape or not np.all(np.isfinite(out)):
                return False
            cs = np.imag(out) / CS_STEP
            cd = central_difference(fun, args, directions)
    except Exception:           # any failure on complex input: not complex-safe
        return False
    ok_value = np.allclose(np.real(out), value, rtol=1e-12, atol=1e-300)
    ref = np.max(np.abs(cd), initial=0.0) + np.max(np.abs(value), initial=0.0) * 1e-8
    return bool(ok_value and np.all(np.isfinite(cd)) and np.max(np.abs(cs - cd), initial=0.0)
                <= CS_CHECK_TOL * max(ref, 1e-300))


class Tangents:
    """The directional derivatives of a (lowered) problem's functions, each by the method chosen
    for it (``methods``: function name -> one of :data:`METHODS`), and the tangent RK4.

    The choice is made at a test point near x0 (x0 plus a thousandth of the state scales in a
    seeded random direction, the control near the middle of its finite bounds, t = t_max/10); the
    ends' functions' rule when they are first differentiated (:meth:`ends_rule`)."""

    def __init__(self, ocp):
        self.ocp = ocp
        d = ocp.derivatives
        rng = np.random.default_rng(0)
        x = np.tile(ocp.x0, (2, 1)) + 1e-3 * ocp.x_scale * rng.standard_normal((2, ocp.n_x))
        u0 = 0.5 * (np.where(np.isfinite(ocp.u_lower), ocp.u_lower, 0.0)
                    + np.where(np.isfinite(ocp.u_upper), ocp.u_upper, 0.0))
        u = np.tile(u0, (2, 1)) + 1e-3 * ocp.u_scale * rng.standard_normal((2, ocp.n_u))
        t = np.full(2, 0.1 * ocp.t_max)
        dx = ocp.x_scale * rng.standard_normal((2, ocp.n_x))
        du = ocp.u_scale * rng.standard_normal((2, ocp.n_u))
        self.methods: dict[str, str] = {}
        self._dyn = self._choose("dynamics", None if d is None else d.dynamics, ocp.dynamics,
                                 (x, u, t), (dx, du, None))
        self._path = [self._choose(f"path:{pc.name}", None if d is None else d.path.get(pc.name), pc.fun,
                                   (x, u, t), (dx, du, None)) for pc in ocp.path]
        self._stop = None if ocp.stop is None else self._choose(
            "stop", None if d is None else d.stop, ocp.stop, (x,), (dx,), analytic_time=False)
        # without a compiled tangent the flight's tangent is the generic RK4's on OCP.dynamics (for
        # a problem with a compiled integrator: the same recursion, to rounding)
        self._integrator = None if d is None else d.tangent_integrator
        self.methods["flight"] = "analytic" if self._integrator is not None else "rk4_tangent"

    def _choose(self, name, analytic, fun, args, dirs, analytic_time=True):
        if analytic is not None:
            self.methods[name] = "analytic"
            if analytic_time:
                return lambda x, u, t, dx, du: analytic(x, u, t, dx, du, np.zeros(np.shape(t)))
            return analytic
        method = "complex_step" if complex_safe(fun, args, dirs) else "central_differences"
        self.methods[name] = method
        rule = complex_step if method == "complex_step" else central_difference
        if len(args) == 1:
            return lambda x, dx: rule(fun, (x,), (dx,))
        return lambda x, u, t, dx, du: rule(fun, (x, u, t), (dx, du, None))

    def ends_rule(self, fun, args, dirs):
        """The rule (:func:`complex_step` or :func:`central_difference`) for a function of one
        point (the objective and boundary rows at (x_0, x_f, t_f)), chosen at its first call by
        :func:`complex_safe` at ``args`` along ``dirs`` and reported as ``methods["ends"]``."""
        if "ends" not in self.methods:
            self.methods["ends"] = "complex_step" if complex_safe(fun, args, dirs) else "central_differences"
        return complex_step if self.methods["ends"] == "complex_step" else central_difference

    # -- directional derivatives (time held fixed) ---------------------------------------
    def dynamics(self, x, u, t, dx, du) -> np.ndarray:
        """(df/dx) dx + (df/du) du at stacked points."""
        x, u, t, dx, du = _broadcast(x, u, t, dx, du)
        return self._dyn(x, u, t, dx, du)

    def path(self, k: int, x, u, t, dx, du) -> np.ndarray:
        """The directional derivative of path constraint k's function."""
        x, u, t, dx, du = _broadcast(x, u, t, dx, du)
        return self._path[k](x, u, t, dx, du)

    def stop(self, x, dx) -> np.ndarray:
        """(dDelta/dx) dx."""
        x, dx = read_only(x, dx)
        return self._stop(x, dx)

    def flight(self, x0, t0, dt, nsteps, u, dx0, du) -> np.ndarray:
        """The tangent flights dX (B, D, max(nsteps) + 1, n_x) of B items along D directions each:
        start-state directions dx0 (B, D, n_x), half-step control directions du (B, D, W, n_u)."""
        if self._integrator is not None:
            return self._integrator(x0, t0, dt, nsteps, u, dx0, du, np.zeros(dx0.shape[:2]))
        return rk4_tangent(self.ocp.dynamics, self.dynamics, x0, t0, dt, nsteps, u, dx0, du)


def read_only(*arrays) -> tuple:
    """The arrays as floats broadcast to their common shape, as read-only views (not
    ``np.broadcast_arrays``' writeable ones, which compiled kernels warn about)."""
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    return tuple(np.broadcast_to(a, shape) for a in arrays)


def _broadcast(x, u, t, dx, du):
    x, dx = read_only(x, dx)
    lead = x.shape[:-1]
    u = np.broadcast_to(np.asarray(u, dtype=float), lead + (np.shape(u)[-1],))
    du = np.broadcast_to(np.asarray(du, dtype=float), u.shape)
    return x, u, np.broadcast_to(np.asarray(t, dtype=float), lead), dx, du


def rk4_tangent(dynamics, jvp, x0, t0, dt, nsteps, u, dx0, du) -> np.ndarray:
    """The derivative of :func:`sqpglide.ocp.problem.rk4_batch` along directions: per step, each
    RK4 stage's directional derivative from ``jvp(x, u, t, dx, du)`` at that stage.  Shapes as
    :meth:`Tangents.flight`; an item with fewer steps holds its last tangent."""
    x = np.array(x0, dtype=float)
    dx = np.array(dx0, dtype=float)
    B, D = dx.shape[:2]
    t0 = np.broadcast_to(np.asarray(t0, dtype=float), (B,))
    dtv = np.broadcast_to(np.asarray(dt, dtype=float), (B,))
    nsteps = np.broadcast_to(np.asarray(nsteps), (B,))
    nmax = int(nsteps.max())
    dX = np.empty((B, D, nmax + 1, x.shape[1]))
    dX[:, :, 0] = dx
    h = dtv[:, None]
    hd = dtv[:, None, None]
    for k in range(nmax):
        t = t0 + k * dtv
        u0, um, u1 = u[:, 2 * k], u[:, 2 * k + 1], u[:, 2 * k + 2]
        du0, dum, du1 = du[:, :, 2 * k], du[:, :, 2 * k + 1], du[:, :, 2 * k + 2]
        tt = np.broadcast_to(t[:, None], (B, D))
        tm = np.broadcast_to((t + 0.5 * dtv)[:, None], (B, D))
        k1 = dynamics(x, u0, t)
        dk1 = jvp(x[:, None], u0[:, None], tt, dx, du0)
        x2 = x + 0.5 * h * k1
        k2 = dynamics(x2, um, t + 0.5 * dtv)
        dk2 = jvp(x2[:, None], um[:, None], tm, dx + 0.5 * hd * dk1, dum)
        x3 = x + 0.5 * h * k2
        k3 = dynamics(x3, um, t + 0.5 * dtv)
        dk3 = jvp(x3[:, None], um[:, None], tm, dx + 0.5 * hd * dk2, dum)
        x4 = x + h * k3
        dk4 = jvp(x4[:, None], u1[:, None], np.broadcast_to((t + dtv)[:, None], (B, D)), dx + hd * dk3, du1)
        active = (k < nsteps)
        x = np.where(active[:, None], x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + dynamics(x4, u1, t + dtv)), x)
        dx = np.where(active[:, None, None], dx + hd / 6.0 * (dk1 + 2 * dk2 + 2 * dk3 + dk4), dx)
        dX[:, :, k + 1] = dx
    return dX


def scaled_derivatives(d: Derivatives | None, dynamics, n: int) -> Derivatives | None:
    """The problem's derivatives on the time-scaled horizon of
    :func:`sqpglide.ocp.lowering.time_scaled` (x = (x, t_f), dx/ds = t_f f(x, u, t_f s), f the
    problem's ``dynamics``): the dynamics' and the path functions' with the tangent of
    t = t_f s, the stop's as they are, the tangent integrator (autonomous dynamics only) on
    steps t_f ds whose tangent is dt_f ds."""
    if d is None:
        return None

    def scaled_dynamics(x, u, s, dx, du, ds):
        tf, dtf = x[..., n:], dx[..., n:]
        t, dt = tf[..., 0] * s, dtf[..., 0] * s + tf[..., 0] * ds
        f = dtf * dynamics(x[..., :n], u, t) + tf * d.dynamics(x[..., :n], u, t, dx[..., :n], du, dt)
        return np.concatenate([f, np.zeros_like(tf)], axis=-1)

    def path(fun):
        return lambda x, u, s, dx, du, ds: fun(x[..., :n], u, x[..., n] * s, dx[..., :n], du,
                                               dx[..., n] * s + x[..., n] * ds)

    def integrator(x0, t0, dt, nsteps, u, dx0, du, dh):
        tf, dtf = x0[:, n], dx0[:, :, n]
        dX = d.tangent_integrator(np.ascontiguousarray(x0[:, :n]), np.asarray(t0) * tf,
                                  np.asarray(dt) * tf, nsteps, u, np.ascontiguousarray(dx0[:, :, :n]), du,
                                  dh + np.asarray(dt)[:, None] * dtf)
        return np.concatenate([dX, np.broadcast_to(dtf[:, :, None, None], dX.shape[:3] + (1,))], axis=-1)

    return dataclasses.replace(
        d, dynamics=None if d.dynamics is None else scaled_dynamics,
        path={k: path(f) for k, f in d.path.items()},
        tangent_integrator=integrator if (d.tangent_integrator is not None and d.autonomous) else None)
