"""The forms an :class:`~sqpglide.ocp.problem.OCP` is handed to a transcription in.

A transcription knows free initial states, boundary rows on (x0, x_f, t_f), a fixed horizon or
a stopping manifold and (collocation only) a free final time.  What the user states beyond that
is rewritten here into those terms, and the answers are mapped back (:class:`Lowering`):

* static parameters p become constant states (dp/dt = 0) whose initial values are free within
  the parameter bounds (:func:`parameters_as_states`);
* a running cost L becomes a quadrature state after them, q' = L, q(0) = 0, whose final value
  the objective adds (:func:`running_cost_as_state`);
* a problem without controls gets one, fixed at zero by its bounds, that no function sees
  (:func:`with_a_control`);
* a free final time t_f in (lower, upper) becomes, for CVP, a constant state on the normalized
  horizon s = t / t_f in [0, 1], with every time derivative multiplied by t_f
  (:func:`time_scaled`); collocation keeps t_f as its own variable.

:func:`autoscaled` chooses the scales the user left unset, and :class:`BoundaryRows` turns the
boundary constraints (:func:`boundary_rows`) and the interior-time ones (:func:`interior_rows`)
into scaled equality and inequality rows for every transcription.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .problem import OCP, BoundaryConstraint, InteriorConstraint, PathConstraint
from .tangents import scaled_derivatives

#: a scale chosen from values smaller than this (relative to the largest state scale, or
#: absolutely for scalars) falls back to 1
SCALE_FLOOR = 1e-8


@dataclass(frozen=True)
class Lowering:
    """How a lowered problem maps back to the user's: the user's problem, the lowered one, the
    user's state count, the columns of the parameters (as states) and of t_f (a state when the
    horizon is normalized, else None)."""
    user: OCP
    ocp: OCP
    n_x: int
    p_cols: np.ndarray
    tf_col: int | None

    def parameters(self, x0) -> np.ndarray:
        """The static parameters, read from the lowered initial state."""
        return np.asarray(x0, dtype=float)[self.p_cols].copy()

    def t_f(self, x_f, t_f: float) -> float:
        """The user's final time from the lowered final state and final time."""
        return float(x_f[self.tf_col]) if self.tf_col is not None else float(t_f)

    def span(self, dt: float | None) -> float | None:
        """A time span of the user's problem (a step, a sample spacing, a window) on the
        lowered horizon: divided by t_f's upper bound when the horizon is normalized, as
        the CVP takes its time-span options (:class:`sqpglide.cvp.options.CVPOptions`); None stays None."""
        if dt is None or self.tf_col is None:
            return dt
        return float(dt) / float(self.user.final_time[1])

    def times(self, t, x_f) -> np.ndarray:
        """The user's times of lowered times t."""
        t = np.asarray(t, dtype=float)
        return t * float(x_f[self.tf_col]) if self.tf_col is not None else t


class LoweredResult:
    """The initial state and the parameters of a solve on a lowered problem, in the user's
    terms (a mixin of the result classes: they hold ``transcription``, ``z`` and ``lowering``)."""

    @property
    def x0(self) -> np.ndarray:
        """The initial state (free components as optimized), the problem's states only."""
        x = self.transcription.initial_state(self.z)
        return x[:self.lowering.n_x] if self.lowering is not None else x

    @property
    def parameters(self) -> np.ndarray:
        """The static parameters (empty without)."""
        if self.lowering is None:
            return np.zeros(0)
        return self.lowering.parameters(self.transcription.initial_state(self.z))


def lower(ocp: OCP, *, normalize_time: bool, t_guess: float | None = None) -> Lowering:
    """The lowered form of ``ocp``: parameters as states, and with ``normalize_time`` a free
    final time as a state on s in [0, 1] (its guess ``t_guess``, default the middle of the
    interval)."""
    low = with_a_control(running_cost_as_state(parameters_as_states(ocp)))
    n = ocp.n_x
    tf_col = None
    if normalize_time and ocp.free_final_time:
        low = time_scaled(low, t_guess)
        tf_col = low.n_x - 1
    return Lowering(ocp, low, n, np.arange(n, n + ocp.n_p), tf_col)


