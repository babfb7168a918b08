"""Per-backend settings for qpsolvers: adding a backend is one entry here.

Each entry gives the keyword settings passed through ``qpsolvers.solve_problem``
for a "tight" solve (what SQP needs), an optional retry setting used when our
residual check fails, an optional ``regularize`` (a retry on P + delta I, delta that share of
P's largest diagonal entry, for backends that need P positive definite), optional ``degenerate``
settings for QPs whose Hessian vanishes on many variables (the elastic subproblems, whose slacks
have a linear cost only), and whether the backend wants sparse matrices and takes a primal warm
start.  Any other backend in
``qpsolvers.available_solvers`` works with its own defaults.

Every loop a backend has is capped by iterations (the results then do not depend on the
machine's speed), and a backend that takes a time limit gets :data:`TIME_LIMIT` as a safety net
that a working solve never reaches: a QP whose attempt ends there is a failed attempt.
"""
from __future__ import annotations

import osqp
import qpsolvers

_OSQP_POLISH = "polishing" if int(osqp.__version__.split(".")[0]) >= 1 else "polish"

#: seconds any one attempt may take, for the backends that take a time limit
TIME_LIMIT = 60.0

BACKENDS: dict[str, dict] = {
    # OSQP's defaults (eps 1e-3) are far too loose for a converging SQP; polishing gives
    # active-set accuracy but can report success with a large dual residual (osqp #790),
    # hence the unpolished, tighter retry.  eps 1e-8: the polished answers meet our check
    # (qp_tol 1e-7); at 1e-10 the ADMM ran to its iteration cap on the ill-conditioned
    # quasi-Newton QPs of the hanging chain for the same answers (docs/measurements.md)
    "osqp": {"sparse": True, "warm_start": True,
             "settings": {"eps_abs": 1e-8, "eps_rel": 1e-8, "eps_prim_inf": 1e-9,
                          "eps_dual_inf": 1e-9, "max_iter": 20000, _OSQP_POLISH: True,
                          "polish_refine_iter": 10, "time_limit": TIME_LIMIT},
             "retry": {"eps_abs": 1e-12, "eps_rel": 1e-12, "max_iter": 40000, _OSQP_POLISH: False,
                       "adaptive_rho_interval": 25}},
    "clarabel": {"sparse": True, "warm_start": False,
                 "settings": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10,
                              "tol_ktratio": 1e-8, "max_iter": 200, "time_limit": TIME_LIMIT}},
    "proxqp": {"sparse": False, "warm_start": True,
               # without the duality-gap test ProxQP stops with complementarity ~1e-6;
               # caps on its outer, inner (qpsolvers cannot set that one: .proxqp_backend),
               # preconditioner and refinement loops: as a fallback on an ill-conditioned QP the
               # default inner cap of 1500 per outer iteration let one call run for minutes
               "settings": {"eps_abs": 1e-10, "eps_rel": 0.0, "check_duality_gap": True,
                            "eps_duality_gap_abs": 1e-10, "eps_duality_gap_rel": 0.0,
                            "max_iter": 2000, "max_iter_in": 100, "preconditioner_max_iter": 10,
                            "nb_iterative_refinement": 10}},
    # proximal interior point; takes the bounds lb <= x <= ub natively (the SCP's trust box is most
    # of its inequalities), hence its use for the large sparse collocation subproblems
    "piqp": {"sparse": True, "warm_start": False,
             "settings": {"eps_abs": 1e-9, "eps_rel": 1e-10, "check_duality_gap": True,
                          "eps_duality_gap_abs": 1e-9, "eps_duality_gap_rel": 1e-10, "max_iter": 250,
                          "iterative_refinement_max_iter": 10},
             # on the SCP's elastic subproblems (38 000 variables, 27 000 of them slacks) the
             # proximal regularization fell to its floor of 1e-10 and the steps to 1e-2 of their
             # length: 250 iterations, and 7 of 23 failed our check in one SUGV run; with a floor
             # of 1e-8 and iterative refinement at every step, every one passed, mostly in 25-90
             # (docs/measurements.md)
             "degenerate": {"reg_lower_limit": 1e-8, "iterative_refinement_always_enabled": True}},
    "daqp": {"sparse": False, "warm_start": False, "settings": {"iter_limit": 1000}},
    # proximal augmented Lagrangian (not a dependency; used when installed): its default
    # tolerances of 1e-4 fail our check, 1e-10 passes it
    "qpalm": {"sparse": True, "warm_start": True, "settings": {"eps_abs": 1e-10, "eps_rel": 1e-10}},
    # Goldfarb-Idnani factors P by Cholesky: a quasi-Newton matrix that rounding has left
    # singular (an eigenvalue 1e-18 of the largest) is refused, hence the regularized retry (at 1e-12
    # of the largest diagonal entry its Cholesky loses the accuracy our check asks for)
    "quadprog": {"sparse": False, "warm_start": False, "settings": {}, "regularize": 1e-9},
    "highs": {"sparse": True, "warm_start": False, "settings": {"output_flag": False,
                                                                "time_limit": TIME_LIMIT}},
    "scs": {"sparse": True, "warm_start": True, "settings": {"eps_abs": 1e-9, "eps_rel": 1e-9,
                                                          "max_iters": 100000,
                                                          "time_limit_secs": TIME_LIMIT}},
}

