"""Verification of an optimum: re-simulation on a dense grid and the worst violation of every constraint.

Every optimum the project reports goes through :func:`dense_verify`: the
optimal control is integrated again from x0 with a fine fixed step (default
0.02 s), the stop is located on that trajectory (first crossing of the
stopping manifold, Eq. 4.33), and each path constraint is checked at every
step point up to the stop (at the last one only where it does not repeat a terminal equality,
:func:`repeated_at_final_time`: there the equality's own check judges the final state).
"""
from __future__ import annotations

import math

import numpy as np

from .hermite import hermite_state
from .problem import OCP

DENSE_DT = 0.02


def dense_step(ocp: OCP, dt: float | None = None) -> float:
    """The re-simulation step: ``dt``, else 1/5000 of the horizon (``DenseCheckOptions.dense_dt``)."""
    return float(dt) if dt is not None else float(ocp.t_max / 5000.0)


def dense_verify(ocp: OCP, control, dt: float | None = None, *, x0=None, t_f: float | None = None) -> dict:
    """Re-simulate ``control`` (callable of t -> (..., n_u) or (...,) for n_u = 1) densely from
    ``x0`` (default ``ocp.x0``) over ``t_f`` (default ``t_max``; with a stop, up to it).

    Returns ``t, X, u`` up to the stop, ``t_s``, ``x_f``, ``stopped`` and
    ``violations``: per path constraint the worst violation in reporting units
    (e.g. degrees), relative to the bound's size (the constraint's scale for a zero bound, so
    it stays finite), and the extreme values; per boundary constraint (``boundary:NAME``) the
    worst violation of its bounds at the re-simulated ends, relative to its scale, and per
    interior-time constraint (``interior:NAME``) the same at the re-simulated states at the
    interior times.
    """
    dt = dense_step(ocp, dt)
    T = float(ocp.t_max if t_f is None else t_f)
    x0 = ocp.x0 if x0 is None else np.asarray(x0, dtype=float)
    n = max(1, int(math.ceil(T / dt - 1e-9)))
    h = T / n
    th = 0.5 * h * np.arange(2 * n + 1)
    u = np.asarray(control(th), dtype=float).reshape(2 * n + 1, ocp.n_u)
    X = ocp.integrate(x0[None], np.zeros(1), np.array([h]), np.array([n]), u[None])[0]
    t = h * np.arange(n + 1)
    return trajectory_report(ocp, t, X, u[::2], x0)


def piecewise_verify(ocp: OCP, control, t_mesh, starts, dt: float | None = None) -> dict:
    """Re-simulation restarted at every mesh point (a multiple-shooting re-simulation): piece k
    integrates ``control`` from ``starts[k]`` over [t_mesh[k], t_mesh[k+1]] with steps of at
    most ``dt`` (:func:`dense_step`), all pieces in one batched call.  An unstable system
    amplifies the control's interpolation error over a whole horizon (an open-loop
    re-simulation of a correct optimum can miss its end state), not over one interval.

    Returns the :func:`trajectory_report` of the stitched trajectory (each piece's end replaced
    by the next piece's start) and ``restart_defect``: the largest gap between a piece's end and
    the next start, per state relative to 1 + the state's largest magnitude along the
    trajectory, with ``restart_defect_at`` (the mesh point, s)."""
    dt = dense_step(ocp, dt)
    t_mesh = np.asarray(t_mesh, dtype=float)
    starts = np.atleast_2d(np.asarray(starts, dtype=float))
    lengths = np.diff(t_mesh)
    n = np.maximum(1, np.ceil(lengths / dt - 1e-9).astype(int))
    h = lengths / n
    m = int(n.max())
    th = t_mesh[:-1, None] + 0.5 * h[:, None] * np.minimum(np.arange(2 * m + 1)[None, :], 2 * n[:, None])
    u = np.asarray(control(th.ravel()), dtype=float).reshape(th.shape[0], 2 * m + 1, ocp.n_u)
    X = ocp.integrate(starts[:-1], t_mesh[:-1], h, n, u)
    ends = X[np.arange(n.size), n]
    ts, Xs, us = [], [], []
    for k in range(n.size):
        last = n[k] + 1 if k == n.size - 1 else n[k]
        ts.append(t_mesh[k] + h[k] * np.arange(last))
        Xs.append(X[k, :last])
        us.append(u[k, :2 * last - 1:2])
    Xall = np.vstack(Xs)
    size = 1.0 + np.max(np.abs(Xall), axis=0)
    gaps = np.max(np.abs(ends[:-1] - starts[1:-1]) / size, axis=1) if n.size > 1 else np.zeros(0)
    rep = trajectory_report(ocp, np.concatenate(ts), Xall, np.vstack(us), starts[0])
    k = int(np.argmax(gaps)) if gaps.size else 0
    rep.update(restart_defect=float(gaps.max(initial=0.0)),
               restart_defect_at=float(t_mesh[k + 1]) if gaps.size else float(t_mesh[-1]))
    return rep