def parameters_as_states(ocp: OCP) -> OCP:
    """``ocp`` with its static parameters appended to the state as constants whose initial
    values are free within the parameter bounds; functions no longer take p."""
    if ocp.n_p == 0:
        return ocp
    n = ocp.n_x

    def split(x):
        return x[..., :n], x[..., n:]

    def dynamics(x, u, t):
        xs, p = split(x)
        return np.concatenate([ocp.dynamics(xs, u, t, p), np.zeros_like(p)], axis=-1)

    path = [dataclasses.replace(pc, fun=_path_with_p(pc.fun, n)) for pc in ocp.path]
    boundary = [dataclasses.replace(b, fun=_boundary_with_p(b.fun, n)) for b in ocp.boundary]
    stop = None if ocp.stop is None else (lambda x: ocp.stop(*split(x)))
    cost = None if ocp.running_cost is None else _path_with_p(ocp.running_cost, n)
    interior = None if ocp.interior_cost is None else (lambda X: ocp.interior_cost(X[:, :n], X[0, n:]))
    conditions = [dataclasses.replace(c, fun=lambda X, f=c.fun: f(X[:, :n], X[0, n:])) for c in ocp.interior]
    unset = set(ocp.unset_scales) - {"x_scale", "p_scale"}
    if "x_scale" in ocp.unset_scales:
        unset |= {f"x_scale[{i}]" for i in range(n)}
    if "p_scale" in ocp.unset_scales:
        unset |= {f"x_scale[{n + i}]" for i in range(ocp.n_p)}
    names = tuple(ocp.state_names) + tuple(ocp.parameter_names or (f"p{i}" for i in range(ocp.n_p))) \
        if ocp.state_names else ()
    return dataclasses.replace(
        ocp, dynamics=dynamics, x0=np.r_[ocp.x0, ocp.p0], x0_lower=np.r_[ocp.x0_lower, ocp.p_lower],
        x0_upper=np.r_[ocp.x0_upper, ocp.p_upper], x_scale=np.r_[ocp.x_scale, ocp.p_scale],
        objective=lambda xf, tf: ocp.objective(xf[:n], tf, xf[n:]), path=path, boundary=boundary,
        stop=stop, running_cost=cost, interior_cost=interior, interior=conditions, p0=None, p_lower=None,
        p_upper=None,
        p_scale=None, parameter_names=(), derivatives=None,
        state_names=names, unset_scales=frozenset(unset),
        symbolic=None if ocp.symbolic is None else _symbolic_with_p(ocp.symbolic, n, ocp.n_p))


def running_cost_as_state(ocp: OCP) -> OCP:
    """``ocp`` (its parameters already states) with its running cost L as a last quadrature
    state q' = L(x, u, t), q(0) = 0, and the objective phi(x_f, t_f) + q(t_f); every other
    function sees the states without q.  The CasADi twin keeps up when it gives a
    ``running_cost`` of its own, else there is none."""
    if ocp.running_cost is None:
        return ocp
    if ocp.integrator is not None:
        raise ValueError("OCP.integrator: a compiled integrator cannot take a running cost")
    n, L = ocp.n_x, ocp.running_cost
    cut = lambda x: x[..., :n]

    def dynamics(x, u, t):
        xs = cut(x)
        cost = np.broadcast_to(np.asarray(L(xs, u, t), dtype=float), xs.shape[:-1])
        return np.concatenate([ocp.dynamics(xs, u, t), cost[..., None]], axis=-1)

    path = [dataclasses.replace(pc, fun=lambda x, u, t, f=pc.fun: f(cut(x), u, t)) for pc in ocp.path]
    boundary = [dataclasses.replace(b, fun=lambda x0, xf, tf, f=b.fun: f(x0[:n], xf[:n], tf))
                for b in ocp.boundary]
    unset = set(ocp.unset_scales) - {"x_scale"}
    unset |= {f"x_scale[{i}]" for i in range(n)} if "x_scale" in ocp.unset_scales else set()
    names = tuple(ocp.state_names) + ("running cost",) if ocp.state_names else ()
    return dataclasses.replace(
        ocp, dynamics=dynamics, x0=np.r_[ocp.x0, 0.0], x0_lower=np.r_[ocp.x0_lower, 0.0],
        x0_upper=np.r_[ocp.x0_upper, 0.0], x_scale=np.r_[ocp.x_scale, 1.0],
        objective=lambda xf, tf: ocp.objective(xf[:n], tf) + xf[n], path=path, boundary=boundary,
        stop=None if ocp.stop is None else (lambda x: ocp.stop(cut(x))), running_cost=None,
        interior_cost=None if ocp.interior_cost is None else (lambda X: ocp.interior_cost(X[:, :n])),
        interior=[dataclasses.replace(c, fun=lambda X, f=c.fun: f(X[:, :n])) for c in ocp.interior],
        quadrature=tuple(ocp.quadrature) + (n,), state_names=names, derivatives=None,
        unset_scales=frozenset(unset | {f"x_scale[{n}]"}),
        symbolic=None if ocp.symbolic is None else _symbolic_with_cost(ocp.symbolic, n))


