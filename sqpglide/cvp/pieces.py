"""The CVP NLP with PCHIP controls solved piece by piece, and certified.

PCHIP (Eq. 4.52) picks its slope formulas (4.53)-(4.57) by the signs of the secants of the
nodal values, so the NLP is smooth on each *piece* of the nodal-value space where those choices
are fixed (:class:`sqpglide.cvp.interpolation.PchipBranch`) and only piecewise smooth across them.
A smooth SQP stalls on such a boundary (two neighbouring nodal values nearly equal).

:func:`solve_on_pieces` is an active-set method over pieces.  After an exploration (the SQP on
PCHIP itself, for at most EXPLORE iterations, ended early once kinks hold its line search up)
it fixes the branch PCHIP takes at the point reached, solves the smooth NLP restricted to that
piece (its rows G z >= 0 added as linear inequalities, a secant held at zero as one equality;
the slope formulas extended smoothly beyond it), and at the solution looks at the piece rows
that are on the boundary.  None: the point is inside a piece, where the NLP is
smooth, and the SQP's KKT test is the certificate (``"kkt"``).  Otherwise the one-sided test of
:mod:`sqpglide.sqp.nonsmooth` across those rows with the true PCHIP decides: it holds
(``"nonsmooth"``: stationary on the kink), or the failing row with the steepest one-sided
descent is crossed (its branch flipped; one row at a time, as an active-set method drops one
constraint) and the SQP continues from the point on the neighbouring piece.  A piece is
entered at most once: when every failing row leads back to a visited piece the search stops,
without a certificate (event ``cycle``).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult

from ..errors import Status
from .interpolation import ROWS_PER_END
from ..sqp import minimize
from ..sqp.options import SQPOptions
from ..sqp.hessian import continuation
from ..sqp.nonsmooth import NS_TOL, certify_off_pieces, lagrangian

#: |a'z| below which a piece row counts as on the boundary (scaled variables, unit rows)
ON_BOUNDARY = 1e-8
#: iterations of the SQP on PCHIP itself before the pieces are fixed (it crosses pieces freely)
EXPLORE = 60
#: the exploration ends early once the line search took steps below EXPLORE_STALL_STEP on
#: EXPLORE_STALL_ITERATIONS consecutive iterations: the smooth SQP is held up by a kink
EXPLORE_STALL_STEP = 1e-3
EXPLORE_STALL_ITERATIONS = 3
#: the SQP statuses after which a stall next to a corner of pieces is resumed on the held piece
RESUMABLE = (Status.MAXITER, Status.NO_STEP, Status.STALLED)
#: pieces visited at most
MAX_PIECES = 12
#: after a stall, secant rows with |a'z| below this are held at zero (a corner of pieces)
STALL_GAP = 1e-4
#: a piece's SQP counts as stalled when f moved less than STALL_DECREASE (relative) in STALL_WINDOW
STALL_WINDOW = 15
STALL_DECREASE = 1e-11


def _secant_of(owner_row, n_sec: int, held: list[int]):
    """The secant a piece row belongs to (a sign row or a hold-at-zero row), else None."""
    r = owner_row
    if r < n_sec:
        return r
    ends = n_sec + 2 * ROWS_PER_END
    if r >= ends:
        return held[r - ends]
    return None


def piece_constraints(G, owner, branches) -> tuple[list, int, int]:
    """The piece {G z >= 0} as constraints of the SQP: (constraint dicts, equality rows,
    inequality rows).  A held secant (sigma_i = 0) has two opposite rows in G; it enters as one
    equality row (its sign row; the second is dropped), since the pair a'z >= 0, -a'z >= 0 is
    active with multipliers that are determined only in their difference, and an
    interior-point QP returns both large (3.9e5 each on chi = 400): through the penalty floor
    they set every weight of the merit."""
    ends = [len(b.sigma) + 2 * ROWS_PER_END for b in branches]
    held = [k for k, (c, r) in enumerate(owner) if r < len(branches[c].sigma) and branches[c].sigma[r] == 0]
    sign = [k for k, (c, r) in enumerate(owner) if k not in held and r < ends[c]]
    cons = []
    for kind, rows in (("ineq", sign), ("eq", held)):
        if rows:
            A = G[rows]
            cons.append({"type": kind, "fun": lambda x, A=A: A @ x, "jac": lambda x, A=A: A})
    return cons, len(held), len(sign)


def _hold(tr, z, c: int, secants) -> np.ndarray:
    """z with the nodal values of control c joined by the ``secants`` set to their mean."""
    z = z.copy()
    for run in _runs(sorted(secants)):
        idx = tr.layout.ucol[run[0]:run[-1] + 2, c]
        z[idx] = np.mean(z[idx])
    return z


def _runs(sorted_ids):
    runs = []
    for i in sorted_ids:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return runs


def solve_on_pieces(tr, z0, *, qp_solver: str, options: dict | None = None, callback=None,
                    ns_tol: float = NS_TOL, explore: int = EXPLORE, progress=None) -> OptimizeResult:
    """Solve the CVP NLP of ``tr`` (kind 'pchip') from z0 piece by piece (module docstring).

    Returns the last SQP result with ``certificate`` ("kkt", "nonsmooth" or None), ``success``
    true only with one, ``nonsmooth`` (the one-sided test, or None), ``pieces`` (how many were
    visited), ``piece_events`` and the concatenated ``history`` (rows carry ``piece`` and a
    ``kink_event`` text where a piece was left).  ``nit``/``nfev`` count over all pieces.
    """
    search = PieceSearch(tr, dict(options or {}), qp_solver, callback, ns_tol, progress)
    if search.explore(z0, explore):
        return search.result()
    try:
        for piece in range(MAX_PIECES):
            if not search.piece(piece):
                break
    finally:
        tr.set_branch(None)
    return search.result()


class PieceSearch:
    """The state of one solve on pieces: the NLP, the branches of the current piece, the
    pieces visited, the SQP results and their concatenated history."""

    def __init__(self, tr, opts: dict, qp_solver: str, callback, ns_tol: float, progress):
        self.tr, self.opts, self.qp_solver, self.callback = tr, opts, qp_solver, callback
        self.ns_tol, self.progress = ns_tol, progress
        given = SQPOptions.of(opts)
        self.maxiter = int(given.maxiter)
        self.nlp = tr.nlp(sparse=bool(given.sparse))
        self.history, self.events = [], []
        self.cert, self.nonsmooth, self.res = None, None, None
        self.nit = self.nfev = self.njev = 0

    def minimize(self, z, constraints, callback, options) -> OptimizeResult:
        """One SQP solve on the NLP with extra ``constraints``; its counts are added up."""
        nlp = self.nlp
        res = minimize(nlp["fun"], z, jac=nlp["jac"], bounds=nlp["bounds"], constraints=constraints,
                       qp_solver=self.qp_solver, callback=callback, options={**self.opts, **options})
        self.nit, self.nfev, self.njev = self.nit + res.nit, self.nfev + res.nfev, self.njev + res.njev
        self.res = res
        return res

    def continued(self, res) -> dict:
        """The options that continue the next solve from ``res``'s approximation
        (:func:`sqpglide.sqp.hessian.continuation`)."""
        return continuation(res.quasi_newton)

    def explore(self, z0, explore: int) -> bool:
        """The SQP on PCHIP itself, free to cross pieces, for at most ``explore`` iterations (none:
        the pieces start at z0); True when the user's callback stopped it."""
        if explore == 0:          # a warm start: the pieces from z0 itself
            self.z, self.start = np.asarray(z0, dtype=float), {}
            self.branches = self.tr.natural_branch(self.z)
            self.visited = {_signature(self.branches)}
            return False
        watch = _Watch(self.callback, _short_steps)
        res = self.minimize(z0, self.nlp["constraints"], watch, {"maxiter": min(explore, self.maxiter)})
        self.history += [{**row, "piece": -1, "kink_event": ""} for row in res.history]
        self.z, self.start = res.x, self.continued(res)
        self.branches = self.tr.natural_branch(self.z)
        self.visited = {_signature(self.branches)}
        return watch.user_stopped(res)

    def piece(self, piece: int) -> bool:
        """Solve on the current piece and decide what follows; True to go on to another piece."""
        tr, branches = self.tr, self.branches
        tr.set_branch(branches)
        G, owner = tr.piece_rows(branches)
        piece_cons, m_held, m_sign = piece_constraints(G, owner, branches)
        watch = _Watch(self.callback, _stalled)
        res = self.minimize(self.z, list(self.nlp["constraints"]) + piece_cons, watch,
                            {"maxiter": max(1, self.maxiter - self.nit), **self.start})
        self.history += [{**row, "piece": piece, "kink_event": ""} for row in res.history]
        if watch.user_stopped(res):
            return False
        if watch.fired:                 # the stall watch stopped it: say so, not "the callback"
            res.status, res.message = Status.STALLED, stall_message(piece)
        gap = np.abs(G @ res.x)
        secant = [_secant_of(r, len(branches[c].sigma), _held(branches[c])) for c, r in owner]
        if not res.success:
            return self.hold_corner(piece, res, gap, owner, secant, watch.fired)
        # one row per secant on the boundary (its sign row; a held secant's second row adds nothing)
        on = np.array([k for k in np.flatnonzero(gap <= ON_BOUNDARY)
                       if secant[k] is None or owner[k][1] == secant[k]], dtype=int)
        if on.size == 0:
            self.cert = "kkt"
            return False
        tr.set_branch(None)
        nlp = self.nlp
        L = lagrangian(nlp["fun"], nlp["constraints"],
                       res.multipliers["eq"][:res.multipliers["eq"].size - m_held],
                       res.multipliers["ineq"][:res.multipliers["ineq"].size - m_sign])
        self.nonsmooth = certify_off_pieces(L, res.x, res.jac, G[on], nlp["bounds"], self.ns_tol)
        self.nonsmooth["on_boundary"] = [owner[k] for k in on]
        if self.nonsmooth["holds"]:
            self.cert = "nonsmooth"
            return False
        return self.cross(piece, res, on, owner, secant)

    def hold_corner(self, piece, res, gap, owner, secant, stalled: bool) -> bool:
        """A stall next to a corner of pieces: hold the secants there at zero and go on."""
        branches = self.branches
        near = sorted({(owner[k][0], secant[k]) for k in np.flatnonzero(gap <= STALL_GAP)
                       if secant[k] is not None and branches[owner[k][0]].sigma[secant[k]] != 0})
        if not (stalled or res.status in RESUMABLE) or self.nit >= self.maxiter or not near:
            return False
        for c, i in near:
            branches[c] = branches[c].with_secant(i, 0)
        self.visited.add(_signature(branches))
        z = res.x
        for c in {c for c, _ in near}:
            z = _hold(self.tr, z, c, [i for cc, i in near if cc == c])
        self.z = z
        _event(self.events, self.history, self.nit, piece, "hold", near, self.progress)
        self.start = self.continued(res)
        return True

    def cross(self, piece, res, on, owner, secant) -> bool:
        """Cross one failing row, the steepest descent first (an active-set step), into a piece
        not visited before; when every such piece was visited, the search cycles: stop."""
        failing = sorted((r["worst"], k, r) for k, r in zip(on, self.nonsmooth["rows"]) if not r["passes"])
        tr, crossed = self.tr, []
        for _, k, r in failing:
            c, row = owner[k]
            i = secant[k]
            if i is None:
                cand = self.branches[c].flipped(row)
            else:
                a = np.zeros(tr.n_var)
                a[tr.layout.ucol[i + 1, c]], a[tr.layout.ucol[i, c]] = 1.0, -1.0
                cand = self.branches[c].with_secant(i, int(np.sign(a @ r["direction"])) or 1)
            trial = list(self.branches)
            trial[c] = cand
            if _signature(trial) not in self.visited:
                self.branches = trial
                crossed.append((c, row if i is None else i))
                break
        if not crossed:
            _event(self.events, self.history, self.nit, piece, "cycle", [owner[k] for _, k, _ in failing],
                   self.progress)
            return False
        self.visited.add(_signature(self.branches))
        _event(self.events, self.history, self.nit, piece, "cross", crossed, self.progress)
        self.z, self.start = res.x, self.continued(res)
        return True

    def result(self) -> OptimizeResult:
        return _pieces_result(self.res, self.cert, self.nonsmooth, self.events, self.history, self.nit,
                              self.nfev, self.njev, self.branches)


