"""Exceptions raised for bad user input, and the termination status every solver reports."""
from __future__ import annotations

from enum import IntEnum


class InputError(ValueError):
    """A file, field or argument given by the user is invalid.

    The message is one line naming the file/field/argument; the CLI prints it
    as is and exits with status 2.
    """


class Status(IntEnum):
    """How an NLP solve ended, the same code in every solver of the package: the SQP
    (:func:`sqpglide.minimize`), both SCPs of the collocation
    (:func:`sqpglide.collocation.scp_sparse.scp_sparse`, :func:`sqpglide.collocation.cvxpy_scp.scp`)
    and the CVP's solve on PCHIP pieces.  A result's ``status`` is one of these (an ``int``
    subclass, so ``res.status == 0`` keeps working); :attr:`meaning` says what it means,
    :attr:`message` is the text a result's ``message`` starts from."""
    SUCCESS = 0
    MAXITER = 1
    MAXFEV = 2
    NO_STEP = 3
    INFEASIBLE = 4
    QP_FAILED = 5
    CALLBACK = 6
    CALLBACK_STOP_ITERATION = 7
    STALLED = 8

    @property
    def meaning(self) -> str:
        """What the code means, in the same words for every solver."""
        return MEANINGS[self]

    @property
    def message(self) -> str:
        """The result message for this status (a solver may add which test held)."""
        return MESSAGES[self]


MEANINGS = {
    Status.SUCCESS: "converged: a KKT point within the tolerances",
    Status.MAXITER: "iteration limit reached",
    Status.MAXFEV: "function evaluation limit reached",
    Status.NO_STEP: "no acceptable step: the line search failed (SQP) or the trust region collapsed (SCP)",
    Status.INFEASIBLE: "the problem appears infeasible",
    Status.QP_FAILED: "a QP subproblem could not be solved",
    Status.CALLBACK: "stopped by the callback (it returned True)",
    Status.CALLBACK_STOP_ITERATION: "stopped by the callback (it raised StopIteration)",
    Status.STALLED: "the step vanished at a point that is not stationary (no progress possible, no optimum)",
}

MESSAGES = {
    Status.SUCCESS: "Optimization terminated successfully (KKT conditions satisfied)",
    Status.MAXITER: "Iteration limit reached",
    Status.MAXFEV: "Function evaluation limit reached",
    Status.NO_STEP: "Line search failed to reduce the merit function",
    Status.INFEASIBLE: "Problem appears infeasible: the elastic QP cannot reduce the constraint violation",
    Status.QP_FAILED: "QP subproblem could not be solved",
    Status.CALLBACK: "Stopped by the callback",
    Status.CALLBACK_STOP_ITERATION: "Stopped by the callback (StopIteration)",
    Status.STALLED: "The step vanished while the KKT conditions fail (stationarity above 100 tol)",
}
#: where the trust-region SCPs say it in their own terms
SCP_MESSAGES = {
    **MESSAGES,
    Status.SUCCESS: "SCP converged",
    Status.NO_STEP: "Trust region collapsed",
    Status.QP_FAILED: "Convex subproblem failed",
}
