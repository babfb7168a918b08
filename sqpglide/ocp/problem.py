"""A generic optimal control problem, described once and handed to any transcription.

    minimize   phi(x(t_f), t_f [, p])                             (Mayer, 4.4 / 4.40)
    subject to dx/dt = f(x, u, t [, p]),  x(0) = x0               (4.13, 4.29-4.30)
               x0_lower <= x(0) <= x0_upper                       (free initial states)
               u_lo <= u(t) <= u_hi                               (4.37, 4.44)
               lo_k <= g_k(x, u, t [, p]) <= hi_k                 (path, 4.36, 4.41-4.43)
               lo_b <= b(x(0), x(t_f), t_f [, p]) <= hi_b         (boundary conditions)
               lo_c <= c(x(t_1), ..., x(t_J) [, p]) <= hi_c       (interior-time conditions)
               p_lower <= p <= p_upper                            (static parameters)
    with t_f fixed (``final_time`` a number), free in an interval (``final_time=(lo, hi)``), or
    given by a stopping manifold Delta(x) = 0 (4.31):
               t_f = t_s = first crossing of Delta = 0 from above, t_s <= t_max  (4.32-4.34)

A Lagrange objective is the integral of ``running_cost(x, u, t [, p])`` over [0, t_f], added to
phi (the solvers integrate it as a quadrature state of their own, as aleph in 4.39; an
augmented state listed in ``quadrature`` and read in ``objective`` does the same by hand).  A
problem without controls leaves ``u_lower``/``u_upper`` out (its functions get u of shape
(..., 0)).

Static parameters (``p0`` given): every function of the problem receives p as its last
argument -- ``dynamics(x, u, t, p)``, ``PathConstraint.fun(x, u, t, p)``, ``stop(x, p)``,
``objective(x_f, t_f, p)``, ``BoundaryConstraint.fun(x0, x_f, t_f, p)``,
``InteriorConstraint.fun(X, p)`` -- with p broadcast like
x ((..., n_p) where x is (..., n_x)).  Without parameters they take the arguments without p.

Scales left unset (None) are chosen by the solvers from the bounds, the initial guess and a
first evaluation along it (:func:`autoscaled`); a transcription built directly uses 1 for them.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np


@dataclass
class PathConstraint:
    """lower <= fun(x, u, t) <= upper along the trajectory.

    Parameters
    ----------
    name : str
        Names the constraint in reports, errors and ``CVPOptions.refine``.
    fun : callable
        ``fun(x, u, t[, p]) -> (...)``, vectorized over stacked points like ``OCP.dynamics``.
    lower, upper : float
        The bounds (``-inf``/``inf`` for none).
    scale : float, optional
        A typical size (None: chosen along the initial guess, :func:`sqpglide.ocp.lowering.autoscaled`).
    report : callable
        Converts a value to the units it is reported in (e.g. radians to degrees).
    unit : str
        The name of that unit.
    """
    name: str
    fun: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    lower: float = -np.inf
    upper: float = np.inf
    scale: float | None = None
    #: convert to user units (e.g. degrees) when reporting, and the unit's name
    report: Callable[[np.ndarray], np.ndarray] = field(default=lambda v: v)
    unit: str = ""


@dataclass
class Conditions:
    """lower <= fun(...) <= upper: m conditions at given instants, the fields that
    :class:`BoundaryConstraint` and :class:`InteriorConstraint` share.

    Parameters
    ----------
    name : str
        Names the constraint in reports and errors.
    fun : callable
        Returns the m values (what it takes: the subclass says).
    lower, upper : float or ndarray, shape (m,)
        The bounds; the default 0, 0 makes it the equality fun = 0.
    scale : float or ndarray, shape (m,), optional
        A typical size (None: chosen along the initial guess, :func:`sqpglide.ocp.lowering.autoscaled`).
    """
    name: str
    fun: Callable
    lower: float | np.ndarray = 0.0
    upper: float | np.ndarray = 0.0
    scale: float | np.ndarray | None = None


@dataclass
class BoundaryConstraint(Conditions):
    """lower <= fun(x0, x_f, t_f) <= upper: m conditions on the initial and the final state and
    the final time.

    Parameters
    ----------
    fun : callable
        ``fun(x0, xf, tf[, p]) -> (m,)`` on one point: x0 and x_f (n_x,) vectors, t_f a float.
    name, lower, upper, scale
        As in :class:`Conditions`.
    """


@dataclass
class InteriorConstraint(Conditions):
    """lower <= fun(X) <= upper: m conditions on the states at the interior times
    (``OCP.interior_times``) -- a waypoint, a measurement matched exactly, a bound at one
    instant.

    Parameters
    ----------
    fun : callable
        ``fun(X[, p]) -> (m,)`` on the states at the interior times, X (J, n_x), their rows in
        time order.
    name, lower, upper, scale
        As in :class:`Conditions`.
    """


def _vector(value, n: int, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        v = np.full(n, float(v))
    if v.shape != (n,):
        raise ValueError(f"{name}: expected {n} values, got shape {v.shape}")
    return v


@dataclass
class OCP:
    """An optimal control problem (the module docstring states it; docs/ocp.md has every field).

    Every field is checked when the problem is made; a malformed one raises a one-line
    ValueError naming it.

    Parameters
    ----------
    dynamics : callable
        ``f(x, u, t[, p]) -> (..., n_x)``, vectorized: x (..., n_x), u (..., n_u), t (...).
    x0 : array_like, shape (n_x,)
        The initial state, or with ``x0_lower``/``x0_upper`` the guess of a free one (bounds per
        component; equal bounds fix it).
    t_max : float, optional
        The horizon without ``final_time``; with ``stop``, the latest stop (Eqs. 4.32-4.34).
    u_lower, u_upper : array_like, shape (n_u,)
        The control box (``-inf``/``inf`` allowed; then give an initial guess); both left out:
        no controls.
    objective : callable
        ``phi(x_f, t_f[, p]) -> float``, minimized (with ``running_cost``, its integral added).
    running_cost : callable, optional
        ``L(x, u, t[, p]) -> (...)``, vectorized: the Lagrange term, integrated over [0, t_f].
    interior_times, interior_cost : sequence of float, callable, optional
        Times t_1 < ... < t_J strictly inside (0, t_f) of a fixed final time (measurement
        times, waypoints), and ``psi(X[, p]) -> float`` of the states there, X (J, n_x), added
        to the objective (a measurement at t_f belongs in ``objective``).  Each t_j is a mesh
        point of the collocation and a shooting node of the CVP.
    interior : sequence of InteriorConstraint
        Conditions on the states at the interior times (with ``interior_times``; the cost may
        then be left out).
    path : sequence of PathConstraint
    boundary : sequence of BoundaryConstraint
    stop : callable, optional
        ``Delta(x[, p]) -> (...)``: t_f is the first crossing of Delta = 0 from above (Eqs.
        4.31-4.33); excludes ``final_time``.
    final_time : float or (float, float), optional
        A fixed t_f, or the interval of a free one.
    quadrature : tuple of int
        States that integrate a cost and do not feed back into the dynamics.
    p0, p_lower, p_upper : array_like, optional
        Static parameters: their guess and bounds (with ``p_scale``, ``parameter_names``).
    x_scale, u_scale, p_scale, objective_scale, stop_scale : optional
        Typical sizes (None: chosen along the initial guess).
    state_names, name : optional
        For reports.
    integrator : callable, optional
        A compiled replacement for the generic RK4 (the SUGV problem passes its kernel).
    derivatives : Derivatives, optional
        Directional derivatives of the dynamics, the path functions and the stop, and a tangent of
        ``integrator``, for the CVP's exact sensitivities (:class:`sqpglide.ocp.tangents.Derivatives`;
        what is left out is taken by complex step or central differences).
    symbolic : callable, optional
        The CasADi twin, for IPOPT on the identical collocation NLP.
    preferred : tuple of settings objects
        The settings this problem recommends (:class:`sqpglide.CVPOptions`,
        :class:`sqpglide.CollocationOptions`, at most one of each class); a solve applies its own
        options over them (:func:`sqpglide.ocp.options.preferred`).
    """
    dynamics: Callable
    x0: np.ndarray
    t_max: float | None = None
    u_lower: np.ndarray = None
    u_upper: np.ndarray = None
    objective: Callable[[np.ndarray, float], float] = None
    path: Sequence[PathConstraint] = ()
    stop: Callable[[np.ndarray], np.ndarray] | None = None
    stop_scale: float | None = None
    quadrature: tuple = ()
    x_scale: np.ndarray | None = None
    u_scale: np.ndarray | None = None
    objective_scale: float | None = None
    integrator: Callable | None = None
    state_names: tuple = ()
    name: str = "ocp"
    #: optional CasADi twin for exact-derivative cross-checks: a callable returning a dict with
    #: ``dynamics(x, u, t)``, ``path`` (one function per PathConstraint), ``stop(x)`` and
    #: ``objective(xf, tf)``, all on CasADi column vectors
    symbolic: Callable | None = None
    final_time: float | tuple | None = None
    boundary: Sequence[BoundaryConstraint] = ()
    x0_lower: np.ndarray | None = None
    x0_upper: np.ndarray | None = None
    p0: np.ndarray | None = None
    p_lower: np.ndarray | None = None
    p_upper: np.ndarray | None = None
    p_scale: np.ndarray | None = None
    parameter_names: tuple = ()
    preferred: tuple = ()
    running_cost: Callable | None = None
    interior_times: tuple = ()
    interior_cost: Callable | None = None
    interior: Sequence[InteriorConstraint] = ()
    derivatives: object = None
    #: the scales that were left unset (filled with 1 here, chosen by :func:`autoscaled`)
    unset_scales: frozenset = field(default=frozenset(), repr=False)

    def __post_init__(self):
        self._check_preferred()
        self.x0 = np.atleast_1d(np.asarray(self.x0, dtype=float))
        if self.u_lower is None and self.u_upper is None:         # no controls
            self.u_lower, self.u_upper = np.zeros(0), np.zeros(0)
        if self.u_lower is None or self.u_upper is None:
            raise ValueError("OCP.u_lower/u_upper: give both control bounds (use -inf/inf), or neither "
                             "for a problem without controls")
        if self.running_cost is not None and not callable(self.running_cost):
            raise ValueError("OCP.running_cost: expected a callable L(x, u, t[, p]) or None")
        if self.objective is None:
            raise ValueError("OCP.objective: required")
        self.u_lower = np.atleast_1d(np.asarray(self.u_lower, dtype=float))
        self.u_upper = np.atleast_1d(np.asarray(self.u_upper, dtype=float))
        self._check_controls()
        if not np.all(np.isfinite(self.x0)):
            raise ValueError(f"OCP.x0: must be finite, got {self.x0.tolist()}")
        self._resolve_time()
        self._check_interior()
        self._resolve_initial_state()
        self._resolve_parameters()
        self._resolve_scales()
        self._check_derivatives()
        self.boundary = tuple(self.boundary)
        for b in self.boundary:
            if not isinstance(b, BoundaryConstraint):
                raise ValueError(f"OCP.boundary: expected BoundaryConstraint entries, got {type(b).__name__}")

    # -- validation, one field group at a time ------------------------------------------
    def _check_preferred(self):
        from ..settings import Settings
        if isinstance(self.preferred, list):
            self.preferred = tuple(self.preferred)
        if not isinstance(self.preferred, tuple) or not all(isinstance(s, Settings) for s in self.preferred):
            raise ValueError("OCP.preferred: expected a tuple of settings objects (CVPOptions, "
                             f"CollocationOptions), got {self.preferred!r}")
        kinds = [type(s).__name__ for s in self.preferred]
        twice = sorted({k for k in kinds if kinds.count(k) > 1})
        if twice:
            raise ValueError(f"OCP.preferred: {twice[0]} given more than once")

    def _check_controls(self):
        if self.u_lower.shape != self.u_upper.shape:
            raise ValueError(
                f"OCP.u_lower/u_upper: shapes {self.u_lower.shape} and {self.u_upper.shape} differ"
            )
        if np.any(np.isnan(self.u_lower)) or np.any(np.isnan(self.u_upper)):
            raise ValueError("OCP.u_lower/u_upper: NaN is not a bound (use -inf/inf)")
        if np.any(self.u_lower > self.u_upper):
            raise ValueError("OCP.u_lower/u_upper: lower bound above upper bound")

    def _resolve_time(self):
        ft = self.final_time
        if ft is None:
            if self.t_max is None:
                raise ValueError("OCP.t_max: give t_max or final_time")
        elif np.ndim(ft) == 0:
            ft = float(ft)
            if self.t_max is not None and not np.isclose(self.t_max, ft):
                raise ValueError(f"OCP.final_time: {ft} differs from t_max {self.t_max}")
            if self.stop is not None:
                raise ValueError("OCP.final_time: a fixed final time and a stopping manifold exclude "
                                 "each other")
            self.final_time, self.t_max = ft, ft
        else:
            if len(ft) != 2:
                raise ValueError(f"OCP.final_time: a number or a (lower, upper) pair, got {ft!r}")
            lo, hi = float(ft[0]), float(ft[1])
            if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo < hi):
                raise ValueError(f"OCP.final_time: need finite 0 <= lower < upper, got ({lo}, {hi}) "
                                 "(an empty or unbounded interval)")
            if self.stop is not None:
                raise ValueError("OCP.final_time: a free final time and a stopping manifold exclude "
                                 "each other (the stop already frees t_f)")
            self.final_time, self.t_max = (lo, hi), hi
        if not (np.isfinite(self.t_max) and self.t_max > 0):
            raise ValueError(f"OCP.t_max: must be a positive number, got {self.t_max!r}")

    def _check_derivatives(self):
        from .tangents import Derivatives
        d = self.derivatives
        if d is None:
            return
        if not isinstance(d, Derivatives):
            raise ValueError(f"OCP.derivatives: expected a Derivatives object, got {type(d).__name__}")
        names = [pc.name for pc in self.path]
        unknown = [k for k in d.path if k not in names]
        if unknown:
            raise ValueError(f"OCP.derivatives: path: no path constraint named {unknown[0]!r}")
        if d.stop is not None and self.stop is None:
            raise ValueError("OCP.derivatives: stop given for a problem without a stop")
        if d.tangent_integrator is not None and self.integrator is None:
            raise ValueError("OCP.derivatives: tangent_integrator given without OCP.integrator")

    def _check_interior(self):
        times = np.atleast_1d(np.asarray(self.interior_times, dtype=float))
        self.interior = tuple(self.interior)
        for c in self.interior:
            if not isinstance(c, InteriorConstraint):
                raise ValueError(f"OCP.interior: expected InteriorConstraint entries, got {type(c).__name__}")
        uses = self.interior_cost is not None or bool(self.interior)
        if times.size == 0 and uses:
            raise ValueError("OCP.interior_times: interior_cost or interior constraints need the times")
        if times.size and not uses:
            raise ValueError("OCP.interior_times: given without interior_cost or interior constraints")
        if times.size == 0:
            self.interior_times = ()
            return
        if self.interior_cost is not None and not callable(self.interior_cost):
            raise ValueError("OCP.interior_cost: expected a callable psi(X[, p]) -> float")
        if self.final_time is None or np.ndim(self.final_time) != 0:
            raise ValueError("OCP.interior_times: need a fixed final time (final_time=t_f)")
        if not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0) and times[0] > 0
                and times[-1] < self.t_max):
            raise ValueError(f"OCP.interior_times: need increasing times strictly inside "
                             f"(0, {self.t_max:g}), got {times.tolist()}")
        self.interior_times = tuple(float(t) for t in times)

    def _resolve_initial_state(self):
        n = self.n_x
        lo = self.x0.copy() if self.x0_lower is None else _vector(self.x0_lower, n, "OCP.x0_lower")
        hi = self.x0.copy() if self.x0_upper is None else _vector(self.x0_upper, n, "OCP.x0_upper")
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise ValueError("OCP.x0_lower/x0_upper: NaN or a lower bound above the upper one")
        if np.any(self.x0 < lo) or np.any(self.x0 > hi):
            raise ValueError(f"OCP.x0: the guess {self.x0.tolist()} is outside x0_lower/x0_upper")
        if any(i in self.quadrature for i in np.flatnonzero(lo < hi)):
            raise ValueError("OCP.x0_lower/x0_upper: a quadrature state starts at its given value")
        self.x0_lower, self.x0_upper = lo, hi

    def _resolve_parameters(self):
        if self.p0 is None or np.size(self.p0) == 0:        # none (or a copy of a problem without)
            if any(v is not None and np.size(v) for v in (self.p_lower, self.p_upper, self.p_scale)):
                raise ValueError("OCP.p0: parameter bounds or scales without p0")
            self.p0 = np.zeros(0)
            self.p_lower = self.p_upper = self.p_scale = np.zeros(0)
            return
        self.p0 = np.atleast_1d(np.asarray(self.p0, dtype=float))
        n = self.p0.size
        if not np.all(np.isfinite(self.p0)):
            raise ValueError(f"OCP.p0: must be finite, got {self.p0.tolist()}")
        self.p_lower = np.full(n, -np.inf)\
            if self.p_lower is None else _vector(self.p_lower, n, "OCP.p_lower")
        self.p_upper = np.full(n, np.inf)\
            if self.p_upper is None else _vector(self.p_upper, n, "OCP.p_upper")
        if np.any(self.p0 < self.p_lower) or np.any(self.p0 > self.p_upper):
            raise ValueError(f"OCP.p0: the guess {self.p0.tolist()} is outside p_lower/p_upper")
        if self.p_scale is None:
            self.unset_scales = self.unset_scales | {"p_scale"}
            self.p_scale = np.ones(n)
        self.p_scale = _vector(self.p_scale, n, "OCP.p_scale")
        if self.integrator is not None:
            raise ValueError("OCP.integrator: a compiled integrator cannot take static parameters")

    def _resolve_scales(self):
        unset = set(self.unset_scales)
        if self.x_scale is None:
            unset.add("x_scale")
            self.x_scale = np.ones(self.n_x)
        if self.u_scale is None:
            unset.add("u_scale")
            self.u_scale = np.ones(self.n_u)
        if self.objective_scale is None:
            unset.add("objective_scale")
            self.objective_scale = 1.0
        if self.stop_scale is None:
            if self.stop is not None:
                unset.add("stop_scale")
            self.stop_scale = 1.0
        self.x_scale = _vector(self.x_scale, self.n_x, "OCP.x_scale")
        self.u_scale = _vector(self.u_scale, self.n_u, "OCP.u_scale")
        path = []
        for pc in self.path:
            if pc.scale is None:
                unset.add(f"path:{pc.name}")
                pc = dataclasses.replace(pc, scale=1.0)
            path.append(pc)
        self.path = tuple(path)
        for name, s in (("x_scale", self.x_scale), ("u_scale", self.u_scale),
                        ("objective_scale", np.atleast_1d(self.objective_scale)),
                        ("stop_scale", np.atleast_1d(self.stop_scale)),
                        ("p_scale", self.p_scale)):
            if not np.all(np.isfinite(s) & (s > 0)):
                raise ValueError(f"OCP.{name}: scales must be positive and finite, "
                                 f"got {np.ravel(s).tolist()}")
        self.unset_scales = frozenset(unset)

    # -- the problem's shape ------------------------------------------------------------
    @property
    def n_x(self) -> int:
        return self.x0.size

    @property
    def n_u(self) -> int:
        return self.u_lower.size

    @property
    def n_p(self) -> int:
        return self.p0.size

    @property
    def free_final_time(self) -> bool:
        """t_f free in ``final_time = (lower, upper)`` (not through a stop)."""
        return isinstance(self.final_time, tuple)

    @property
    def free_initial(self) -> np.ndarray:
        """Indices of the initial states that are free (x0_lower < x0_upper)."""
        return np.flatnonzero(self.x0_lower < self.x0_upper)

    @property
    def dynamic_states(self) -> np.ndarray:
        """Indices of the states that feed back (the ones shooting nodes carry)."""
        return np.array([i for i in range(self.n_x) if i not in self.quadrature], dtype=int)

    def final_time_guess(self) -> float:
        """The final time a guess starts from when none is given: the middle of a free
        ``final_time`` interval, else ``t_max``."""
        return 0.5 * sum(self.final_time) if self.free_final_time else float(self.t_max)

    def default_control(self) -> np.ndarray:
        """The middle of the control box, the initial guess when none is given."""
        if not (np.all(np.isfinite(self.u_lower)) and np.all(np.isfinite(self.u_upper))):
            raise ValueError(f"OCP.u_lower/u_upper: the control box is not finite ({self.u_lower.tolist()}, "
                             f"{self.u_upper.tolist()}), so it has no middle: give an initial control guess")
        return 0.5 * (self.u_lower + self.u_upper)

    def check_functions(self, u=None) -> None:
        """Evaluate every function of the problem once at x0 (two stacked points, the batched
        convention every transcription uses) with the control ``u`` (default: the middle of the
        box) and raise a ValueError naming the function, the expected and the received shape,
        the non-finite value, or the exception it raised: ``dynamics(X (2, n_x), U (2, n_u),
        t (2,)) -> (2, n_x)``, each ``PathConstraint.fun -> (2,)``, ``stop(X) -> (2,)``,
        ``objective(x_f (n_x,), t_f)`` a finite scalar, each ``BoundaryConstraint.fun(x0, x_f,
        t_f)`` -> (m,) finite, m the size of its bounds when they are arrays.  With parameters
        each also receives p.  A function of stacked points that fails or returns the wrong shape
        is told it must be vectorized (the commonest mistake: ``x[1]`` for ``x[..., 1]``)."""
        u = self.default_control() if u is None else np.broadcast_to(np.asarray(u, dtype=float), (self.n_u,))
        X, U, t = np.tile(self.x0, (2, 1)), np.tile(u, (2, 1)), np.zeros(2)
        extra = (np.tile(self.p0, (2, 1)),) if self.n_p else ()
        tf = float(self.t_max)
        stacked = f"x {X.shape}, u {U.shape}, t {t.shape}" + (f", p {extra[0].shape}" if extra else "")
        with np.errstate(all="ignore"):         # a non-finite value is reported below, by name
            _checked("OCP.dynamics", self.dynamics, (X, U, t, *extra), (2, self.n_x), stacked)
            for pc in self.path:
                _checked(f"PathConstraint '{pc.name}'.fun", pc.fun, (X, U, t, *extra), (2,), stacked)
            if self.stop is not None:
                _checked("OCP.stop", self.stop, (X, *extra), (2,), f"x {X.shape}")
            p = (self.p0.copy(),) if self.n_p else ()
            _checked("OCP.objective", self.objective, (self.x0.copy(), tf, *p), (), None)
            for b in self.boundary:
                self._check_conditions(b, f"BoundaryConstraint '{b.name}'",
                                       (self.x0.copy(), self.x0.copy(), tf, *p))
            X = np.tile(self.x0, (len(self.interior_times), 1))
            for c in self.interior:
                self._check_conditions(c, f"InteriorConstraint '{c.name}'", (X.copy(), *p),
                                       f"the states at the interior times (X {X.shape})")

    @staticmethod
    def _check_conditions(b, label: str, args: tuple, where: str | None = None) -> None:
        """A boundary or interior constraint's function at one point: a finite vector whose size
        its array bounds and scale match."""
        name = f"{label}.fun"
        v = np.atleast_1d(_checked(name, b.fun, args, None, None, where))
        if v.ndim != 1:
            raise ValueError(f"{name}: expected a vector (m,), got shape {v.shape}")
        for attr in ("lower", "upper", "scale"):
            val = getattr(b, attr)
            if val is not None and np.ndim(val) and np.size(val) != v.size:
                raise ValueError(f"{label}.{attr}: {np.size(val)} values for {v.size} conditions")

    def integrate(self, x0, t0, dt, nsteps, u):
        """Batched fixed-step RK4.

        x0 (B, n_x), t0/dt/nsteps (B,), u (B, 2 max(n) + 1, n_u) -> X (B, max(n)+1, n_x).
        """
        if self.integrator is not None:
            return self.integrator(x0, t0, dt, nsteps, u)
        return rk4_batch(self.dynamics, x0, t0, dt, nsteps, u)


#: what a function of stacked points is told when it fails on them or returns another shape
NOT_VECTORIZED = ("; it must be vectorized: take stacked points x (..., n_x), u (..., n_u), t (...) and "
                  "return (..., n_x) for the dynamics, (...) for a path constraint or a stop (write "
                  "x[..., 1], not x[1]; np.stack([...], axis=-1), not np.array([...]))")


def _checked(name: str, fun, args: tuple, shape, stacked: str | None, where: str | None = None):
    """``fun(*args)`` as float, checked: an exception, another shape than ``shape`` (None: any)
    or a non-finite value is a ValueError naming ``name``; ``stacked`` describes the stacked
    points the function got (None: one point, the objective and boundary functions); ``where``
    says what it got instead (the interior constraints' states)."""
    where = where or (f"2 stacked points ({stacked})" if stacked else "one point (x0, x_f (n_x,), t_f)")
    hint = NOT_VECTORIZED if stacked else ""
    try:
        v = np.asarray(fun(*args), dtype=float)
    except Exception as exc:            # any error of the user's function, named
        raise ValueError(f"{name}: raised {type(exc).__name__} on {where}: {exc}{hint}") from exc
    if shape is not None and v.shape != shape:
        want = "a scalar" if shape == () else f"shape {shape}"
        # written for one point: it returned a point's shape, or its transpose
        one_point = stacked and (v.ndim < len(shape) or v.shape == shape[::-1])
        raise ValueError(f"{name}: expected {want} for {where}, got shape {v.shape}"
                         f"{hint if one_point else ''}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: not finite at x0 and the initial control ({v.ravel().tolist()})")
    return v


def control_at_start(ocp: OCP, u_guess):
    """The control an initial guess ``u_guess`` gives at t = 0 (None when there is none): a
    constant (n_u,), nodal values (N, n_u) or a callable of t."""
    if u_guess is None:
        return None
    if callable(u_guess):
        return np.asarray(u_guess(np.zeros(1)), dtype=float).reshape(-1)[:ocp.n_u]
    return checked_guess(ocp, u_guess)[0]


def checked_guess(ocp: OCP, u_guess, n_nodes: int | None = None) -> np.ndarray:
    """A constant (n_u,) or nodal (N, n_u) control guess as an (1 or N, n_u) array; N must be
    ``n_nodes`` when given.  Another shape or a non-finite value is a ValueError naming
    ``u_guess``."""
    try:
        U = np.asarray(u_guess, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"u_guess: not an array of numbers ({exc})") from None
    nodal = f" or {n_nodes} x {ocp.n_u} nodal values" if n_nodes else f" or N x {ocp.n_u} nodal values"
    if U.size == 0 or U.size % ocp.n_u or U.ndim > 2 or (U.ndim == 2 and U.shape[1] != ocp.n_u) \
            or (n_nodes and U.size not in (ocp.n_u, n_nodes * ocp.n_u)):
        raise ValueError(f"u_guess: expected {ocp.n_u} values (a constant){nodal}, got shape {U.shape}")
    if not np.all(np.isfinite(U)):
        raise ValueError(f"u_guess: not finite ({U.ravel().tolist()[:8]})")
    return U.reshape(-1, ocp.n_u)


def rk4_batch(dynamics, x0, t0, dt, nsteps, u) -> np.ndarray:
    """Generic vectorized RK4 over a batch; controls given on the half-step grid.

    Trajectories with fewer steps than the longest are held at their last state.
    """
    x = np.array(x0, dtype=float)
    B = x.shape[0]
    t0 = np.broadcast_to(np.asarray(t0, dtype=float), (B,))
    dt = np.broadcast_to(np.asarray(dt, dtype=float), (B,))
    nsteps = np.broadcast_to(np.asarray(nsteps), (B,))
    nmax = int(nsteps.max())
    X = np.empty((B, nmax + 1, x.shape[1]))
    X[:, 0] = x
    h = dt[:, None]
    for k in range(nmax):
        active = (k < nsteps)[:, None]
        t = t0 + k * dt
        u0, um, u1 = u[:, 2 * k], u[:, 2 * k + 1], u[:, 2 * k + 2]
        k1 = dynamics(x, u0, t)
        k2 = dynamics(x + 0.5 * h * k1, um, t + 0.5 * dt)
        k3 = dynamics(x + 0.5 * h * k2, um, t + 0.5 * dt)
        k4 = dynamics(x + h * k3, u1, t + dt)
        x = np.where(active, x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), x)
        X[:, k + 1] = x
    return X