def _symbolic_with_cost(symbolic, n: int):
    """The CasADi twin of :func:`running_cost_as_state` from the twin's ``running_cost``; None
    when it has none (no IPOPT twin then)."""
    def twin():
        import casadi as ca
        sym = symbolic()
        if sym.get("running_cost") is None:
            raise ValueError("OCP.symbolic: the twin has no running_cost")
        L = sym["running_cost"]
        return {"dynamics": lambda x, u, t: ca.vertcat(sym["dynamics"](x[:n], u, t), L(x[:n], u, t)),
                "path": [lambda x, u, t, f=f: f(x[:n], u, t) for f in sym.get("path", [])],
                "stop": None if sym.get("stop") is None else (lambda x: sym["stop"](x[:n])),
                "objective": lambda xf, tf: sym["objective"](xf[:n], tf) + xf[n],
                "boundary": [lambda x0, xf, tf, f=f: f(x0[:n], xf[:n], tf) for f in sym.get("boundary", [])],
                "interior_cost": None if sym.get("interior_cost") is None else (
                    lambda X: sym["interior_cost"](X[:, :n])),
                "interior": [lambda X, f=f: f(X[:, :n]) for f in sym.get("interior", [])]}
    return twin


def with_a_control(ocp: OCP) -> OCP:
    """A problem without controls with one, fixed at 0 by its bounds (the transcriptions take
    controls as variables; the interior point treats a fixed one as a parameter), that its
    functions do not see: they get u[..., :0]."""
    if ocp.n_u:
        return ocp
    none = lambda u: u[..., :0]
    path = [dataclasses.replace(pc, fun=lambda x, u, t, f=pc.fun: f(x, none(u), t)) for pc in ocp.path]
    twin = None
    if ocp.symbolic is not None:
        def twin():
            sym = ocp.symbolic()
            return {**sym, "dynamics": lambda x, u, t: sym["dynamics"](x, u[:0], t),
                    "path": [lambda x, u, t, f=f: f(x, u[:0], t) for f in sym.get("path", [])]}
    return dataclasses.replace(
        ocp, dynamics=lambda x, u, t: ocp.dynamics(x, none(u), t), u_lower=np.zeros(1), u_upper=np.zeros(1),
        u_scale=np.ones(1), path=path, symbolic=twin, derivatives=None,
        unset_scales=frozenset(set(ocp.unset_scales) - {"u_scale"}))


def user_guess(low: Lowering, u_guess):
    """The control guess for the lowered problem: none for a problem without controls."""
    return None if low.user.n_u == 0 else u_guess


def _symbolic_with_p(symbolic, n: int, q: int):
    """The CasADi twin of :func:`parameters_as_states`: the twin's functions, which take p
    last, on the state with the parameters appended."""
    def twin():
        import casadi as ca
        sym = symbolic()
        out = {"dynamics": lambda x, u, t: ca.vertcat(sym["dynamics"](x[:n], u, t, x[n:]), ca.DM.zeros(q)),
               "path": [lambda x, u, t, f=f: f(x[:n], u, t, x[n:]) for f in sym.get("path", [])],
               "stop": None if sym.get("stop") is None else (lambda x: sym["stop"](x[:n], x[n:])),
               "objective": lambda xf, tf: sym["objective"](xf[:n], tf, xf[n:]),
               "boundary": [lambda x0, xf, tf, f=f: f(x0[:n], xf[:n], tf, x0[n:])
                            for f in sym.get("boundary", [])],
               "interior_cost": None if sym.get("interior_cost") is None else (
                   lambda X: sym["interior_cost"](X[:, :n], X[0, n:].T)),
               "interior": [lambda X, f=f: f(X[:, :n], X[0, n:].T) for f in sym.get("interior", [])]}
        return out
    return twin


def _path_with_p(fun, n):
    return lambda x, u, t: fun(x[..., :n], u, t, x[..., n:])


def _boundary_with_p(fun, n):
    return lambda x0, xf, tf: fun(x0[:n], xf[:n], tf, x0[n:])


