"""Closed-loop range guidance of the SUGV with an integral-action or PID sliding-mode controller.

Guidance command (5.8)-(5.10): glide ratio d = (h_f - DP_h)/(R_int - R_0) from the dispersion
points and the intended horizontal range, gamma_c = atan(d), theta_c = alpha + gamma_c.

IA-SMC: command filter d(vartheta)/dt = Xi (theta_c - vartheta) (5.14), e = vartheta - theta (5.16),
Omega = int e dt (5.15), surface S = Kp e + Ki Omega + Kd de/dt (5.19), equivalent control
(5.22) U_eq = (Kp de/dt + Ki e + Kd (d2vartheta/dt2 - a11)) / (a00 Kd) with
a00 = q S cbar CM_de / Iy and a11 = q S cbar (CM_alpha alpha + CM_Q Q cbar/(2V)) / Iy, reaching
law (5.24) U_dis = b00 (2/pi) atan(beta S) + b11 S + b22 S^3, law (5.25) U = U_eq + U_dis,
saturated to the elevator box (Fig. 5.8).

PID-SMC (5.33): the same with e = theta_c - theta (no filter); its equivalent control takes
d2theta_c/dt2 = 0 (the thesis does not say how it is obtained).

Documented choices (not given in the thesis): the controller is sampled every integration step
(zero-order hold; this breaks the algebraic loop through dalpha/dt, which is evaluated with the
held elevator); the surface and the reaching law work in degrees (consistent with the size of the
thesis' ISV, Table 5.4); Xi and beta, which the thesis does not give, are designed by optimization
(:mod:`sqpglide.guidance.design`: Xi = 14.41 1/s, beta = 5.95 1/deg); C1 = sqrt(Kd), C2 = sqrt(Ki)
follow from Table 5.1.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
from numba import njit

from ..sugv.model.atmosphere import density
from ..sugv.model.longitudinal import NO_TABLE, STILL_AIR, derivatives, derivatives_in_wind
from ..sugv.vehicle import Airframe, Scenario, get_airframe, get_scenario
from ..sugv.units import DEG

IA_SMC, PID_SMC = 0, 1
CONTROLLERS = {"ia-smc": IA_SMC, "pid-smc": PID_SMC}


#: the shipped airframe whose design gives the class defaults of ControllerConfig
DESIGN_AIRFRAME = "thesis_polar_k0089"


@dataclass(frozen=True)
class ControllerConfig:
    """Gains of Table 5.1 and the documented choices Xi and beta."""
    Kp: float = 0.0621
    Ki: float = 0.0100
    Kd: float = 0.0964
    b00: float = 0.9
    b11: float = 0.7
    b22: float = 0.6
    # not in the thesis: designed by studies/guidance_design.py (sqpglide.guidance.design) on the
    # airframe thesis_polar_k0089, nominal cases A and B, gain margin 1.25 on Xi (docs/guidance.md)
    Xi: float = 14.41        # 1/s, command filter gain (5.14)
    beta: float = 5.95       # 1/deg, slope of the atan switching function (5.24)

    @classmethod
    def designed(cls, airframe_name: str) -> "ControllerConfig":
        """The Table 5.1 gains with the Xi, beta designed for a shipped airframe
        (``sqpglide/data/guidance_design.json``, written by ``studies/guidance_design.py --write``);
        the class defaults (the design for DESIGN_AIRFRAME) for any other airframe."""
        table = json.loads((resources.files("sqpglide") / "data" / "guidance_design.json").read_text())
        entry = table.get(airframe_name)
        return cls() if entry is None else cls(Xi=float(entry["Xi"]), beta=float(entry["beta"]))

    def vector(self) -> np.ndarray:
        return np.array([self.Kp, self.Ki, self.Kd, self.b00, self.b11, self.b22, self.Xi, self.beta])


def glide_path_angle(intended_range: float, h0: float, R0: float = 0.0, h_final: float = 0.0) -> float:
    """gamma_c = atan((h_f - DP_h)/(R_int - R_0)), Eqs. (5.8)-(5.9) (rad, negative for a descent)."""
    if not intended_range > R0:
        raise ValueError(f"range: the intended range must exceed the release range, got {intended_range!r}")
    return math.atan((h_final - h0) / (intended_range - R0))


@njit(cache=True)
def sliding_law(kind, x, vth, omega, de_prev, gamma_c, p, gains, lo, hi):
    """One controller evaluation: (de applied, raw law, S, e, d(vartheta)/dt, de/dt for Omega)."""
    Kp, Ki, Kd, b00, b11, b22, Xi, beta = (
        gains[0],
        gains[1],
        gains[2],
        gains[3],
        gains[4],
        gains[5],
        gains[6],
        gains[7],
    )
    V, alpha, Q, theta, h = x[0], x[1], x[2], x[3], x[5]
    d = derivatives(V, alpha, Q, theta, h, de_prev, p)
    alpha_dot = d[1]
    theta_c = alpha + gamma_c                       # (5.10)
    if kind == 0:
        vth_dot = Xi * (theta_c - vth)              # (5.14)
        e = vth - theta                             # (5.16)
        e_dot = vth_dot - Q
        ref_ddot = Xi * (alpha_dot - vth_dot)       # d2(vartheta)/dt2, theta_c' = alpha'
    else:
        vth_dot = 0.0
        e = theta_c - theta                         # (5.33)
        e_dot = alpha_dot - Q
        ref_ddot = 0.0
    qSc = 0.5 * density(h) * V * V * p[2] * p[3]
    a00 = qSc * p[12] / p[1]
    a11 = qSc * (p[10] * alpha + p[11] * Q * p[3] / (2.0 * V)) / p[1]
    # degrees for the surface and the reaching law
    e_d, edot_d, om_d = e / (math.pi / 180.0), e_dot / (math.pi / 180.0), omega / (math.pi / 180.0)
    S = Kp * e_d + Ki * om_d + Kd * edot_d                                     # (5.19)
    u_eq = (Kp * e_dot + Ki * e + Kd * (ref_ddot - a11)) / (a00 * Kd)         # (5.22), rad
    u_dis = b00 * (2.0 / math.pi) * math.atan(beta * S) + b11 * S + b22 * S ** 3   # (5.24), deg
    raw = u_eq + u_dis * (math.pi / 180.0)                                      # (5.25), rad
    de = min(max(raw, lo), hi)                                                   # saturation, Fig. 5.8
    return de, raw, S, e, vth_dot


@njit(cache=True)
def closed_loop_rhs(x, t, vth, omega, de, gamma_c, kind, p, gains, w, table, out):
    """The plant (in the air mass ``w`` at time t) and the controller's filter and integral
    states; the controller's own model (:func:`sliding_law`) knows only still air."""
    d = derivatives_in_wind(x[0], x[1], x[2], x[3], x[5], t, de, p, w, table)
    for i in range(7):
        out[i] = d[i]
    theta_c = x[1] + gamma_c
    if kind == 0:
        out[7] = gains[6] * (theta_c - vth)
        out[8] = vth - x[3]
    else:
        out[7] = 0.0
        out[8] = theta_c - x[3]