def _pieces_result(res, cert, nonsmooth, events, history, nit, nfev, njev, branches) -> OptimizeResult:
    out = OptimizeResult(dict(res))
    out.update(certificate=cert, success=cert is not None, nonsmooth=nonsmooth, pieces=len(events) + 1,
               piece_events=events, history=history, nit=nit, nfev=nfev, njev=njev,
               branches=[{"sigma": list(b.sigma), "ends": list(b.ends)} for b in branches])
    if cert is None and res.success:
        out.message = ("KKT conditions hold on the last piece, but the one-sided test across it fails "
                       "(a PCHIP kink the optimum may sit on; kind='linear' makes the NLP smooth in the "
                       "node values, more nodes move the kinks)")
    return out


class _Watch:
    """The SQP's callback during a solve on pieces: the user's callback first (its True or
    StopIteration stop as usual), then ``rule`` over the iterations seen so far, which stops
    the SQP with StopIteration when it holds; ``fired`` tells the two stops apart."""

    def __init__(self, callback, rule):
        self.callback, self.rule, self.seen, self.fired = callback, rule, [], False

    def __call__(self, intermediate_result):
        if self.callback is not None and self.callback(intermediate_result.x) is True:
            return True
        r = intermediate_result
        self.seen.append((float(r.fun), float(r.stationarity), float(r.step)))
        if self.rule(self.seen):
            self.fired = True
            raise StopIteration
        return False

    def user_stopped(self, res) -> bool:
        """The SQP result ``res`` was stopped by the user's callback (True or StopIteration)."""
        return res.status == Status.CALLBACK or (res.status == Status.CALLBACK_STOP_ITERATION
                                                 and not self.fired)


