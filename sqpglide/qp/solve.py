"""One entry point for every QP backend: :func:`solve_qp`, with our own answer check."""
from __future__ import annotations

import contextlib
import io
import os
from dataclasses import replace
import sys
import time
import warnings

import numpy as np
import qpsolvers
import scipy.sparse as sp

from .aligned import aligned, aligned_problem
from .backends import FALLBACKS, spec
from .cvxpy_backend import is_cvxpy, solve_cvxpy
from .ldl import polished, worth_polishing
from .problem import CHECK_TOL, QPProblem, QPSolution, check
from .proxqp_backend import solve_proxqp

#: wall time (s) the attempts on one QP may take together: once spent, the attempts not yet made
#: are skipped (each recorded with the reason) and the QP counts as failed.  Every backend's
#: iterations are capped (:mod:`.backends`), so this is a safety net that a run on a working
#: backend never reaches; a run that reaches it has a record that depends on the machine's speed
#: (its history says so).
QP_BUDGET = 120.0

#: backends called through an adapter of ours instead of ``qpsolvers.solve_problem`` (same
#: Problem in, same Solution out): ProxQP, whose inner loop qpsolvers cannot cap
ADAPTERS = {"proxqp": solve_proxqp}


def _solve_problem(qp: qpsolvers.Problem, backend: str, initvals, settings: dict):
    adapter = ADAPTERS.get(backend)
    if adapter is not None:
        return adapter(qp, initvals, **settings)
    return qpsolvers.solve_problem(qp, solver=backend, initvals=initvals, **settings)