#: tried in order when the requested backend fails our check twice.  The repeatable backends
#: first: ProxQP (0.8) answers the same QP in more than one way from call to call, in the last
#: bits (docs/runs.md, "Repeatable records"), so it comes last, for the QPs every other backend
#: failed (an indefinite quasi-Newton matrix, where its proximal iteration still finds a KKT
#: point); a run that reaches it names it in its history and may not repeat bit for bit.
FALLBACKS = ("clarabel", "daqp", "osqp", "proxqp")


def available() -> list[str]:
    """Backends qpsolvers can run on this machine, and "cvxpy" (the QP stated in cvxpy)."""
    return list(qpsolvers.available_solvers) + ["cvxpy"]


def check_backend(name) -> None:
    """A ValueError unless ``name`` is a backend this layer can run: one of
    ``qpsolvers.available_solvers``, ``"cvxpy"``, or ``"cvxpy:SOLVER"`` with SOLVER one of
    ``cvxpy.installed_solvers()``."""
    if not isinstance(name, str):
        raise ValueError(f"qp_solver: expected a backend name, got {name!r}")
    if name.startswith("cvxpy:"):
        import cvxpy
        if name[len("cvxpy:"):] not in cvxpy.installed_solvers():
            raise ValueError(f"qp_solver: cvxpy has no solver '{name[6:]}' "
                             f"(installed: {', '.join(cvxpy.installed_solvers())})")
        return
    spec(name)


def check_qp(label, name, value):
    """A settings check: ``value`` is a QP backend the QP layer runs (:func:`check_backend`)."""
    try:
        check_backend(value)
    except ValueError as exc:
        raise ValueError(f"{label}: {name}: {str(exc).removeprefix('qp_solver: ')}") from None


def spec(name: str) -> dict:
    """Settings entry for a backend (defaults for unknown-but-available ones); ``"cvxpy"`` or
    ``"cvxpy:SOLVER"`` states the QP in cvxpy (:mod:`.cvxpy_backend`)."""
    if name == "cvxpy" or name.startswith("cvxpy:"):
        # the retry: on a 967-point SUGV subproblem Clarabel behind cvxpy (cvxpy's own
        # canonical form) stopped with NumericalError where it solved the same QP through
        # qpsolvers; a larger static regularization solved it
        retry = {"static_regularization_constant": 1e-7} if name in ("cvxpy", "cvxpy:CLARABEL") else {}
        return {"sparse": True, "warm_start": False, "settings": {}, **({"retry": retry} if retry else {})}
    if name not in qpsolvers.available_solvers:
        raise ValueError(f"qp_solver: '{name}' is not available "
                         f"(installed: {', '.join(qpsolvers.available_solvers)})")
    return BACKENDS.get(name, {"sparse": name in qpsolvers.sparse_solvers,
                               "warm_start": False, "settings": {}})
