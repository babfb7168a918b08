"""Solve an OCP by hp-adaptive LG collocation with the sparse SCP, then verify densely."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import OptimizeResult

from ..ocp import OCP
from ..verify import DENSE_DT, dense_verify
from .mesh import evaluate_polynomials, solve_hp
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

    def control(self, t):
        """The collocated control (each interval's Lagrange polynomial), clipped to its box."""
        return evaluate_polynomials(self.transcription, self.z, t)[1]

    def state(self, t):
        return evaluate_polynomials(self.transcription, self.z, t)[0]


def solve_collocation(ocp: OCP, *, mesh=None, degrees=4, n_intervals: int = 300, n_graded: int = 60,
                      chi: float = 1000.0, graded_until: float = 0.02, u_guess=None,
                      t_guess: float | None = None, tol: float = 1e-6, max_refinements: int = 2,
                      max_points: int = 4000, scp_options: dict | None = None, progress=None, callback=None,
                      dense_dt: float = DENSE_DT) -> CollocationResult:
    """hp collocation of ``ocp`` (Appendix A.2) solved by :func:`.scp_sparse.scp_sparse`.

    Initial mesh: ``mesh`` (fractions of t_f) or :func:`graded_mesh` (``n_intervals`` equal
    intervals, the first graded for the release transient), each interval with ``degrees`` LG
    points.  Initial guess: the control held at ``u_guess`` (default: mid-box),
    states from one forward simulation, t_f = ``t_guess``.  Refinement: :func:`.mesh.refine`
    until every interval's estimated error is below ``tol``, ``max_points`` or
    ``max_refinements``; each new mesh starts from the previous control re-simulated.
    The optimal control is re-simulated with step ``dense_dt`` and every path constraint checked.
    """
    mesh = graded_mesh(n_intervals, n_graded, chi, graded_until) if mesh is None else np.asarray(mesh, dtype=float)
    degs = list(np.broadcast_to(np.asarray(degrees, dtype=int), (mesh.size - 1,)))
    tr0 = LGTranscription(ocp, mesh, degs, t_guess=t_guess)
    z0 = tr0.initial_guess(u_const=u_guess)
    t0 = time.perf_counter()
    out = solve_hp(ocp, mesh, degs, tol=tol, max_refinements=max_refinements, max_points=max_points, z0=z0,
                   t_guess=t_guess, progress=progress, callback=callback, scp_options=scp_options,
                   transfer_how="simulate")
    wall = time.perf_counter() - t0
    tr, res = out["transcription"], out["result"]
    ver = dense_verify(ocp, lambda t: evaluate_polynomials(tr, res.x, t)[1], dense_dt)
    return CollocationResult(tr, res, np.asarray(res.x), out["mesh"], out["degrees"], out["errors"],
                             out["history"], tr._tf(res.x), ver, wall)