@contextlib.contextmanager
def _silenced_stdout():
    """Silence what backends print: through Python's ``sys.stdout`` and ``sys.stderr`` (OSQP's
    polishing notes, in a notebook or under ``redirect_stdout`` as in a terminal) and at the C
    level on file descriptor 1 (HiGHS' banner)."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        with _silenced_fd1():
            yield


@contextlib.contextmanager
def _silenced_fd1():
    """File descriptor 1 pointed at /dev/null for the block (C-level prints)."""
    try:
        sys.__stdout__.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def attempt(problem: QPProblem, backend: str, settings: dict, initvals):
    """One solve of ``problem`` by ``backend`` with ``settings`` (no check, no retry): ``(solution or
    None, seconds, error text or None)``; a backend error is a failed attempt, not an exception."""
    if is_cvxpy(backend):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                sol = solve_cvxpy(problem, backend, settings)
            except Exception as exc:  # a solver error is a failed attempt, not a crash
                return None, time.perf_counter() - t0, str(exc)
        return sol, time.perf_counter() - t0, None
    s = spec(backend)
    P, G, A = problem.P, problem.G, problem.A
    if s["sparse"]:
        P = sp.csc_matrix(P)
        G = None if G is None else sp.csc_matrix(G)
        A = None if A is None else sp.csc_matrix(A)
    else:             # a dense-only backend gets a sparse problem dense
        P, G, A = (M.toarray() if sp.issparse(M) else M for M in (P, G, A))
    qp = aligned_problem(qpsolvers.Problem(P, problem.q, G, problem.h, A, problem.b, problem.lb, problem.ub))
    initvals = aligned(initvals)
    t0 = time.perf_counter()
    with warnings.catch_warnings(), _silenced_stdout():
        warnings.simplefilter("ignore")
        try:
            sol = _solve_problem(qp, backend, initvals if s["warm_start"] else None, settings)
        except Exception as exc:  # a backend error is a failed attempt, not a crash
            return None, time.perf_counter() - t0, str(exc)
    return sol, time.perf_counter() - t0, None


def _iterations(sol) -> int | None:
    info = (sol.extras or {}).get("info") if sol is not None else None
    for attr in ("iter", "iterations"):
        if info is not None and hasattr(info, attr):
            return int(getattr(info, attr))
    for key in ("iterations", "iter"):
        if sol is not None and key in (sol.extras or {}):
            try:
                return int(sol.extras[key])
            except (TypeError, ValueError):
                pass
    return None


def regularized(problem: QPProblem, share: float) -> QPProblem:
    """The problem with P + delta I, delta = ``share`` max(1, max |diag P|); its answers are still
    checked against the original problem."""
    P = problem.P
    diag = P.diagonal() if sp.issparse(P) else np.diag(P)
    delta = share * max(1.0, float(np.max(np.abs(diag), initial=0.0)))
    eye = sp.identity(problem.n, format="csc") if sp.issparse(P) else np.eye(problem.n)
    return replace(problem, P=P + delta * eye)


def polish_attempt(problem: QPProblem, sol, tol: float, attempts: list):
    """Polish a near miss (:func:`sqpglide.qp.ldl.polished`), recorded as an attempt "polished"
    of the same backend: (the answer to rank, whether it passed, its residuals)."""
    pol = polished(problem, sol, tol)
    attempts.append({"backend": attempts[-1]["backend"], "settings": "polished", "found": pol.found,
                     "ok": pol.ok, "time": pol.time,
                     "error": None if pol.ok else "polishing failed its check", "residuals": pol.residuals})
    if pol.ok:
        return pol, True, pol.residuals
    return sol, False, attempts[-2]["residuals"]


def solve_qp(problem: QPProblem, backend: str = "osqp", *, initvals=None, settings: dict | None = None,
             tol: float = CHECK_TOL, fallback: bool = True, budget: float = QP_BUDGET) -> QPSolution:
    """Solve ``problem`` with ``backend`` through qpsolvers and check the answer.

    An answer of the first attempt that misses the check by at most NEAR_MISS times ``tol``, or
    any answer of a QP with equality rows only (no inequality row, no finite bound), is
    polished instead (:func:`sqpglide.qp.ldl.polished`: the KKT system on the rows it holds,
    checked on the whole QP); a polished answer that passes ends the attempts.  On a failed
    check otherwise: retry the same backend with its retry settings (for OSQP:
    unpolished, tighter) or on the regularized problem (quadprog, see
    :func:`regularized`), then the fallback backends.  Every attempt is
    recorded in ``solution.attempts``.  The returned solution has ``ok=False``
    only when every attempt failed; it then carries the best answer found.  Once the attempts
    have taken ``budget`` seconds together, the rest are skipped (recorded with ``error``
    "budget ...").
    """
    s = spec(backend)
    plan = [(backend, "tight", {**s["settings"], **(settings or {})})]
    if "retry" in s:
        plan.append((backend, "retry", {**s["settings"], **s["retry"]}))
    if "regularize" in s:
        plan.append((backend, "regularized", {**s["settings"], **(settings or {})}))
    if fallback:
        plan += [(fb, "fallback", spec(fb)["settings"]) for fb in FALLBACKS
                 if fb != backend and fb in qpsolvers.available_solvers]
    attempts, total, best = [], 0.0, None
    for name, label, sett in plan:
        if total >= budget:
            attempts.append({"backend": name, "settings": label, "found": False, "ok": False, "time": 0.0,
                             "error": f"budget: the attempts on this QP took {total:.1f} s of {budget:g} s",
                             "residuals": {}})
            continue
        posed = regularized(problem, spec(name)["regularize"]) if label == "regularized" else problem
        sol, dt, err = attempt(posed, name, sett, initvals)
        total += dt
        found = bool(sol is not None and sol.found)
        ok, res = check(problem, sol, tol) if sol is not None else (False, {})
        attempts.append({"backend": name, "settings": label, "found": found, "ok": ok,
                         "time": dt, "error": err, "residuals": res})
        if not ok and label == "tight" and sol is not None and sol.x is not None and worth_polishing(
                problem, res, tol):
            # a near miss, or an equality-only QP: polished on the rows it holds (its KKT
            # system) instead of retried or handed on
            sol, ok, res = polish_attempt(problem, sol, tol, attempts)
            total += attempts[-1]["time"]
            found = found or ok
        if sol is not None and sol.x is not None and res:
            # an attempt that passed its check ranks before every one that did not
            score = (not ok, max(res["primal_scaled"], res["dual_scaled"]))
            if best is None or score < best[0]:
                best = (score, name, sol, res, found, ok)
        if ok:
            break
    if best is None:
        n = problem.n
        return QPSolution(None, np.zeros(0), np.zeros(0), np.zeros(n), False, False, backend, {},
                          None, total, attempts)
    _, name, sol, res, found, ok = best
    me = 0 if problem.A is None else problem.A.shape[0]
    mi = 0 if problem.G is None else problem.G.shape[0]
    y = np.asarray(sol.y) if sol.y is not None and np.size(sol.y) == me else np.zeros(me)
    z = np.asarray(sol.z) if sol.z is not None and np.size(sol.z) == mi else np.zeros(mi)
    zb = (
        np.asarray(sol.z_box)
        if sol.z_box is not None and np.size(sol.z_box) == problem.n
        else np.zeros(problem.n)
    )
    return QPSolution(np.asarray(sol.x, dtype=float), y, z, zb, found, ok, name, res,
                      _iterations(sol), total, attempts)