def time_scaled(ocp: OCP, t_guess: float | None = None) -> OCP:
    """The thesis' time scaling (Eqs. 4.27-4.28): a free-final-time problem on the normalized
    horizon s = t / t_f in [0, 1] with dt/ds = t_f, t_f appended to the state as a constant with
    free initial value in ``final_time``: dx/ds = t_f f(x, u, t_f s).  Its objective, path and
    boundary functions see the physical time."""
    lo, hi = ocp.final_time
    guess = ocp.final_time_guess() if t_guess is None else float(t_guess)
    if not lo <= guess <= hi:
        raise ValueError(f"t_guess: {guess} is outside final_time ({lo}, {hi})")
    n = ocp.n_x

    def dynamics(x, u, s):
        tf = x[..., n:]
        return np.concatenate([tf * ocp.dynamics(x[..., :n], u, tf[..., 0] * s), np.zeros_like(tf)], axis=-1)

    path = [dataclasses.replace(pc, fun=_path_scaled(pc.fun, n)) for pc in ocp.path]
    boundary = [dataclasses.replace(b, fun=_boundary_scaled(b.fun, n)) for b in ocp.boundary]
    unset = set(ocp.unset_scales) - {"x_scale"}
    if "x_scale" in ocp.unset_scales:
        unset |= {f"x_scale[{i}]" for i in range(n)}
    names = tuple(ocp.state_names) + ("t_f",) if ocp.state_names else ()
    return dataclasses.replace(
        ocp, dynamics=dynamics, x0=np.r_[ocp.x0, guess], x0_lower=np.r_[ocp.x0_lower, lo],
        x0_upper=np.r_[ocp.x0_upper, hi], x_scale=np.r_[ocp.x_scale, hi],
        objective=lambda xf, s: ocp.objective(xf[:n], xf[n]), path=path, boundary=boundary,
        final_time=1.0, t_max=None, state_names=names, symbolic=None,
        integrator=None if ocp.integrator is None else _integrator_scaled(ocp.integrator, n),
        derivatives=scaled_derivatives(ocp.derivatives, ocp.dynamics, n),
        unset_scales=frozenset(unset))


def _integrator_scaled(integrator, n: int):
    """A problem's own integrator on the normalized horizon: RK4 with step ds on
    dx/ds = t_f f(x, u, t_f s) is RK4 with step t_f ds on dx/dt = f(x, u, t) (its stages are the
    same), so each item is integrated in physical time, t_f (its last state) carried along."""
    def scaled(x0, t0, dt, nsteps, u):
        x0 = np.asarray(x0, dtype=float)
        tf = x0[:, n]
        X = integrator(x0[:, :n], np.asarray(t0) * tf, np.asarray(dt) * tf, nsteps, u)
        return np.concatenate([X, np.broadcast_to(tf[:, None, None], X.shape[:2] + (1,))], axis=-1)
    return scaled


def _path_scaled(fun, n):
    return lambda x, u, s: fun(x[..., :n], u, x[..., n] * s)


def _boundary_scaled(fun, n):
    return lambda x0, xf, s: fun(x0[:n], xf[:n], xf[n])


# -- boundary rows ---------------------------------------------------------------------------
@dataclass(frozen=True)
class BoundaryRows:
    """The boundary constraints of a (lowered) problem as scaled rows: the values of all
    constraints stacked into one vector v, its components with equal bounds as equality rows
    (v - lower)/scale, the others as inequality rows (v - lower)/scale (finite lower bounds)
    then (upper - v)/scale (finite upper bounds), >= 0 when satisfied.  The same rows serve the
    interior-time constraints (:func:`interior_rows`), whose functions take the states at the
    interior times instead of (x0, x_f, t_f): ``args`` below is what the constraints take."""
    constraints: tuple
    sizes: tuple
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    eq: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @property
    def m_eq(self) -> int:
        return int(self.eq.size)

    @property
    def m_ineq(self) -> int:
        return int(self.lo.size + self.hi.size)

    def stacked(self, *args) -> np.ndarray:
        """All the functions at ``args`` ((x0, x_f, t_f), or the interior states X), one vector."""
        if not self.constraints:
            return np.zeros(0)
        parts = [np.atleast_1d(np.asarray(b.fun(*args))).ravel() for b in self.constraints]
        return np.concatenate([p.astype(np.result_type(p, float)) for p in parts])

    def rows(self, *args) -> tuple[np.ndarray, np.ndarray]:
        """(equality rows, inequality rows) at ``args`` ((x0, x_f, t_f), or X)."""
        v = self.stacked(*args)
        eq = (v[self.eq] - self.lower[self.eq]) / self.scale[self.eq]
        ineq = np.r_[(v[self.lo] - self.lower[self.lo]) / self.scale[self.lo],
                     (self.upper[self.hi] - v[self.hi]) / self.scale[self.hi]]
        return eq, ineq

    def names(self) -> list:
        """Per stacked component, ``name[i]``."""
        return [f"{b.name}[{i}]" for b, m in zip(self.constraints, self.sizes) for i in range(m)]