def states_at(ocp: OCP, t, X, us, times) -> np.ndarray:
    """The states of a re-simulated trajectory at ``times``: its cubic Hermite interpolant
    (states and derivatives at the step points), exact at a step point."""
    out = []
    for s in times:
        k = int(np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 2))
        h = t[k + 1] - t[k]
        f0, f1 = ocp.dynamics(X[k], us[k], t[k]), ocp.dynamics(X[k + 1], us[k + 1], t[k + 1])
        out.append(hermite_state(X[k], X[k + 1], f0, f1, h, (s - t[k]) / h))
    return np.array(out)


def trajectory_report(ocp: OCP, t, X, us, x0) -> dict:
    """The stop, path and boundary checks and the objective of a re-simulated trajectory (states
    ``X`` and controls ``us`` at times ``t``): the report :func:`dense_verify` describes."""
    stopped = False
    if ocp.stop is not None:
        D = ocp.stop(X)
        cross = np.flatnonzero((D[:-1] >= 0) & (D[1:] < 0))
        if cross.size:
            k = int(cross[0])
            h = t[k + 1] - t[k]
            f0 = ocp.dynamics(X[k], us[k], t[k])
            f1 = ocp.dynamics(X[k + 1], us[k + 1], t[k + 1])
            tau = D[k] / (D[k] - D[k + 1])
            for _ in range(50):
                g = ocp.stop(hermite_state(X[k], X[k + 1], f0, f1, h, tau))
                gp = (ocp.stop(hermite_state(X[k], X[k + 1], f0, f1, h, tau + 1e-7))
                      - ocp.stop(hermite_state(X[k], X[k + 1], f0, f1, h, tau - 1e-7))) / 2e-7
                step = g / gp if gp != 0 else 0.0
                tau -= step
                if abs(step) < 1e-14:
                    break
            xf = hermite_state(X[k], X[k + 1], f0, f1, h, tau)
            uf = (1 - tau) * us[k] + tau * us[k + 1]
            X = np.vstack([X[:k + 1], xf])
            us = np.vstack([us[:k + 1], uf])
            t = np.r_[t[:k + 1], t[k] + tau * h]
            stopped = True
    viol = {}
    upto = judged(ocp, t.size)
    for pc in ocp.path:
        k = upto[pc.name]
        rep, over, lo, hi, size = _path_excess(pc, X[:k], us[:k], t[:k])
        worst = float(max(np.max(over, initial=0.0), 0.0))
        i = int(np.argmax(over))
        viol[pc.name] = {"max_violation": worst, "relative": worst / max(size, 1e-300), "unit": pc.unit,
                         "min": float(rep.min()), "max": float(rep.max()), "at_t": float(t[i]),
                         "bounds": [lo, hi]}
    viol.update(_condition_violations(ocp.boundary, (x0, X[-1], float(t[-1])), "boundary", float(t[-1])))
    J = float(ocp.objective(X[-1], float(t[-1])))
    if ocp.interior_times:
        Xj = states_at(ocp, t, X, us, ocp.interior_times)
        J += float(ocp.interior_cost(Xj)) if ocp.interior_cost is not None else 0.0
        viol.update(_condition_violations(ocp.interior, (Xj,), "interior", ocp.interior_times[-1]))
    return {"t": t, "X": X, "u": us, "t_s": float(t[-1]), "t_f": float(t[-1]), "x_f": X[-1],
            "objective": J, "stopped": stopped,
            "dt": float(np.max(np.diff(t), initial=0.0)), "violations": viol}


