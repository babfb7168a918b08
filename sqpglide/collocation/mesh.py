"""hp mesh refinement for LG collocation, in the spirit of Patterson & Rao (2014).

Error estimate per interval: the relative defect of the collocated solution between the
collocation points.  The state is the Lagrange polynomial through the start point and the LG
points (Eq. 7), the control the polynomial through the LG points (Eq. 8); on ``n_check`` points
in each interval

    e_k = max |dX/dt - f(X, U, t)| * dt_k / (1 + max |X|)          (per state, scaled)

which is zero at the LG points by construction and sees what the polynomials do between them
(the aliasing the thesis problem is prone to).  Refinement: an interval with e_k > tol gets
degree N + ceil(log(e_k/tol)/log(N)) when that stays within ``p_max`` (p-refinement, for smooth
solutions), otherwise it is split into ``split`` equal intervals of degree ``p_min``
(h-refinement).
"""
from __future__ import annotations

import math

import numpy as np

from .legendre_gauss import lagrange_diff_matrix, lagrange_interp_matrix
from .transcription import LGTranscription


def interval_errors(tr: LGTranscription, z, n_check: int = 25) -> np.ndarray:
    """Relative defect of the collocated state between the collocation points, per interval."""
    ocp = tr.ocp
    errs = []
    for (x0, X, U, t, dt), c, k in zip(tr.unpack(z), tr.colloc, range(len(tr.colloc))):
        tau_c = np.linspace(-1, 1, n_check + 2)[1:-1]
        S = np.vstack([x0, X])
        Lx = lagrange_interp_matrix(c["support"], tau_c)
        Dx = lagrange_diff_matrix(c["support"], tau_c)
        Lu = lagrange_interp_matrix(c["tau"], tau_c) if c["tau"].size > 1 else np.ones((n_check, 1))
        Xc, Uc = Lx @ S, Lu @ U
        tc = tr.s[k] * tr._tf(z) + (tau_c + 1) * dt / 2
        dX = (Dx @ S) * 2 / dt
        res = np.abs(dX - ocp.dynamics(Xc, Uc, tc)) * dt / ocp.x_scale
        scale = 1.0 + np.max(np.abs(S / ocp.x_scale), axis=0)
        errs.append(float(np.max(res / scale)))
    return np.array(errs)


def refine(mesh, degrees, errors, tol: float, p_min: int = 3, p_max: int = 12, split: int = 2):
    """New (mesh fractions, degrees) from the per-interval errors."""
    mesh = np.asarray(mesh, dtype=float)
    new_mesh, new_deg = [mesh[0]], []
    for k, (N, e) in enumerate(zip(degrees, errors)):
        a, b = mesh[k], mesh[k + 1]
        if e <= tol:
            new_mesh.append(b)
            new_deg.append(int(N))
            continue
        inc = max(1, math.ceil(math.log(e / tol) / math.log(max(N, 2))))
        if N + inc <= p_max:
            new_mesh.append(b)
            new_deg.append(int(N + inc))
        else:
            for j in range(1, split + 1):
                new_mesh.append(a + (b - a) * j / split)
                new_deg.append(int(p_min))
    return np.array(new_mesh), new_deg


def transfer(old: LGTranscription, z_old, new: LGTranscription) -> np.ndarray:
    """Initial guess on a new mesh by evaluating the old solution's polynomials."""
    ocp = old.ocp
    z = np.zeros(new.n_var)
    if new.free_time:
        z[new.i_tf] = z_old[old.i_tf]
    tf = old._tf(z_old)
    parts = old.unpack(z_old)

    def state_control(t):
        s = t / tf
        k = min(int(np.searchsorted(old.s, s, side="right") - 1), len(parts) - 1)
        x0, X, U, tt, dt = parts[k]
        c = old.colloc[k]
        tau = np.array([2 * (t - old.s[k] * tf) / dt - 1])
        xv = (lagrange_interp_matrix(c["support"], tau) @ np.vstack([x0, X]))[0]
        uv = (lagrange_interp_matrix(c["tau"], tau) @ U)[0] if c["tau"].size > 1 else U[0]
        return xv, np.clip(uv, ocp.u_lower, ocp.u_upper)

    for k, ((st, Xs, Us), c) in enumerate(zip(new.layout, new.colloc)):
        dt = (new.s[k + 1] - new.s[k]) * tf
        ts = new.s[k] * tf + (c["tau"] + 1) * dt / 2
        vals = [state_control(t) for t in ts]
        z[Xs] = (np.array([v[0] for v in vals]) / ocp.x_scale).ravel()
        z[Us] = (np.array([v[1] for v in vals]) / ocp.u_scale).ravel()
        if st is not None:
            z[st] = state_control(new.s[k] * tf)[0] / ocp.x_scale
    return z


def solve_hp(ocp, mesh=(0.0, 1.0), degrees=3, tol: float = 1e-6, max_refinements: int = 8,
             max_points: int = 400, solve=None, z0=None):
    """Solve, estimate, refine until every interval error <= tol or the size limit.

    ``solve(transcription, z0) -> OptimizeResult`` defaults to our SQP.  Returns a dict with the
    final transcription, result, mesh, degrees and the refinement history.
    """
    from ..sqp import minimize

    if solve is None:
        def solve(tr, z):
            return minimize(**tr.nlp(), x0=z, options={"maxiter": 300})
    mesh = np.asarray(mesh, dtype=float)
    degrees = list(np.broadcast_to(np.asarray(degrees, dtype=int), (mesh.size - 1,)))
    tr = LGTranscription(ocp, mesh, degrees)
    z = tr.initial_guess() if z0 is None else z0
    history = []
    for it in range(max_refinements + 1):
        res = solve(tr, z)
        errs = interval_errors(tr, res.x)
        history.append({"refinement": it, "intervals": len(degrees), "points": int(sum(degrees)),
                        "max_error": float(errs.max()), "objective": float(res.fun), "success": bool(res.success)})
        if errs.max() <= tol or sum(degrees) >= max_points or it == max_refinements:
            break
        new_mesh, new_deg = refine(mesh, degrees, errs, tol)
        new_tr = LGTranscription(ocp, new_mesh, new_deg)
        z = transfer(tr, res.x, new_tr)
        tr, mesh, degrees = new_tr, new_mesh, new_deg
    return {"transcription": tr, "result": res, "mesh": mesh, "degrees": degrees, "errors": errs,
            "history": history, "converged": bool(errs.max() <= tol)}
