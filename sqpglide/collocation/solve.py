"""Solve an OCP by hp-adaptive LG collocation with the sparse SCP, then verify densely."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import OptimizeResult

from ..ocp import OCP
from ..verify import DENSE_DT, dense_verify
from .mesh import evaluate_polynomials, history_row, solve_hp, transfer
from .transcription import LGTranscription


def graded_mesh(n_intervals: int, n_graded: int = 60, chi: float = 1000.0, until: float = 0.02) -> np.ndarray:
    """``n_intervals`` equal intervals, with the part before ``until`` (fraction of t_f) replaced
    by the nodes of the exponential grid of Eqs. (4.48-4.51) with ``n_graded`` nodes and spacing
    factor ``chi``: fine where the release transient needs it, uniform after.  Fractions of t_f."""
    from ..cvp.grids import exponential_grid
    uni = np.linspace(0.0, 1.0, int(n_intervals) + 1)
    if n_graded < 2:
        return uni
    exp = exponential_grid(0.0, 1.0, int(n_graded) + 1, chi)
    return np.unique(np.r_[exp[exp < until], uni[uni >= until]])


def violated_intervals(tr: LGTranscription, z, report: dict, rel_tol: float = 5e-4) -> np.ndarray:
    """Mesh intervals in which the dense re-simulation (``report`` of :func:`dense_verify`)
    violates a path constraint by more than ``rel_tol`` of its bound, with their neighbours."""
    ocp = tr.ocp
    t, X, U = report["t"], report["X"], report["u"]
    bad = np.zeros(t.size, dtype=bool)
    for pc in ocp.path:
        v = pc.fun(X, U, t)
        for b, sign in ((pc.lower, -1.0), (pc.upper, 1.0)):
            if np.isfinite(b):
                bad |= sign * (v - b) > rel_tol * max(abs(b), pc.scale)
    tf = tr._tf(z)
    k = np.clip(np.searchsorted(tr.s * tf, t[bad], side="right") - 1, 0, len(tr.degrees) - 1)
    k = np.unique(np.r_[k, k - 1, k + 1])
    return k[(k >= 0) & (k < len(tr.degrees))]


@dataclass
class CollocationResult:
    """An hp collocation solve: the final mesh's NLP result, the mesh history, the dense check."""
    transcription: LGTranscription
    nlp: OptimizeResult
    z: np.ndarray
    mesh: np.ndarray                 # interval boundaries as fractions of t_f
    degrees: list                    # LG points per interval
    errors: np.ndarray               # estimated relative defect per interval (final mesh)
    history: list                    # one row per solved mesh
    t_f: float
    verification: dict               # dense_verify report of the re-simulated control
    wall_time: float
    extra: dict = field(default_factory=dict)

    @property
    def n_points(self) -> int:
        return int(sum(self.degrees))

    @property
    def n_checked_intervals(self) -> int:
        """Intervals of the final mesh with check points (path constraints between LG points)."""
        return int(sum(self.transcription.path_checks))

    def control(self, t):
        """The collocated control (each interval's Lagrange polynomial), clipped to its box."""
        return evaluate_polynomials(self.transcription, self.z, t)[1]

    def state(self, t):
        return evaluate_polynomials(self.transcription, self.z, t)[0]