def _path_excess(pc, X, u, t):
    """One path constraint along a trajectory: its values in reporting units, by how much they
    exceed a bound (negative inside), the bounds in reporting units, and the size violations
    are relative to (:func:`_violation_scale`)."""
    rep = np.asarray(pc.report(pc.fun(X, u, t)), dtype=float)
    lo = float(pc.report(np.array(pc.lower))) if np.isfinite(pc.lower) else -np.inf
    hi = float(pc.report(np.array(pc.upper))) if np.isfinite(pc.upper) else np.inf
    return rep, np.maximum(lo - rep, rep - hi), lo, hi, _violation_scale(pc, lo, hi)


#: relative violation of a path bound on the dense grid up to which an optimum is dense-feasible
DENSE_TOL = 1e-3

#: random final points on which :func:`repeated_at_final_time` compares the functions, and the
#: cosine above which two of them count as one
REPEAT_SAMPLES, REPEAT_COSINE = 6, 1.0 - 1e-10


def repeated_at_final_time(ocp: OCP) -> frozenset:
    """The names of the path constraints that repeat a terminal equality at t_f: a finite side
    (v - lower or upper - v) proportional to an equality row of a
    :class:`~sqpglide.ocp.problem.BoundaryConstraint` (fun - lower, lower = upper) on
    REPEAT_SAMPLES random final points (states x0 + x_scale N(0, 1), controls u_scale N(0, 1),
    times in [t_max / 2, t_max]; a fixed seed).  The SUGV closure's h >= 0 and h(t_f) = 0 are
    such a pair.  At t_f such a constraint is the equality, judged by the equality's tolerance
    (the dense check) and not imposed twice (the collocation's check rows: two active rows with
    parallel gradients have no bounded multipliers, and the interior point's grew to 1e18 on
    that problem's last mesh)."""
    eqs = [b for b in ocp.boundary if np.all(np.asarray(b.lower) == np.asarray(b.upper))]
    if not ocp.path or not eqs:
        return frozenset()
    rng = np.random.default_rng(0)
    n = REPEAT_SAMPLES
    X = ocp.x0[None, :] + np.asarray(ocp.x_scale) * rng.normal(size=(n, ocp.n_x))
    U = np.asarray(ocp.u_scale) * rng.normal(size=(n, ocp.n_u)) if ocp.n_u else np.zeros((n, 0))
    t = ocp.t_max * rng.uniform(0.5, 1.0, n)
    with np.errstate(all="ignore"):
        rows = []
        for b in eqs:
            g = np.array([np.atleast_1d(b.fun(ocp.x0, X[i], t[i])) for i in range(n)], dtype=float)
            rows += list((g - np.asarray(b.lower, dtype=float)).T)
        names = set()
        for pc in ocp.path:
            v = np.asarray(pc.fun(X, U, t), dtype=float).reshape(n)
            sides = [v - bound for bound in (pc.lower, pc.upper) if np.isfinite(bound)]
            if any(parallel(a, g) for a in sides for g in rows):
                names.add(pc.name)
    return frozenset(names)


def parallel(a, b) -> bool:
    """Whether two finite, nonzero vectors are parallel to REPEAT_COSINE."""
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return False
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    return na > 0 and nb > 0 and abs(float(a @ b)) >= REPEAT_COSINE * na * nb


def judged(ocp: OCP, n: int) -> dict:
    """Per path constraint, how many of a trajectory's n samples its dense check judges: all, or
    all but the last where it repeats a terminal equality (:func:`repeated_at_final_time`)."""
    final = repeated_at_final_time(ocp) if n > 1 else frozenset()
    return {pc.name: n - 1 if pc.name in final else n for pc in ocp.path}


def violation_peaks(ocp: OCP, report: dict, threshold: float, t=None, names=None) -> dict:
    """Per path constraint (those in ``names``, default all), the times of the local maxima of
    its relative violation along a :func:`dense_verify` report that exceed ``threshold`` (the
    semi-infinite constraint's worst points between the samples of a transcription), sorted;
    ``t`` replaces the report's times (the transcription's own time, when the report's are the
    problem's)."""
    X, u = report["X"], report["u"]
    t = report["t"] if t is None else np.asarray(t, dtype=float)
    peaks, upto = {}, judged(ocp, t.size)
    for pc in ocp.path:
        if names is not None and pc.name not in names:
            continue
        k = upto[pc.name]
        _, over, _, _, size = _path_excess(pc, X[:k], u[:k], t[:k])
        r = over / max(size, 1e-300)
        left = np.r_[-np.inf, r[:-1]]
        right = np.r_[r[1:], -np.inf]
        peaks[pc.name] = np.unique(t[:k][(r > threshold) & (r >= left) & (r > right)])
    return peaks


