"""Solve a CVP transcription with our SQP or scipy SLSQP, then verify densely."""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import OptimizeResult
from scipy.optimize import minimize as scipy_minimize

from ..ocp import OCP, control_at_start
from ..sqp import minimize
from ..verify import DENSE_DT, compare_with_nlp, dense_verify
from .pieces import solve_on_pieces
from .transcription import CVPTranscription

NLP_SOLVERS = ("sqpglide", "slsqp")
#: the quasi-Newton Hessian of our SQP on CVP NLPs: partitioned SR1 over the shooting
#: intervals (each element: its shooting state and the nodal controls its interpolant reaches),
#: each element convexified (docs/reproduction.md, "5. Convergence", for the measurements)
DEFAULT_HESSIAN = "partitioned-sr1"
#: a partitioned Hessian starts from finite-difference element Hessians (one colour per
#: Jacobian, at the first accepted point)
DEFAULT_SEED = "fd"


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

    @property
    def t_f(self) -> float:
        """The NLP's final time (its stop time), s."""
        return float(self.t_s)

    @property
    def objective(self) -> float:
        """The NLP's objective in the OCP's units."""
        return float(self.verification["objective_nlp"])

    @property
    def kkt(self) -> dict | None:
        return getattr(self.nlp, "kkt", None)


def solve_cvp(ocp: OCP, nodes, *, kind: str = "pchip", shooting="multiple", u_guess=None, z0=None,
              nlp_solver: str = "sqpglide", qp_solver: str = "clarabel", options: dict | None = None,
              callback=None,
              sample_dt: float = 1.0, dense_window: float = 20.0, samples: str = "dense", dt_max: float = 0.1,
              dense_dt: float = DENSE_DT, progress=None) -> CVPResult:
    """Transcribe ``ocp`` on ``nodes`` by CVP, solve, and re-simulate densely.

    The initial guess is ``z0`` (scaled variables) or nodal controls ``u_guess``
    (default: the middle of the control box) with shooting states from one
    forward simulation.  ``nlp_solver``: ``"sqpglide"`` (our SQP with
    ``qp_solver``) or ``"slsqp"`` (scipy, same NLP).  Our SQP uses the partitioned SR1 Hessian
    over :meth:`CVPTranscription.elements`, seeded with finite-difference element Hessians
    (``DEFAULT_HESSIAN``, ``DEFAULT_SEED``), unless ``options`` names another (block kinds get
    :meth:`CVPTranscription.blocks`); ``options={"sparse": True}`` passes the Jacobians as
    :meth:`CVPTranscription.sparse_jacobian`.  With PCHIP controls
    it solves piece by piece (:func:`sqpglide.cvp.pieces.solve_on_pieces`); its result carries
    ``certificate`` ("kkt", "nonsmooth" or None; None for SLSQP) and ``hessian`` (partitioned
    SR1 for multiple shooting, dense BFGS for single shooting unless ``options`` says otherwise).
    """
    if nlp_solver not in NLP_SOLVERS:
        raise ValueError(f"nlp_solver: choose from {', '.join(NLP_SOLVERS)}, got {nlp_solver!r}")
    if z0 is None:
        ocp.check_functions(control_at_start(ocp, u_guess))
    tr = CVPTranscription(ocp, nodes, kind=kind, shooting=shooting, dt_max=dt_max, sample_dt=sample_dt,
                          dense_window=dense_window, samples=samples)
    if z0 is None:
        if u_guess is None:
            u_guess = np.tile(ocp.default_control(), (tr.nodes.size, 1))
        u_guess = np.asarray(u_guess, dtype=float).reshape(tr.nodes.size, ocp.n_u)
        z0 = tr.initial_guess(u_guess)
    opts = dict(options or {})
    nlp = tr.nlp(sparse=bool(opts.get("sparse", False)) and nlp_solver == "sqpglide")
    t0 = time.perf_counter()
    if nlp_solver == "sqpglide":
        if "hessian" not in opts:
            # single shooting has no state blocks: one dense matrix over the controls
            opts["hessian"] = DEFAULT_HESSIAN if tr.M > 1 else "bfgs"
        if opts["hessian"].startswith("partitioned") and "hessian_seed" not in opts:
            opts["hessian_seed"] = DEFAULT_SEED
        if opts["hessian"].startswith("block") and opts.get("blocks") is None:
            opts["blocks"] = tr.blocks()
        needs_elements = opts["hessian"].startswith("partitioned") or opts["hessian"] == "fd"
        if needs_elements and opts.get("elements") is None:
            opts["elements"] = tr.elements
        if kind == "pchip":
            res = solve_on_pieces(tr, z0, qp_solver=qp_solver, options=opts, callback=callback,
                                  progress=progress)
        else:
            res = minimize(
                nlp["fun"],
                z0,
                jac=nlp["jac"],
                bounds=nlp["bounds"],
                constraints=nlp["constraints"],
                qp_solver=qp_solver,
                options=opts,
                callback=callback,
            )
            res.certificate = "kkt" if res.success else None
        res.hessian = opts["hessian"]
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
        res.certificate = None
    wall = time.perf_counter() - t0
    U, _ = tr.split(res.x)
    ev = tr.evaluate(res.x)
    ver = dense_verify(ocp, tr.control(res.x), dense_dt)
    # the re-simulation's own stop and objective against the NLP's (user units)
    ver.update(compare_with_nlp(ocp, ver, float(ocp.objective(ev["x_f"], ev["t_s"])), ev["t_s"]))
    return CVPResult(tr, res, np.asarray(res.x), tr.nodes, U, ev["t_s"], ver, wall, nlp_solver)