def solve_collocation(ocp: OCP, *, mesh=None, degrees=4, n_intervals: int = 300, n_graded: int = 60,
                      chi: float = 1000.0, graded_until: float = 0.02, u_guess=None,
                      t_guess: float | None = None, tol: float = 1e-6, max_refinements: int = 2,
                      max_points: int = 4000, scp_options: dict | None = None, solve=None, progress=None,
                      callback=None,
                      dense_dt: float = DENSE_DT, feasibility_refinements: int = 4,
                      feasibility_tol: float = 2.5e-4) -> CollocationResult:
    """hp collocation of ``ocp`` (Appendix A.2) solved by :func:`.scp_sparse.scp_sparse`
    (or by ``solve(transcription, z0) -> OptimizeResult`` on every mesh, e.g. IPOPT).

    Initial mesh: ``mesh`` (fractions of t_f) or :func:`graded_mesh` (``n_intervals`` equal
    intervals, the first graded for the release transient), each interval with ``degrees`` LG
    points.  Initial guess: the control held at ``u_guess`` (default: mid-box; a callable
    ``u_guess(t)`` is used as a control history, e.g. a CVP solution's),
    states from one forward simulation, t_f = ``t_guess``.  Refinement: :func:`.mesh.refine`
    until every interval's estimated error is below ``tol``, ``max_points`` or
    ``max_refinements``; each new mesh starts from the previous control re-simulated.
    The optimal control is re-simulated with step ``dense_dt`` and every path constraint checked;
    while that re-simulation violates a bound by more than ``feasibility_tol`` (relative) and
    ``feasibility_refinements`` allow, the intervals where it does (and their neighbours) get
    check points (the path constraints imposed between the LG points as well, see
    :class:`.transcription.LGTranscription`); checked intervals that still violate are split into
    pieces of 3 LG points; the NLP is re-solved from the previous solution.  The collocation
    constraints hold only at the LG points, and this is the refinement that sees what happens
    between them.
    """
    mesh = (
        graded_mesh(n_intervals, n_graded, chi, graded_until)
        if mesh is None
        else np.asarray(mesh, dtype=float)
    )
    degs = list(np.broadcast_to(np.asarray(degrees, dtype=int), (mesh.size - 1,)))
    tr0 = LGTranscription(ocp, mesh, degs, t_guess=t_guess)
    z0 = tr0.initial_guess(control=u_guess) if callable(u_guess) else tr0.initial_guess(u_const=u_guess)
    from .mesh import interval_errors
    from .scp_sparse import scp_sparse
    if solve is None:
        def solve(tr_, z_):
            return scp_sparse(tr_, z_, **{"maxiter": 300, **(scp_options or {})}, callback=callback)
    t0 = time.perf_counter()
    out = solve_hp(ocp, mesh, degs, tol=tol, max_refinements=max_refinements, max_points=max_points, z0=z0,
                   t_guess=t_guess, progress=progress, solve=solve, transfer_how="simulate")
    tr, res = out["transcription"], out["result"]
    mesh, degs, errs, history = out["mesh"], list(out["degrees"]), out["errors"], out["history"]
    ver = dense_verify(ocp, lambda t: evaluate_polynomials(tr, res.x, t)[1], dense_dt)
    z_start = None                           # the initial guess of the final mesh's solve
    checks = [False] * len(degs)
    for _ in range(int(feasibility_refinements)):
        ks = violated_intervals(tr, res.x, ver, feasibility_tol)
        if ks.size == 0:
            break
        mesh, degs, checks, n_new, n_split = _feasibility_step(mesh, degs, checks, ks)
        new_tr = LGTranscription(ocp, mesh, degs, t_guess=t_guess, path_checks=checks)
        z_new = transfer(tr, res.x, new_tr, "polynomials") if n_split else res.x
        z_start = z_new
        res = solve(new_tr, z_new)
        tr = new_tr
        errs = interval_errors(tr, res.x)
        ver = dense_verify(ocp, lambda t: evaluate_polynomials(tr, res.x, t)[1], dense_dt)
        history.append(history_row(len(history), tr, res, errs, kind="dense-violation checks/splits",
                                    checked_intervals=int(n_new), split_intervals=int(n_split)))
        if progress is not None:
            progress(history[-1])
    wall = time.perf_counter() - t0
    return CollocationResult(tr, res, np.asarray(res.x), mesh, degs, errs, history, tr._tf(res.x), ver, wall,
                             extra={"z_start_final": z_start})


def _feasibility_step(mesh, degs, checks, ks):
    """One round of the dense-violation refinement on intervals ``ks``: an interval without
    check points gets them; one that has them and still violates is split into pieces of 3 LG
    points (max(2, ceil(N/3)) of them, all checked).  Returns (mesh, degrees, checks,
    newly checked, split)."""
    kset = set(int(k) for k in ks)
    new_mesh, new_deg, new_chk = [mesh[0]], [], []
    n_new = n_split = 0
    for k in range(len(degs)):
        if k in kset and checks[k]:
            pieces = max(2, int(np.ceil(degs[k] / 3)))
            for j in range(1, pieces):
                new_mesh.append(mesh[k] + (mesh[k + 1] - mesh[k]) * j / pieces)
            new_deg += [3] * pieces
            new_chk += [True] * pieces
            n_split += 1
        else:
            new_deg.append(degs[k])
            new_chk.append(bool(checks[k] or k in kset))
            n_new += int(k in kset and not checks[k])
        new_mesh.append(mesh[k + 1])
    return np.array(new_mesh), new_deg, new_chk, n_new, n_split
