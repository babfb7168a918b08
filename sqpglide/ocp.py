"""A generic optimal control problem, described once and handed to any transcription.

    minimize   phi(x(t_f), t_f)                                  (Mayer, 4.4 / 4.40)
    subject to dx/dt = f(x, u, t),  x(0) = x0                    (4.13, 4.29-4.30)
               u_lo <= u(t) <= u_hi                              (4.37, 4.44)
               lo_k <= g_k(x, u, t) <= hi_k                      (path, 4.36, 4.41-4.43)
    with either t_f = t_max fixed, or a stopping manifold Delta(x) = 0 (4.31):
               t_f = t_s = first crossing of Delta = 0 from above, t_s <= t_max  (4.32-4.34)

A Lagrange objective is written through an augmented state (as aleph in
4.39): add a state with derivative equal to the integrand, list it in
``quadrature`` (it does not feed back into f) and read it in ``objective``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np


@dataclass
class PathConstraint:
    """lower <= fun(x, u, t) <= upper along the trajectory; ``scale`` is a typical size."""
    name: str
    fun: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    lower: float = -np.inf
    upper: float = np.inf
    scale: float = 1.0
    #: convert to user units (e.g. degrees) when reporting, and the unit's name
    report: Callable[[np.ndarray], np.ndarray] = field(default=lambda v: v)
    unit: str = ""


@dataclass
class OCP:
    """An optimal control problem; see the module docstring.

    ``dynamics(x, u, t)`` is vectorized: x (..., n_x), u (..., n_u), t (...).
    ``integrator``, if given, replaces the generic RK4 (same signature as
    :func:`rk4_batch` without the dynamics argument) -- the SUGV problem passes
    its compiled kernel.
    """
    dynamics: Callable
    x0: np.ndarray
    t_max: float
    u_lower: np.ndarray
    u_upper: np.ndarray
    objective: Callable[[np.ndarray, float], float]
    path: Sequence[PathConstraint] = ()
    stop: Callable[[np.ndarray], np.ndarray] | None = None
    stop_scale: float = 1.0
    quadrature: tuple = ()
    x_scale: np.ndarray | None = None
    u_scale: np.ndarray | None = None
    objective_scale: float = 1.0
    integrator: Callable | None = None
    state_names: tuple = ()
    name: str = "ocp"
    #: optional CasADi twin for exact-derivative cross-checks: a callable returning a dict with
    #: ``dynamics(x, u, t)``, ``path`` (one function per PathConstraint), ``stop(x)`` and
    #: ``objective(xf, tf)``, all on CasADi column vectors
    symbolic: Callable | None = None

    def __post_init__(self):
        self.x0 = np.asarray(self.x0, dtype=float)
        self.u_lower = np.atleast_1d(np.asarray(self.u_lower, dtype=float))
        self.u_upper = np.atleast_1d(np.asarray(self.u_upper, dtype=float))
        if self.x_scale is None:
            self.x_scale = np.ones(self.n_x)
        if self.u_scale is None:
            self.u_scale = np.ones(self.n_u)
        self.x_scale = np.asarray(self.x_scale, dtype=float)
        self.u_scale = np.atleast_1d(np.asarray(self.u_scale, dtype=float))
        if self.u_lower.shape != self.u_upper.shape:
            raise ValueError(
                f"OCP.u_lower/u_upper: shapes {self.u_lower.shape} and {self.u_upper.shape} differ"
            )
        if np.any(np.isnan(self.u_lower)) or np.any(np.isnan(self.u_upper)):
            raise ValueError("OCP.u_lower/u_upper: NaN is not a bound (use -inf/inf)")
        if np.any(self.u_lower > self.u_upper):
            raise ValueError("OCP.u_lower/u_upper: lower bound above upper bound")
        if not np.all(np.isfinite(self.x0)):
            raise ValueError(f"OCP.x0: must be finite, got {self.x0.tolist()}")
        if not (np.isfinite(self.t_max) and self.t_max > 0):
            raise ValueError(f"OCP.t_max: must be a positive number, got {self.t_max!r}")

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
        or the non-finite value: ``dynamics(X (2, n_x), U (2, n_u), t (2,)) -> (2, n_x)``, each
        ``PathConstraint.fun -> (2,)``, ``stop(X) -> (2,)``, ``objective(x_f (n_x,), t_f)`` a
        finite scalar."""
        u = self.default_control() if u is None else np.broadcast_to(np.asarray(u, dtype=float), (self.n_u,))
        X, U, t = np.tile(self.x0, (2, 1)), np.tile(u, (2, 1)), np.zeros(2)

        def check(name, value, shape):
            v = np.asarray(value, dtype=float)
            if v.shape != shape:
                raise ValueError(f"{name}: expected shape {shape} for 2 stacked points, got {v.shape}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"{name}: not finite at x0 and the initial control ({v.ravel().tolist()})")
        with np.errstate(all="ignore"):         # a non-finite value is reported below, by name
            check("OCP.dynamics", self.dynamics(X, U, t), (2, self.n_x))
            for pc in self.path:
                check(f"PathConstraint '{pc.name}'.fun", pc.fun(X, U, t), (2,))
            if self.stop is not None:
                check("OCP.stop", self.stop(X), (2,))
            check("OCP.objective", self.objective(self.x0.copy(), float(self.t_max)), ())

    @property
    def n_x(self) -> int:
        return self.x0.size

    @property
    def n_u(self) -> int:
        return self.u_lower.size

    @property
    def dynamic_states(self) -> np.ndarray:
        """Indices of the states that feed back (the ones shooting nodes carry)."""
        return np.array([i for i in range(self.n_x) if i not in self.quadrature], dtype=int)

    def integrate(self, x0, t0, dt, nsteps, u):
        """Batched fixed-step RK4.

        x0 (B, n_x), t0/dt/nsteps (B,), u (B, 2 max(n) + 1, n_u) -> X (B, max(n)+1, n_x).
        """
        if self.integrator is not None:
            return self.integrator(x0, t0, dt, nsteps, u)
        return rk4_batch(self.dynamics, x0, t0, dt, nsteps, u)


def control_at_start(ocp: OCP, u_guess):
    """The control an initial guess ``u_guess`` gives at t = 0 (None when there is none): a
    constant (n_u,), nodal values (N, n_u) or a callable of t."""
    if u_guess is None:
        return None
    if callable(u_guess):
        return np.asarray(u_guess(np.zeros(1)), dtype=float).reshape(-1)[:ocp.n_u]
    return np.asarray(u_guess, dtype=float).reshape(-1, ocp.n_u)[0]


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