#: relative disagreement of the re-simulated objective or final time with the NLP's above which
#: an optimum is not verified
VERIFY_TOL = 1e-3
#: an objective gap is relative to |J_nlp|, but at least this share of the objective's scale (an
#: optimum at J = 0, a perfect fit, would otherwise be compared to rounding)
OBJECTIVE_FLOOR = 1e-6


def compare_with_nlp(ocp: OCP, report: dict, objective_nlp: float, t_f_nlp: float,
                     tol: float = VERIFY_TOL) -> dict:
    """The dense re-simulation's own final time and objective against the NLP's (user units).

    With a stopping manifold the re-simulation stops where *it* first crosses the manifold,
    which can be earlier than the NLP's t_f when the collocated state dips below it between
    the collocation points (or never, when the NLP's stop is not reached); either shows as a
    gap here.  Relative gaps: |J_dense - J_nlp| / max(|J_nlp|, OBJECTIVE_FLOOR objective_scale,
    1e-12) and |t_dense - t_nlp| / max(|t_nlp|, 1e-12); ``agrees`` when both are within ``tol``
    and, with a stopping manifold, the re-simulation stopped."""
    size = max(abs(objective_nlp), OBJECTIVE_FLOOR * float(ocp.objective_scale), 1e-12)
    obj_gap = abs(report["objective"] - objective_nlp) / size
    tf_gap = abs(report["t_f"] - t_f_nlp) / max(abs(t_f_nlp), 1e-12)
    stop_ok = ocp.stop is None or bool(report["stopped"]) or t_f_nlp >= ocp.t_max * (1 - 1e-9)
    return {"objective_nlp": float(objective_nlp), "t_f_nlp": float(t_f_nlp), "objective_gap": float(obj_gap),
            "t_f_gap": float(tf_gap), "tol": float(tol),
            "agrees": bool(obj_gap <= tol and tf_gap <= tol and stop_ok)}


def _condition_violations(constraints, args: tuple, kind: str, at_t: float) -> dict:
    """Per boundary constraint (``args`` the ends (x0, x_f, t_f)) or interior-time constraint
    (``args`` the states at the interior times) of a problem without parameters, its worst
    violation, absolute and relative to its scale, as ``KIND:NAME``."""
    out = {}
    for b in constraints:
        v = np.atleast_1d(np.asarray(b.fun(*args), dtype=float))
        lo = np.broadcast_to(np.asarray(b.lower, dtype=float), v.shape)
        hi = np.broadcast_to(np.asarray(b.upper, dtype=float), v.shape)
        sc = np.broadcast_to(np.asarray(1.0 if b.scale is None else b.scale, dtype=float), v.shape)
        over = np.maximum(np.maximum(lo - v, v - hi), 0.0)
        out[f"{kind}:{b.name}"] = {"max_violation": float(over.max(initial=0.0)),
                                     "relative": float((over / sc).max(initial=0.0)), "unit": "",
                                     "min": float(v.min(initial=np.inf)),
                                     "max": float(v.max(initial=-np.inf)),
                                     "at_t": float(at_t), "bounds": [lo.tolist(), hi.tolist()]}
    return out


def _violation_scale(pc, lo: float, hi: float) -> float:
    """What a violation is relative to (reporting units): the size of the largest finite bound;
    where that is zero (or there is none), the constraint's own scale, so relative violations
    stay finite."""
    size = max((abs(b) for b in (lo, hi) if np.isfinite(b)), default=0.0)
    if size > 0.0:
        return size
    ref = pc.lower if np.isfinite(pc.lower) else (pc.upper if np.isfinite(pc.upper) else 0.0)
    scale = abs(float(pc.report(np.array(ref + pc.scale))) - float(pc.report(np.array(ref))))
    return scale if np.isfinite(scale) and scale > 0.0 else 1.0


def worst_violation(report: dict) -> float:
    """Largest relative violation over all path constraints of a :func:`dense_verify` report."""
    return max((v["relative"] for v in report["violations"].values()), default=0.0)
