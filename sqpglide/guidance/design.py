"""Design of controller parameters by optimization with our own SQP (beyond the thesis).

The thesis does not give the command-filter gain Xi of (5.14) nor the slope beta of the atan
switching function of (5.24).  They are designed here, never aimed at the thesis' numbers:

    min_p  J(p) = mean over cases c and sample members s of (e_cs(p) / 1 m)^2
    s.t.   lower <= p <= upper      (p = the logarithms of the designed parameters)

with e_cs the signed terminal error R_h(t_s) - R_intended of the closed loop (5.8)-(5.25) for
intended range c (cases A and B of Table 5.3 by default) on sample member s (the nominal
airframe and release state; or a fixed sample of perturbed ones for the robust variant).
Gradients are forward differences through the compiled closed loop.

Stability margin: the IA-SMC loop loses stability above a filter gain Xi_edge(beta) (the
elevator starts to oscillate, the terminal error jumps to hundreds of metres).
:func:`stability_edge` finds Xi_edge by bisection at each beta of a grid; the design adds the
constraint  log Xi <= log Xi_edge(beta) - log GAIN_MARGIN  (log Xi_edge fitted by a quadratic
in log beta, a smooth constraint), so the designed loop stays stable with its filter gain
GAIN_MARGIN times larger.
J is not convex (it is flat in beta where beta S is small), so the SQP starts from the best
point of a coarse map of J (:func:`error_map`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..sqp import minimize
from .closed_loop import ControllerConfig, simulate_guidance

#: the designed loop must stay stable with Xi multiplied by this factor
GAIN_MARGIN = 1.25
#: RMS of the elevator increments (rad per step) over the last OSC_WINDOW seconds above which
#: the loop counts as oscillating (a stable glide moves the elevator by ~1e-7 rad per step)
OSC_LIMIT = 1e-4
OSC_WINDOW = 20.0
#: the intended ranges of Table 5.3
CASES = (120e3, 125e3)


@dataclass(frozen=True)
class Member:
    """One airframe and release state the design flies (nominal or perturbed)."""
    airframe: object
    x0: np.ndarray | None = None


def flights(config: ControllerConfig, controller: str, members, scenario="thesis", cases=CASES, dt=0.01):
    """The closed-loop flights of every (member, case)."""
    return [simulate_guidance(R, controller, m.airframe, scenario, config=config, dt=dt, x0=m.x0)
            for m in members for R in cases]


def oscillation(r, window: float = OSC_WINDOW) -> float:
    """RMS of the elevator increments over the last ``window`` seconds of a flight."""
    m = r.t >= r.t[-1] - window
    return float(np.sqrt(np.mean(np.diff(r.de[m]) ** 2))) if m.sum() > 2 else 0.0


def is_stable(config, controller, members, scenario="thesis", cases=CASES) -> bool:
    return all(
        oscillation(r) <= OSC_LIMIT and r.stopped
        for r in flights(config, controller, members, scenario, cases)
    )


def stability_edge(base: ControllerConfig, members, scenario="thesis", cases=CASES, lo: float = 1.0,
                   hi: float = 64.0, rel_tol: float = 0.01) -> float:
    """The filter gain Xi above which the IA-SMC loop oscillates (bisection in log Xi)."""
    if not is_stable(replace(base, Xi=lo), "ia-smc", members, scenario, cases):
        return lo
    if is_stable(replace(base, Xi=hi), "ia-smc", members, scenario, cases):
        return hi
    while hi / lo > 1.0 + rel_tol:
        mid = math.sqrt(lo * hi)
        if is_stable(replace(base, Xi=mid), "ia-smc", members, scenario, cases):
            lo = mid
        else:
            hi = mid
    return lo


@dataclass
class DesignResult:
    """An optimized parameter set with what the SQP reports about it."""
    controller: str
    names: tuple
    values: dict
    config: ControllerConfig
    errors_m: list             # signed terminal errors per (member, case) at the optimum
    objective: float           # J at the optimum (m^2)
    success: bool
    kkt: dict
    nit: int
    nfev: int
    bounds: dict
    start: dict
    xi_edges: dict | None = None
    history: list = field(default_factory=list)

    def summary(self) -> dict:
        return {"controller": self.controller, "values": self.values, "errors_m": self.errors_m,
                "objective_m2": self.objective, "success": self.success, "kkt": self.kkt, "nit": self.nit,
                "nfev": self.nfev, "bounds": self.bounds, "start": self.start,
                "xi_edges": self.xi_edges, "gain_margin": GAIN_MARGIN if self.xi_edges else None}


def edge_fit(xi_edges: dict):
    """log Xi_edge as a quadratic in log beta, least squares through the bisection results."""
    lb = np.log(sorted(xi_edges))
    le = np.log([xi_edges[b] for b in sorted(xi_edges)])
    c = np.polyfit(lb, le, min(2, lb.size - 1))
    return lambda log_beta: float(np.polyval(c, log_beta))


def error_map(controller: str, grid: dict, members, base: ControllerConfig | None = None, scenario="thesis",
              cases=CASES, dt: float = 0.01) -> dict:
    """Signed terminal errors on the product of ``grid`` (two parameter names -> values):
    ``{"names", "values" (two lists), "errors" (n1, n2, n_members * n_cases)}``."""
    base = base or ControllerConfig()
    (n1, v1), (n2, v2) = list(grid.items())
    err = np.empty((len(v1), len(v2), len(members) * len(cases)))
    for i, a in enumerate(v1):
        for j, b in enumerate(v2):
            cfg = replace(base, **{n1: float(a), n2: float(b)})
            err[i, j] = [
                r.R_h - r.intended_range for r in flights(cfg, controller, members, scenario, cases, dt)
            ]
    return {"names": (n1, n2), "values": (list(map(float, v1)), list(map(float, v2))), "errors": err}


def design(controller: str, names, members, bounds: dict, start: ControllerConfig | None = None,
           scenario="thesis", cases=CASES, dt: float = 0.01, maxiter: int = 60,
           xi_edges: dict | None = None) -> DesignResult:
    """Minimize J over the parameters ``names`` of ``controller`` within ``bounds`` (name -> (lo, hi),
    physical units), everything else as in ``start``; ``xi_edges`` (beta -> Xi_edge) adds the
    stability-margin constraint of the module docstring.  See the module docstring."""
    base = start or ControllerConfig()
    names = tuple(names)
    for n in names:
        if not hasattr(base, n):
            raise ValueError(f"names: {n!r} is not a controller parameter")
        if n not in bounds or not (0 < bounds[n][0] < bounds[n][1]):
            raise ValueError(f"bounds: {n!r} needs 0 < lower < upper, got {bounds.get(n)!r}")
    lo = np.log([bounds[n][0] for n in names])
    hi = np.log([bounds[n][1] for n in names])
    p0 = np.clip(np.log([getattr(base, n) for n in names]), lo, hi)

    def config(p):
        return replace(base, **{n: float(math.exp(v)) for n, v in zip(names, p)})

    def errors(p):
        return np.array([r.R_h - r.intended_range for r in flights(config(p), controller, members, scenario,
                                                                     cases, dt)])

    def J(p):
        return float(np.mean(errors(p) ** 2))

    cons = []
    if xi_edges:
        if not {"Xi", "beta"} <= set(names):
            raise ValueError("xi_edges: the margin constraint needs both 'Xi' and 'beta' among names")
        edge = edge_fit(xi_edges)
        i_xi, i_b = names.index("Xi"), names.index("beta")
        cons.append({"type": "ineq",
                     "fun": lambda p: np.array([edge(p[i_b]) - math.log(GAIN_MARGIN) - p[i_xi]])})
    res = minimize(J, p0, bounds=list(zip(lo, hi)), constraints=cons, qp_solver="clarabel",
                   options={"maxiter": maxiter, "fd": "central", "tol": 1e-6})
    cfg = config(res.x)
    return DesignResult(controller, names, {n: getattr(cfg, n) for n in names}, cfg,
                        errors(res.x).tolist(), float(res.fun), bool(res.success), res.kkt, int(res.nit),
                        int(res.nfev), {n: list(bounds[n]) for n in names},
                        {n: getattr(base, n) for n in names}, xi_edges, res.history)


def perturbed_members(airframe, scenario, n: int, spread: float = 0.05, seed: int = 7) -> list[Member]:
    """A fixed sample of airframes and release states: every aerodynamic derivative, the
    release speed and altitude scaled by independent uniform factors in [1 - spread, 1 + spread],
    the release angle of attack offset by up to +-0.25 deg (the nominal member first)."""
    from ..sugv.vehicle import get_airframe, get_scenario
    af0, sc = get_airframe(airframe), get_scenario(scenario)
    rng = np.random.default_rng(seed)
    aero = ("CL_alpha", "CL_de", "CD_de", "k", "CD0", "CM_alpha", "CM_Q", "CM_de")
    out = [Member(af0, None)]
    for _ in range(n - 1):
        f = rng.uniform(1 - spread, 1 + spread, size=len(aero) + 2)
        af = af0.with_(**{k: getattr(af0, k) * v for k, v in zip(aero, f)})
        x0 = sc.x0.copy()
        x0[0] *= f[-2]
        x0[5] *= f[-1]
        x0[1] += math.radians(rng.uniform(-0.25, 0.25))
        out.append(Member(af, x0))
    return out
