"""Solve a CVP transcription with our SQP or scipy SLSQP, then verify densely."""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import OptimizeResult
from scipy.optimize import minimize as scipy_minimize

from ..ocp import OCP
from ..sqp import minimize
from ..verify import DENSE_DT, dense_verify
from .transcription import CVPTranscription

NLP_SOLVERS = ("sqpglide", "slsqp")


@dataclass
class CVPResult:
    """A CVP solve: the NLP result, the control, and the dense verification."""
    transcription: CVPTranscription
    nlp: OptimizeResult
    z: np.ndarray
    nodes: np.ndarray
    U: np.ndarray                    # nodal controls (physical units), (N, n_u)
    t_s: float                       # stop time of the NLP
    verification: dict               # dense_verify report
    wall_time: float
    nlp_solver: str
    extra: dict = field(default_factory=dict)

    @property
    def control(self):
        return self.transcription.control(self.z)


def solve_cvp(ocp: OCP, nodes, *, kind: str = "pchip", shooting="multiple", u_guess=None, z0=None,
              nlp_solver: str = "sqpglide", qp_solver: str = "clarabel", options: dict | None = None,
              callback=None,
              sample_dt: float = 1.0, dense_window: float = 20.0, samples: str = "dense", dt_max: float = 0.1,
              dense_dt: float = DENSE_DT) -> CVPResult:
    """Transcribe ``ocp`` on ``nodes`` by CVP, solve, and re-simulate densely.

    The initial guess is ``z0`` (scaled variables) or nodal controls ``u_guess``
    (default: the middle of the control box) with shooting states from one
    forward simulation.  ``nlp_solver``: ``"sqpglide"`` (our SQP with
    ``qp_solver``) or ``"slsqp"`` (scipy, same NLP).
    """
    if nlp_solver not in NLP_SOLVERS:
        raise ValueError(f"nlp_solver: choose from {', '.join(NLP_SOLVERS)}, got {nlp_solver!r}")
    tr = CVPTranscription(ocp, nodes, kind=kind, shooting=shooting, dt_max=dt_max, sample_dt=sample_dt,
                          dense_window=dense_window, samples=samples)
    if z0 is None:
        if u_guess is None:
            u_guess = np.tile(0.5 * (ocp.u_lower + ocp.u_upper), (tr.nodes.size, 1))
        u_guess = np.asarray(u_guess, dtype=float).reshape(tr.nodes.size, ocp.n_u)
        z0 = tr.initial_guess(u_guess)
    nlp = tr.nlp()
    opts = dict(options or {})
    t0 = time.perf_counter()
    if nlp_solver == "sqpglide":
        res = minimize(nlp["fun"], z0, jac=nlp["jac"], bounds=nlp["bounds"], constraints=nlp["constraints"],
                       qp_solver=qp_solver, options=opts, callback=callback)
    else:
        sl = {
            "maxiter": opts.get("maxiter", 200),
            "ftol": opts.get("ftol", 1e-10),
            "disp": opts.get("disp", False),
        }
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = scipy_minimize(nlp["fun"], z0, jac=nlp["jac"], bounds=nlp["bounds"],
                                 constraints=nlp["constraints"], method="SLSQP", options=sl,
                                 callback=callback)
        e = tr.evaluate(res.x)
        res.maxcv = float(max(np.max(np.abs(e["ceq"]), initial=0.0), np.max(-e["cin"], initial=0.0)))
        res.kkt = None
        res.history = []
    wall = time.perf_counter() - t0
    U, _ = tr.split(res.x)
    ev = tr.evaluate(res.x)
    ver = dense_verify(ocp, tr.control(res.x), dense_dt)
    return CVPResult(tr, res, np.asarray(res.x), tr.nodes, U, ev["t_s"], ver, wall, nlp_solver)
