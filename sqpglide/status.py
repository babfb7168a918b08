"""Termination statuses shared by every NLP solver of the package: the SQP
(:func:`sqpglide.minimize`) and both SCPs of the collocation comparator
(:func:`sqpglide.collocation.scp_sparse.scp_sparse`, :func:`sqpglide.collocation.scp.scp`).
Each solver's ``message`` says it in its own words; the code means the same everywhere."""

MEANINGS = {
    0: "converged: a KKT point within the tolerances",
    1: "iteration limit reached",
    2: "function evaluation limit reached",
    3: "no acceptable step: the line search failed (SQP) or the trust region collapsed (SCP)",
    4: "the problem appears infeasible",
    5: "a QP subproblem could not be solved",
    6: "stopped by the callback (it returned True)",
    7: "stopped by the callback (it raised StopIteration)",
    8: "the step vanished at a point that is not stationary (no progress possible, no optimum)",
}