def boundary_rows(ocp: OCP) -> BoundaryRows:
    """The :class:`BoundaryRows` of a problem without parameters (a lowered one), sized by one
    evaluation at (x0, x0, t_max)."""
    if ocp.n_p:
        raise ValueError("boundary_rows: lower the parameters first (parameters_as_states)")
    return _rows_of(tuple(ocp.boundary), lambda: (ocp.x0.copy(), ocp.x0.copy(), float(ocp.t_max)),
                    "BoundaryConstraint")


def interior_rows(ocp: OCP) -> BoundaryRows:
    """The :class:`BoundaryRows` of the interior-time constraints (``OCP.interior``) of a problem
    without parameters, on the states X (J, n_x) at the interior times; sized by one evaluation
    at x0 repeated."""
    if ocp.n_p:
        raise ValueError("interior_rows: lower the parameters first (parameters_as_states)")
    return _rows_of(tuple(ocp.interior), lambda: (np.tile(ocp.x0, (len(ocp.interior_times), 1)),),
                    "InteriorConstraint")


def _rows_of(cons: tuple, point, label: str) -> BoundaryRows:
    """The scaled rows of constraints ``cons``, each sized by its value at ``point()``."""
    sizes, lo, hi, sc = [], [], [], []
    for b in cons:
        m = np.atleast_1d(np.asarray(b.fun(*point()), dtype=float)).size
        sizes.append(m)
        lo.append(np.broadcast_to(np.asarray(b.lower, dtype=float), (m,)))
        hi.append(np.broadcast_to(np.asarray(b.upper, dtype=float), (m,)))
        sc.append(np.broadcast_to(np.asarray(1.0 if b.scale is None else b.scale, dtype=float), (m,)))
    lo = np.concatenate(lo) if cons else np.zeros(0)
    hi = np.concatenate(hi) if cons else np.zeros(0)
    sc = np.concatenate(sc) if cons else np.zeros(0)
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise ValueError(f"{label}.lower/upper: NaN or a lower bound above the upper one")
    if np.any(~np.isfinite(sc)) or np.any(sc <= 0):
        raise ValueError(f"{label}.scale: scales must be positive and finite")
    eq = np.flatnonzero(lo == hi)
    ineq = lo < hi
    return BoundaryRows(cons, tuple(sizes), lo, hi, sc, eq, np.flatnonzero(ineq & np.isfinite(lo)),
                        np.flatnonzero(ineq & np.isfinite(hi)))


# -- automatic scaling -----------------------------------------------------------------------
def guess_control(ocp: OCP, u_guess, nodes=None):
    """An initial guess's control as a function of time: ``u_guess`` a callable of t, a
    constant (n_u,), or nodal values (N, n_u) on ``nodes`` (linear between them); None: the
    middle of the control box."""
    if callable(u_guess):
        return u_guess
    U = np.asarray(ocp.default_control() if u_guess is None else u_guess, dtype=float).reshape(-1, ocp.n_u)
    if nodes is None or U.shape[0] != np.size(nodes):
        return lambda t: np.tile(U[0], (np.size(t), 1))
    return lambda t: np.stack([np.interp(t, nodes, U[:, c]) for c in range(ocp.n_u)], axis=-1)


def guess_trajectory(ocp: OCP, control, horizon: float | None = None, n: int = 400):
    """One forward RK4 pass from x0 with ``control(t) -> (k, n_u)`` over ``horizon`` (default
    t_max): times (n+1,), states (n+1, n_x), controls (n+1, n_u)."""
    T = float(ocp.t_max if horizon is None else horizon)
    h = T / n
    th = 0.5 * h * np.arange(2 * n + 1)
    u = np.asarray(control(th), dtype=float).reshape(th.size, ocp.n_u)
    with np.errstate(all="ignore"):
        X = ocp.integrate(ocp.x0[None], np.zeros(1), np.array([h]), np.array([n]), u[None])[0]
    return h * np.arange(n + 1), X, u[::2]


