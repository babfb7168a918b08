"""Flight simulation from the release state under an elevator history.

:func:`simulate` integrates one flight, :func:`simulate_batch` many at once
(one kernel call, trajectories in parallel); both stop at the first crossing of
h = 0 (Eqs. 4.31-4.34) or at t_m and return :class:`Trajectory` objects.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence, Union

import numpy as np

from ..errors import InputError
from .integrator import REASON_GROUND, integrate
from ..ocp.hermite import hermite_state
from .model import params as P
from .model.aero import load_factor_squared
from .model.longitudinal import state_derivative
from .vehicle import Airframe, Scenario, get_airframe, get_scenario
from .wind import Wind
from .units import DEG

#: default integration step (s): resolves the ~1.7 s short period with RK4
DEFAULT_DT = 0.1

Control = Union[float, Callable[[np.ndarray], np.ndarray]]


@dataclass
class Trajectory:
    """A simulated flight: time series, stop time and reason, path maxima.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s); the last one is the stop.
    x : ndarray, shape (n, 7)
        States (V, alpha, Q, theta, R, h, aleph) in m/s, rad, rad/s, rad, m, m, m.
    de : ndarray, shape (n,)
        The elevator deflection (rad) at the same times.
    stop_reason : str
        ``"ground"`` (the first crossing of h = 0, Eq. 4.33) or ``"t_max"``.
    p : ndarray
        The parameter vector the flight was integrated with.
    wind : Wind, optional
        The air mass it flew in (None: still air).
    """
    t: np.ndarray
    x: np.ndarray
    de: np.ndarray
    stop_reason: str
    p: np.ndarray = field(repr=False)
    wind: "Wind | None" = field(default=None, repr=False)

    @property
    def t_s(self) -> float:
        """Stopping time (s), Eq. (4.33); t_m when the flight did not reach the ground."""
        return float(self.t[-1])

    @property
    def R_g(self) -> float:
        """Glide range aleph(t_s) = integral of V dt (m), Eqs. (4.39)-(4.40)."""
        return float(self.x[-1, P.ALEPH])

    @property
    def R_h(self) -> float:
        """Horizontal range R(t_s), in metres."""
        return float(self.x[-1, P.R])

    def derivative(self) -> np.ndarray:
        """State derivatives at the samples (exact right-hand side of the model)."""
        return state_derivative(self.x, self.de, self.p, self.t, self.wind)

    def dense(self, t_query) -> tuple[np.ndarray, np.ndarray]:
        """States and elevator at ``t_query`` by cubic Hermite interpolation.

        Uses the stored states and their exact derivatives (error O(dt^4),
        the order of the integrator); the elevator is interpolated linearly.
        """
        tq = np.clip(np.asarray(t_query, dtype=float), self.t[0], self.t[-1])
        j = np.clip(np.searchsorted(self.t, tq, side="right") - 1, 0, self.t.size - 2)
        h = self.t[j + 1] - self.t[j]
        lam = (tq - self.t[j]) / h
        f = self.derivative()
        x = hermite_state(self.x[j], self.x[j + 1], f[j], f[j + 1], h, lam)
        de = self.de[j] * (1 - lam) + self.de[j + 1] * lam
        return x, de

    def extremum(self, values_of, kind: str = "max", refine: int = 16) -> float:
        """Max (or min) of ``values_of(x, de)`` along the flight, refined between samples.

        The grid extremum is refined on ``refine`` Hermite-interpolated points
        in each of the two intervals around it, so peaks of the ~1.7 s short
        period are not clipped by the step size.
        """
        sign = 1.0 if kind == "max" else -1.0
        v = sign * np.asarray(values_of(self.x, self.de))
        i = int(np.argmax(v))
        lo, hi = max(i - 1, 0), min(i + 1, self.t.size - 1)
        tq = np.linspace(self.t[lo], self.t[hi], 2 * refine + 1)
        xq, dq = self.dense(tq)
        return sign * max(float(v[i]), float(np.max(sign * np.asarray(values_of(xq, dq)))))

    @property
    def LF(self) -> np.ndarray:
        """Load factor along the flight, Eq. (4.43)."""
        x = self.x
        return np.sqrt(load_factor_squared(x[:, 0], x[:, 1], x[:, 2], x[:, 5], self.de, self.p))

    def summary(self) -> dict:
        """Stopping values and path extrema, angles in degrees (the CLI/table keys)."""
        alpha = lambda x, d: x[:, P.ALPHA]
        q = lambda x, d: x[:, P.QRATE]
        lf = lambda x, d: np.sqrt(load_factor_squared(x[:, 0], x[:, 1], x[:, 2], x[:, 5], d, self.p))
        return {
            "t_s": self.t_s,
            "R_g_km": self.R_g / 1e3,
            "R_h_km": self.R_h / 1e3,
            "alpha_max_deg": self.extremum(alpha, "max") / DEG,
            "alpha_min_deg": self.extremum(alpha, "min") / DEG,
            "Q_min_deg_s": self.extremum(q, "min") / DEG,
            "Q_max_deg_s": self.extremum(q, "max") / DEG,
            "LF_max": self.extremum(lf, "max"),
            "de_max_deg": float(self.de.max() / DEG),
            "de_min_deg": float(self.de.min() / DEG),
            "stop_reason": self.stop_reason,
        }


def _as_callable(control: Control) -> Callable[[np.ndarray], np.ndarray]:
    if callable(control):
        return control
    value = float(control)
    return lambda t: np.full(np.shape(t), value)


def _grid(t0: float, t_max: float, dt: float) -> tuple[int, float]:
    if not (dt > 0 and math.isfinite(dt)):
        raise InputError(f"dt: must be a positive number, got {dt!r}")
    span = t_max - t0
    if not span > 0:
        raise InputError(f"t_max: must exceed the start time, got {t_max!r}")
    n = max(1, int(math.ceil(span / dt - 1e-9)))
    return n, span / n


def simulate_batch(airframe: Airframe | str, controls: Sequence[Control],
                   scenario: Scenario | str | None = None, *, dt: float = DEFAULT_DT,
                   t_max: float | None = None, x0: "np.ndarray | None" = None,
                   stop_on_ground: bool = True) -> list[Trajectory]:
    """Integrate one flight per control history in one batched kernel call (Eqs. 3.26-3.34).

    Parameters
    ----------
    airframe : Airframe or str
        The airframe or its name (:func:`sqpglide.get_airframe`).
    controls : sequence
        Elevator histories (rad): numbers (held constant) or vectorized callables of time
        returning the shape of t, or (len(t), 1) as a result's ``control(t)`` does (e.g.
        :class:`sqpglide.cvp.interpolation.NodalControl`).
    scenario : Scenario or str, optional
        The release state and bounds (default ``thesis``).
    dt : float
        The RK4 step (s).
    t_max : float, optional
        The latest stop (default: the scenario's t_m).
    x0 : array_like, optional
        The release state instead of the scenario's.
    stop_on_ground : bool
        Stop at the first crossing of h = 0 (Eq. 4.33).

    Returns
    -------
    list of Trajectory
        One per control, in order.

    Raises
    ------
    InputError
        A control that does not return finite values of the shape of t, a bad step or state.
    """
    af = get_airframe(airframe)
    sc = get_scenario(scenario if scenario is not None else "thesis")
    t_max = sc.t_max if t_max is None else float(t_max)
    x_init = sc.x0 if x0 is None else np.asarray(x0, dtype=float)
    if x_init.shape != (7,) or not np.all(np.isfinite(x_init)):
        raise InputError("x0: need 7 finite numbers (V, alpha, Q, theta, R, h, aleph)")
    n, h = _grid(0.0, t_max, dt)
    ts = 0.5 * h * np.arange(2 * n + 1)
    u = np.empty((len(controls), 2 * n + 1))
    for i, c in enumerate(controls):
        vals = np.asarray(_as_callable(c)(ts), dtype=float)
        if vals.shape == ts.shape + (1,):          # a result's control(t): (len(t), n_u) with n_u = 1
            vals = vals[..., 0]
        if vals.shape != ts.shape or not np.all(np.isfinite(vals)):
            raise InputError(f"controls[{i}]: must return finite values of the shape of t")
        u[i] = vals
    p = af.parameter_vector(sc.g)
    out = integrate(np.tile(x_init, (len(controls), 1)), 0.0, h, n, u, p,
                    stop=stop_on_ground, store=True, wind=sc.wind)
    trajs = []
    for b in range(len(controls)):
        m = int(out["n_out"][b])
        t = h * np.arange(m + 1)
        t[-1] = out["t_end"][b]
        de = u[b, 0:2 * m + 1:2].copy()
        de[-1] = out["u_end"][b]
        reason = "ground" if out["reason"][b] == REASON_GROUND else "t_max"
        trajs.append(Trajectory(t=t, x=out["X"][b, :m + 1], de=de,
                                stop_reason=reason, p=p, wind=sc.wind))
    return trajs


def simulate(airframe: Airframe | str = "reference", control: Control = 6.0 * DEG,
             scenario: Scenario | str | None = None, **kwargs) -> Trajectory:
    """Integrate one flight from the release state.

    Parameters
    ----------
    airframe : Airframe or str
        The airframe or its name.
    control : float or callable
        The elevator (rad): held constant, or a vectorized function of time.
    scenario : Scenario or str, optional
        The release state and bounds (default ``thesis``).
    **kwargs
        ``dt``, ``t_max``, ``x0``, ``stop_on_ground`` of :func:`simulate_batch`.

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> import numpy as np, sqpglide as sg
    >>> tr = sg.simulate("reference", np.deg2rad(6.0))
    >>> tr.stop_reason, round(tr.t_s, 1)
    ('ground', 839.4)
    """
    return simulate_batch(airframe, [control], scenario, **kwargs)[0]