@njit(cache=True)
def _closed_loop(kind, x0, gamma_c, p, gains, lo, hi, dt, t_max, T, X, U, RAW, S, E,
                 R_int, retarget, tau, rate, w, table):
    n = int(t_max / dt + 0.5)
    z = np.zeros(9)
    for i in range(7):
        z[i] = x0[i]
    z[7] = x0[1] + gamma_c          # filter starts on the command
    z[8] = 0.0
    de_prev = 0.5 * (lo + hi)
    k1 = np.empty(9); k2 = np.empty(9); k3 = np.empty(9); k4 = np.empty(9); tmp = np.empty(9)
    m = 0
    act = de_prev
    for k in range(n + 1):
        if retarget and R_int > z[4]:
            gamma_c = math.atan(-z[5] / (R_int - z[4]))      # (5.8)-(5.9) from the current point
        cmd, raw, s, e, _ = sliding_law(kind, z[:7], z[7], z[8], de_prev, gamma_c, p, gains, lo, hi)
        # actuator: first-order lag tau (0: none) and rate limit (inf: none), held over the step
        target = cmd if tau <= 0.0 else act + min(dt / tau, 1.0) * (cmd - act)
        if k == 0 and tau <= 0.0:
            act = cmd
        else:
            act = act + min(max(target - act, -rate * dt), rate * dt)
        de = act
        T[k] = k * dt
        for i in range(9):
            X[k, i] = z[i]
        U[k] = de
        RAW[k] = raw
        S[k] = s
        E[k] = e
        m = k
        if k == n:
            break
        tk = k * dt
        closed_loop_rhs(z, tk, z[7], z[8], de, gamma_c, kind, p, gains, w, table, k1)
        for i in range(9):
            tmp[i] = z[i] + 0.5 * dt * k1[i]
        closed_loop_rhs(tmp, tk + 0.5 * dt, tmp[7], tmp[8], de, gamma_c, kind, p, gains, w, table, k2)
        for i in range(9):
            tmp[i] = z[i] + 0.5 * dt * k2[i]
        closed_loop_rhs(tmp, tk + 0.5 * dt, tmp[7], tmp[8], de, gamma_c, kind, p, gains, w, table, k3)
        for i in range(9):
            tmp[i] = z[i] + dt * k3[i]
        closed_loop_rhs(tmp, tk + dt, tmp[7], tmp[8], de, gamma_c, kind, p, gains, w, table, k4)
        h_old = z[5]
        for i in range(9):
            z[i] = z[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        de_prev = de
        if z[5] < 0.0 <= h_old:
            # linear location of the crossing inside the last step (dt <= 0.02 s)
            f = h_old / (h_old - z[5])
            T[k + 1] = (k + f) * dt
            for i in range(9):
                X[k + 1, i] = X[k, i] + f * (z[i] - X[k, i])
            U[k + 1] = de
            RAW[k + 1] = raw
            S[k + 1] = s
            E[k + 1] = e
            return k + 2
    return m + 1


@dataclass
class GuidanceResult:
    controller: str
    intended_range: float        # m
    t: np.ndarray
    x: np.ndarray                # (n, 7) plant states
    de: np.ndarray               # applied elevator (rad)
    law: np.ndarray              # unsaturated law output (rad)
    surface: np.ndarray          # sliding surface (deg units)
    error: np.ndarray            # tracking error e (rad)
    stopped: bool
    config: ControllerConfig = field(default_factory=ControllerConfig)

    @property
    def t_s(self) -> float:
        return float(self.t[-1])

    @property
    def R_h(self) -> float:
        return float(self.x[-1, 4])

    @property
    def terminal_error_m(self) -> float:
        """|R_h(t_s) - R_intended| (m), Table 5.3."""
        return abs(self.R_h - self.intended_range)

    @property
    def rmse_deg(self) -> float:
        """RMSE of the tracking error over the time samples, Eq. (5.34) (deg)."""
        return float(np.sqrt(np.mean((self.error / DEG) ** 2)))

    @property
    def isv_deg2_s(self) -> float:
        """Integral square value of the applied law, Eq. (5.35) (deg^2 s)."""
        u = self.de / DEG
        return float(np.sum(0.5 * (u[1:] ** 2 + u[:-1] ** 2) * np.diff(self.t)))

    @property
    def saturated_fraction(self) -> float:
        return float(np.mean(np.abs(self.law - self.de) > 1e-12))

    def summary(self) -> dict:
        return {
            "controller": self.controller,
            "R_intended_km": self.intended_range / 1e3,
            "terminal_error_m": self.terminal_error_m,
            "R_h_km": self.R_h / 1e3,
            "t_s": self.t_s,
            "ISV": self.isv_deg2_s,
            "ISV_unit": "deg^2 s",
            "RMSE": self.rmse_deg,
            "RMSE_unit": "deg",
            "saturated_fraction": self.saturated_fraction,
            "stopped": self.stopped,
            "alpha_max_deg": float(self.x[:, 1].max() / DEG),
            "Q_min_deg_s": float(self.x[:, 2].min() / DEG),
            "Q_max_deg_s": float(self.x[:, 2].max() / DEG),
        }


def simulate_guidance(
    intended_range_m: float,
    controller: str = "ia-smc",
    airframe: Airframe | str = "reference",
    scenario: Scenario | str = "thesis",
    config: ControllerConfig | None = None,
    dt: float = 0.01,
    x0=None,
    retarget: bool = False,
    actuator_tau: float = 0.0,
    rate_limit: float = math.inf,
) -> GuidanceResult:
    """Fly the closed loop from the release state (Table 5.2) to the ground (or t_m).

    Beyond the thesis (for the studies of its terminal errors): ``retarget`` recomputes the
    glide command (5.8)-(5.9) every step from the current position instead of the release point;
    ``actuator_tau`` (s) puts a first-order lag and ``rate_limit`` (rad/s) a rate limit between
    the saturated law and the elevator.  The defaults are the thesis' loop.  The plant flies the
    scenario's air mass (``scenario.wind``; still air by default); the controller's equivalent
    control keeps its still-air model, so a wind is a disturbance it does not know.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller: choose from {', '.join(CONTROLLERS)}, got {controller!r}")
    if not (dt > 0 and dt <= 0.05):
        raise ValueError(f"dt: must be in (0, 0.05] s, got {dt!r}")
    if not (actuator_tau >= 0 and math.isfinite(actuator_tau)):
        raise ValueError(f"actuator_tau: must be a finite number >= 0 s, got {actuator_tau!r}")
    if not rate_limit > 0:
        raise ValueError(f"rate_limit: must be positive (rad/s), got {rate_limit!r}")
    af, sc = get_airframe(airframe), get_scenario(scenario)
    cfg = config or ControllerConfig.designed(af.name)
    x_init = sc.x0.copy() if x0 is None else np.asarray(x0, dtype=float)
    gamma_c = glide_path_angle(float(intended_range_m), float(x_init[5]), float(x_init[4]))
    n = int(sc.t_max / dt + 0.5) + 2
    T, X = np.empty(n), np.empty((n, 9))
    U, RAW, S, E = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    m = _closed_loop(CONTROLLERS[controller], x_init, gamma_c, af.parameter_vector(sc.g), cfg.vector(),
                     sc.de_bounds[0], sc.de_bounds[1], dt, sc.t_max, T, X, U, RAW, S, E,
                     float(intended_range_m), bool(retarget), float(actuator_tau), float(rate_limit),
                     *((STILL_AIR, NO_TABLE) if sc.wind.still else (sc.wind.components, sc.wind.table)))
    stopped = X[m - 1, 5] <= 1e-9
    return GuidanceResult(controller, float(intended_range_m), T[:m].copy(), X[:m, :7].copy(), U[:m].copy(),
                          RAW[:m].copy(), S[:m].copy(), E[:m].copy(), bool(stopped), cfg)