def _typical(values, bounds=()) -> float:
    """A scale: the largest finite bound or value magnitude, 1 when that is (nearly) zero or not
    finite."""
    v = np.abs(np.asarray(values, dtype=float)).ravel()
    v = v[np.isfinite(v)]
    b = [abs(float(x)) for x in np.ravel(bounds) if np.isfinite(x)]
    s = max([float(v.max()) if v.size else 0.0] + b)
    return s if np.isfinite(s) and s > SCALE_FLOOR else 1.0


def autoscaled(ocp: OCP, t, X, U) -> OCP:
    """``ocp`` with every scale it left unset chosen from the bounds and from the guess
    trajectory (t, X, U) -- one evaluation of each function along it:

    * a state's scale: its largest magnitude along the guess and in its finite initial bounds;
    * a control's: its largest finite bound, else its largest guess magnitude;
    * the objective's: its magnitude at the guess's end; the stop's: the stop function's largest
      magnitude along the guess;
    * a path constraint's: its largest finite bound or value magnitude along the guess;
    * a boundary constraint's (per component): its largest finite bound or value magnitude at
      the guess's ends; an interior-time constraint's the same at the guess's states at the
      interior times (linear between its samples).

    A magnitude below ``SCALE_FLOOR`` gives 1.  Scales the user set are kept."""
    unset = ocp.unset_scales
    if not unset:
        return ocp
    changes = {}
    finite = np.all(np.isfinite(X), axis=1)
    Xg, Ug, tg = X[finite], U[finite], t[finite]
    if not Xg.shape[0]:
        return ocp
    xs = ocp.x_scale.copy()
    for i in range(ocp.n_x):
        if "x_scale" in unset or f"x_scale[{i}]" in unset:
            bounds = [ocp.x0_lower[i], ocp.x0_upper[i]]
            xs[i] = _typical(Xg[:, i], bounds)
    changes["x_scale"] = xs
    if "u_scale" in unset:
        us = ocp.u_scale.copy()
        for c in range(ocp.n_u):
            lo, hi = ocp.u_lower[c], ocp.u_upper[c]
            us[c] = _typical([], [lo, hi]) if np.isfinite(lo) and np.isfinite(hi) else _typical(Ug[:, c])
        changes["u_scale"] = us
    with np.errstate(all="ignore"):
        if "objective_scale" in unset:
            changes["objective_scale"] = _typical([ocp.objective(Xg[-1].copy(), float(tg[-1]))])
        if "stop_scale" in unset and ocp.stop is not None:
            changes["stop_scale"] = _typical(ocp.stop(Xg))
        path = []
        for pc in ocp.path:
            if f"path:{pc.name}" in unset:
                pc = dataclasses.replace(pc, scale=_typical(pc.fun(Xg, Ug, tg), [pc.lower, pc.upper]))
            path.append(pc)
        changes["path"] = path
        changes["boundary"] = [_scaled(b, (Xg[0].copy(), Xg[-1].copy(), float(tg[-1])))
                               for b in ocp.boundary]
        if ocp.interior:
            Xj = np.stack([np.interp(ocp.interior_times, tg, Xg[:, i]) for i in range(ocp.n_x)], axis=1)
            changes["interior"] = [_scaled(c, (Xj.copy(),)) for c in ocp.interior]
    changes["unset_scales"] = frozenset()
    return dataclasses.replace(ocp, **changes)


def _scaled(c, args: tuple):
    """A boundary or interior-time constraint with an unset scale chosen per component from its
    value at ``args`` and its finite bounds (see :func:`autoscaled`); a set scale is kept."""
    if c.scale is not None:
        return c
    v = np.atleast_1d(np.asarray(c.fun(*args), dtype=float))
    lo = np.broadcast_to(np.asarray(c.lower, dtype=float), v.shape)
    hi = np.broadcast_to(np.asarray(c.upper, dtype=float), v.shape)
    return dataclasses.replace(c, scale=np.array([_typical([v[i]], [lo[i], hi[i]]) for i in range(v.size)]))


__all__ = ["Lowering", "LoweredResult", "lower", "guess_control", "parameters_as_states", "time_scaled",
           "running_cost_as_state", "with_a_control", "user_guess",
           "BoundaryRows", "boundary_rows", "interior_rows", "guess_trajectory", "autoscaled",
           "BoundaryConstraint", "InteriorConstraint", "PathConstraint"]