def stall_message(piece: int) -> str:
    """The message of a piece's SQP that the stall watch (:func:`_stalled`) stopped."""
    return (f"Stalled on PCHIP piece {piece}: the objective moved less than {STALL_DECREASE:g} (relative) "
            f"in {STALL_WINDOW} iterations while the stationarity did not halve")


def _stalled(seen) -> bool:
    """Over STALL_WINDOW iterations the objective moved less than STALL_DECREASE (relative)
    and the stationarity did not halve."""
    if len(seen) <= STALL_WINDOW:
        return False
    (f0, s0, _), (f1, _, _) = seen[-1 - STALL_WINDOW], seen[-1]
    best = min(s for _, s, _ in seen[-STALL_WINDOW:])
    return abs(f0 - f1) <= STALL_DECREASE * (1 + abs(f1)) and best > 0.5 * s0


def _short_steps(seen) -> bool:
    """The last EXPLORE_STALL_ITERATIONS line-search steps were all below EXPLORE_STALL_STEP."""
    last = seen[-EXPLORE_STALL_ITERATIONS:]
    return len(last) == EXPLORE_STALL_ITERATIONS and all(step < EXPLORE_STALL_STEP for _, _, step in last)


def _signature(branches) -> tuple:
    return tuple((tuple(b.sigma), tuple(b.ends)) for b in branches)


def _held(branch) -> list[int]:
    return [i for i, s in enumerate(branch.sigma) if s == 0]


def _event(events, history, nit, piece, kind, what, progress):
    events.append({"iteration": nit, "piece": piece, kind: what})
    history[-1]["kink_event"] = f"{kind} {what}"
    if progress is not None:
        progress(f"      piece {piece}: {kind} {what}")
