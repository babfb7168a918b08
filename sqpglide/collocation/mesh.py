"""hp mesh refinement for LG collocation, in the spirit of Patterson & Rao (2014).

Error estimate per interval: the relative defect of the collocated solution between the
collocation points.  The state is the Lagrange polynomial through the start point and the LG
points (Eq. 7), the control the polynomial through the LG points (Eq. 8); on ``n_check`` points
in each interval

    e_k = max |dX/dt - f(X, U, t)| * dt_k / (1 + max |X|)          (per state, scaled)

which is zero at the LG points by construction and sees what the polynomials do between them
(the aliasing the thesis problem is prone to).  Refinement: an interval with e_k > tol gets
degree N + ceil(log(e_k/tol)/log(N)) when that stays within ``p_max`` (p-refinement, for smooth
solutions), otherwise it is split into max(2, ceil((N + increase)/p_min)) equal intervals of
degree ``p_min`` (h-refinement, the subinterval count of Patterson & Rao), at most ``max_split``;
an interval more than N^2 below tol loses degrees by the same error model (the mesh size
reduction of Liu, Hager & Rao, :func:`degree_reduction`).

Switches (the nonsmoothness detection of Liu, Hager & Rao 2015, from the control): a control
that changes by more than ``switch_jump`` (:class:`.options.CollocationOptions`) of its box
between two consecutive LG points switches between them. A polynomial cannot follow the jump,
and refining the interval where it happens only shrinks the error linearly with its length;
instead a mesh point is put at the switch (:func:`switches`, :func:`place_switches`): its time
is estimated from the collocated control over the interval(s) around the jump (the levels on
either side and the control's integral by the LG weights, which is what the collocation's
quadrature sees), and the nearest mesh point is moved there, or the interval split there when no
mesh point is near. The estimate sharpens as the mesh point approaches the switch; a switch
counts as resolved once the move is below ``SWITCH_TOL`` of t_f. While a switch moves, the other
intervals are refined by their errors in the same step (:func:`refined_around_switches`).
:func:`solve_hp` stops when every interval's error is within ``tol`` and every switch is
resolved, and says why it stopped (:data:`HP_REASONS`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .legendre_gauss import lagrange_diff_matrix, lagrange_interp_matrix
from .scp_core import documented, internal
from .transcription import LGTranscription, interior_fractions


def interval_errors(tr: LGTranscription, z, n_check: int = 25) -> np.ndarray:
    """Relative defect of the collocated state between the collocation points, per interval."""
    ocp = tr.ocp
    errs = []
    tau_c = np.linspace(-1, 1, n_check + 2)[1:-1]
    matrices = {}                                 # per degree: they depend on nothing else
    for (x0, X, U, t, dt), c, k in zip(tr.unpack(z), tr.colloc, range(len(tr.colloc))):
        S = np.vstack([x0, X])
        N = c["tau"].size
        if N not in matrices:
            matrices[N] = (lagrange_interp_matrix(c["support"], tau_c),
                           lagrange_diff_matrix(c["support"], tau_c),
                           lagrange_interp_matrix(c["tau"], tau_c) if N > 1 else np.ones((n_check, 1)))
        Lx, Dx, Lu = matrices[N]
        Xc, Uc = Lx @ S, Lu @ U
        tc = tr.s[k] * tr.t_f(z) + (tau_c + 1) * dt / 2
        dX = (Dx @ S) * 2 / dt
        res = np.abs(dX - ocp.dynamics(Xc, Uc, tc)) * dt / ocp.x_scale
        scale = 1.0 + np.max(np.abs(S / ocp.x_scale), axis=0)
        errs.append(float(np.max(res / scale)))
    return np.array(errs)


def refine(mesh, degrees, errors, tol: float, p_min: int = 3, p_max: int = 12, max_split: int = 8,
           reduce: bool = True, protected=None):
    """New (mesh fractions, degrees) from the per-interval errors.

    An interval over ``tol`` gets a higher degree or is split (module docstring).  With
    ``reduce``, one whose error is below tol / N^2 loses degrees (Liu, Hager & Rao's mesh size
    reduction, by the same model of the error as the increase: a factor N per degree):
    floor(log(tol / e) / log(N)) - 1 of them, keeping a factor N of margin, down to ``p_min``;
    never an interval marked in ``protected`` (one raised or split before: the hysteresis that
    keeps a reduction from undoing an increase, :func:`solve_hp`)."""
    mesh = np.asarray(mesh, dtype=float)
    keep = np.zeros(len(degrees), dtype=bool) if protected is None else np.asarray(protected, dtype=bool)
    new_mesh, new_deg = [mesh[0]], []
    for k, (N, e) in enumerate(zip(degrees, errors)):
        a, b = mesh[k], mesh[k + 1]
        if e <= tol:
            new_mesh.append(b)
            cut = degree_reduction(N, e, tol) if reduce and not keep[k] else 0
            new_deg.append(int(max(min(N, p_min), N - cut)))
            continue
        inc = max(1, math.ceil(math.log(e / tol) / math.log(max(N, 2))))
        if N + inc <= p_max:
            new_mesh.append(b)
            new_deg.append(int(N + inc))
        else:
            split = int(min(max(2, math.ceil((N + inc) / p_min)), max_split))
            for j in range(1, split + 1):
                new_mesh.append(a + (b - a) * j / split)
                new_deg.append(int(p_min))
    return np.array(new_mesh), new_deg


def inherited(old_mesh, flags, new_mesh) -> np.ndarray:
    """Per interval of ``new_mesh``: the flag of the interval of ``old_mesh`` holding its
    midpoint (an interval split, raised or moved keeps its parent's mark)."""
    old_mesh, new_mesh = np.asarray(old_mesh, dtype=float), np.asarray(new_mesh, dtype=float)
    mid = 0.5 * (new_mesh[:-1] + new_mesh[1:])
    k = np.clip(np.searchsorted(old_mesh, mid, side="right") - 1, 0, len(flags) - 1)
    return np.asarray(flags, dtype=bool)[k]


def degree_reduction(N: int, e: float, tol: float) -> int:
    """Degrees an interval of degree N with error e <= tol can lose: the error model of the
    increase (a factor N per degree) with a factor N of margin; 0 above tol / N^2."""
    if e <= 0.0:
        return N
    return max(0, math.floor(math.log(tol / e) / math.log(max(N, 2))) - 1)


#: a switch is resolved when the mesh point at it moves by less than this share of t_f
SWITCH_TOL = 1e-7
#: why :func:`solve_hp` stopped
HP_REASONS = {"tolerance": "every interval's error estimate within tol and every switch on a mesh point",
              "settled": "the mesh and the objective stopped changing above the tolerance (the same "
                         "intervals and degrees twice, the objective within the NLP tolerance)",
              "refinements": "the refinement limit", "points": "the LG point limit",
              "not finite": "the NLP's answer or its error estimate is not finite (NaN or inf)"}
#: the objective change (relative) below which two meshes count as having the same objective
SETTLED_OBJECTIVE = 1e-8


def switches(tr: LGTranscription, z, jump: float) -> list:
    """The switches of the collocated control: for each control component and each pair of
    consecutive LG points whose values differ by more than ``jump`` of the component's box, the
    estimated switch time as a fraction of t_f.

    The estimate uses the interval(s) holding the two points (span [a, b] of length L): with
    the levels u_a (first point of the span) and u_b (last), the single switch time s that gives
    the span's control integral I (LG quadrature) is a + (I - u_b L) / (u_a - u_b).  Jumps of
    one component between the same two points count once.  Returns sorted fractions."""
    ocp = tr.ocp
    pts = tr.points(z)
    U, w, dt = pts["U"], pts["w"], pts["dt"]
    lay = tr.layout
    k_of = np.asarray(lay.interval)
    width = np.asarray(ocp.u_upper, dtype=float) - np.asarray(ocp.u_lower, dtype=float)
    tf = tr.t_f(z)
    out = []
    for c in range(ocp.n_u):
        if not np.isfinite(width[c]) or width[c] <= 0:
            continue
        for j in np.flatnonzero(np.abs(np.diff(U[:, c])) > jump * width[c]):
            span = np.flatnonzero((k_of >= k_of[j]) & (k_of <= k_of[j + 1]))
            a, b = tf * tr.s[k_of[j]], tf * tr.s[k_of[j + 1] + 1]
            ua, ub = U[span[0], c], U[span[-1], c]
            if abs(ua - ub) <= jump * width[c]:
                continue
            integral = float(np.sum(0.5 * w[span] * dt[span] * U[span, c]))
            s_switch = a + (integral - ub * (b - a)) / (ua - ub)
            out.append(float(np.clip(s_switch, a, b) / tf))
    return sorted(set(out))


def with_points(mesh, degrees, fractions):
    """(mesh, degrees) with a mesh point at each fraction: an interval holding one is split
    there, both parts keeping its degree (the interior times' points, ``OCP.interior_times``)."""
    mesh, degrees = np.asarray(mesh, dtype=float), list(degrees)
    for f in fractions:
        k = int(np.searchsorted(mesh, f, side="right") - 1)
        if np.isclose(mesh[k], f, rtol=0.0, atol=1e-12) or np.isclose(mesh[k + 1], f, rtol=0.0, atol=1e-12):
            continue
        mesh = np.insert(mesh, k + 1, f)
        degrees[k:k + 1] = [degrees[k], degrees[k]]
    return mesh, degrees


def place_switches(mesh, degrees, fractions, p_min: int = 3, fixed=()):
    """A mesh with a point at each switch fraction: the nearest interior mesh point moves there
    when it lies within a quarter of the interval holding the switch (unless it is one of the
    ``fixed`` fractions, the interior times), otherwise that interval is split there (both parts
    keep its degree, at least ``p_min``).  Returns (mesh, degrees, the largest move or split
    distance as a fraction of t_f)."""
    mesh = np.asarray(mesh, dtype=float).copy()
    degrees = list(degrees)
    moved = 0.0
    for f in fractions:
        k = int(np.clip(np.searchsorted(mesh, f, side="right") - 1, 0, len(degrees) - 1))
        length = mesh[k + 1] - mesh[k]
        near = k if f - mesh[k] <= mesh[k + 1] - f else k + 1
        pinned = np.any(np.isclose(mesh[near], np.asarray(fixed, dtype=float), rtol=0.0, atol=1e-12))
        if 0 < near < mesh.size - 1 and abs(mesh[near] - f) <= 0.25 * length and not pinned:
            lo, hi = mesh[near - 1], mesh[near + 1]
            if lo < f < hi:
                moved = max(moved, abs(mesh[near] - f))
                mesh[near] = f
            continue
        if mesh[k] < f < mesh[k + 1]:
            moved = max(moved, min(f - mesh[k], mesh[k + 1] - f))
            N = max(int(degrees[k]), p_min)
            mesh = np.insert(mesh, k + 1, f)
            degrees[k:k + 1] = [N, N]
    return mesh, degrees, moved


def evaluate_polynomials(tr: LGTranscription, z, t) -> tuple[np.ndarray, np.ndarray]:
    """State and control of a collocated solution at times t: each interval's Lagrange
    polynomials (Eqs. 7-8), the control clipped to its box; held constant beyond t_f."""
    ocp = tr.ocp
    t = np.atleast_1d(np.asarray(t, dtype=float))
    tf = tr.t_f(z)
    parts = tr.unpack(z)
    tt = np.clip(t, 0.0, tf)
    k_of = tr.interval_of(tt, z)
    X = np.empty((t.size, ocp.n_x))
    U = np.empty((t.size, ocp.n_u))
    order = np.argsort(k_of, kind="stable")              # the times grouped by interval
    ks, starts = np.unique(k_of[order], return_index=True)
    for k, sel in zip(ks, np.split(order, starts[1:])):
        x0, Xk, Uk, _, dt = parts[k]
        c = tr.colloc[k]
        tau = 2 * (tt[sel] - tr.s[k] * tf) / dt - 1
        X[sel] = lagrange_interp_matrix(c["support"], tau) @ np.vstack([x0, Xk])
        U[sel] = lagrange_interp_matrix(c["tau"], tau) @ Uk if c["tau"].size > 1 else Uk[0]
    return X, np.clip(U, ocp.u_lower, ocp.u_upper)


def transfer(old: LGTranscription, z_old, new: LGTranscription, how: str = "polynomials",
             dt: float | None = None) -> np.ndarray:
    """Initial guess on a new mesh from a solution on an old one.

    ``how="polynomials"``: the old state and control polynomials evaluated at the new points.
    ``how="simulate"``: the old control polynomials, the states re-integrated from x0 (RK4,
    step ``dt``, default t_f/4000), so that the guess satisfies the dynamics on the new mesh
    up to integration error even when the old mesh was too coarse (aliased) for its states.
    """
    ocp = old.ocp
    z = np.zeros(new.n_var)
    if new.free_time:
        z[new.i_tf] = z_old[old.i_tf]
    tf = old.t_f(z_old)
    x0 = old.initial_state(z_old)
    z[new.layout.x0_cols] = z_old[old.layout.x0_cols]
    if how == "simulate":
        n = int(np.ceil(tf / (dt or tf / 4000)))
        h = tf / n
        th = 0.5 * h * np.arange(2 * n + 1)
        u = evaluate_polynomials(old, z_old, th)[1]
        Xsim = ocp.integrate(x0[None], np.zeros(1), np.array([h]), np.array([n]), u[None])[0]
        tg = h * np.arange(n + 1)

        def states(ts):
            return np.stack([np.interp(ts, tg, Xsim[:, i]) for i in range(ocp.n_x)], axis=1)
    elif how == "polynomials":
        def states(ts):
            return evaluate_polynomials(old, z_old, ts)[0]
    else:
        raise ValueError(f"how: 'polynomials' or 'simulate', got {how!r}")
    lay = new.layout
    ts = new.points(z)["t"]                  # z holds t_f already: the point times
    z[lay.xcol] = states(ts) / ocp.x_scale
    z[lay.ucol] = evaluate_polynomials(old, z_old, ts)[1] / ocp.u_scale
    if lay.n_intervals > 1:
        z[lay.start_cols[1:]] = states(tf * new.s[1:-1]) / ocp.x_scale
    return z


def history_row(refinement: int, tr: LGTranscription, res, errs, **extra) -> dict:
    """One row of a mesh history: mesh size, error estimate and the solve's outcome; ``objective``
    in the problem's units, ``objective_scaled`` the NLP's own (divided by ``objective_scale``)."""
    with np.errstate(all="ignore"):
        objective = tr.objective_value(res.x)
    return {"refinement": refinement, "intervals": len(tr.degrees), "points": int(sum(tr.degrees)),
            "variables": int(tr.n_var), "max_error": float(np.max(errs)), "objective": objective,
            "objective_scaled": float(res.fun),
            "success": bool(res.success), "iterations": int(getattr(res, "nit", 0)),
            "wall_time_s": float(getattr(res, "wall_time", np.nan)),
            "solver": str(getattr(res, "solver", "user")), **extra}


def mesh_solver(solve, options, callback):
    """``solve(tr, z, warm)``: the NLP solver of every mesh.  A user's ``solve(tr, z)`` (which
    gets the warm start only if it takes a ``warm`` keyword); else ``options.nlp``:
    ``"scp_sparse"``, the sparse SCP with ``options.scp`` (with ``warm``, see :func:`warm_start`),
    or ``"ipm"``, the interior-point method (:func:`.ipm.ipm`) with ``options.ipm`` and the SCP as
    its fallback (:func:`ipm_then_scp`).  The result's ``solver`` says which one gave it."""
    if solve is not None:
        import inspect
        try:
            takes_warm = "warm" in inspect.signature(solve).parameters
        except (TypeError, ValueError):
            takes_warm = False
        if takes_warm:
            return solve
        return lambda tr, z, warm=None: solve(tr, z)
    from .scp_sparse import scp_sparse

    def scp(tr, z, warm=None):
        res = scp_sparse(tr, z, options.scp, callback=callback, warm=warm)
        res.solver = "scp_sparse"
        return res
    if options.nlp == "scp_sparse":
        return scp
    return lambda tr, z, warm=None: ipm_then_scp(tr, z, warm, scp, options.ipm, callback)


def ipm_then_scp(tr, z, warm, scp, ipm_options=None, callback=None):
    """The interior-point method from z (warm from the previous mesh's multipliers when
    ``warm`` has them, cold if that fails), and the SCP ``scp(tr, z, warm)`` when neither
    converges (the restoration phase included).  The result says ``solver`` ("ipm" or
    "scp_sparse") and, after a fallback, ``fallback_from`` (the interior point's message); its
    ``nit`` counts the iterations of every attempt."""
    from .ipm import ipm
    tries = [warm, None] if warm and warm.get("multipliers") is not None else [None]
    spent = 0
    for start in tries:
        res = ipm(tr, z, ipm_options, callback=callback, warm=start)
        spent += res.nit
        if res.success:
            res.nit, res.solver = spent, "ipm"
            return res
    out = scp(tr, z, warm)
    out.fallback_from = res.message
    out.nit += spent
    return out


@dataclass
class HPRefinement:
    """Where :func:`solve_hp` ended: the final transcription and its NLP result, the mesh, its
    degrees and per-interval errors, one history row per solved mesh, and why it stopped
    (``reason``, a key of :data:`HP_REASONS`; ``converged`` when "tolerance")."""
    transcription: object
    result: object
    mesh: np.ndarray
    degrees: list
    errors: np.ndarray
    history: list
    reason: str

    @property
    def converged(self) -> bool:
        return self.reason == "tolerance"


def solve_hp(ocp, options=None, *, mesh=None, z0=None, t_guess: float | None = None, solve=None,
             progress=None, callback=None) -> HPRefinement:
    """The hp refinement of :func:`.solve.solve_collocation` alone (no dense check): solve,
    estimate, refine until every interval error <= ``options.tol`` or a size limit.

    ``options``: :class:`.options.CollocationOptions` (or a dict of them; the mesh, its degrees,
    the tolerance and limits, the NLP solver, the transfer and the warm starts), ``mesh``
    fractions of t_f (default: ``options.n_intervals`` equal intervals); ``solve(transcription,
    z0) -> OptimizeResult`` replaces ``options.nlp`` (:func:`mesh_solver`), e.g.
    ``lambda tr, z: minimize(**tr.nlp(), x0=z)`` for our dense SQP.  ``progress`` is called with
    each history row, ``callback`` with each NLP iteration record.
    """
    from .options import CollocationOptions
    opts = CollocationOptions.of(options)
    solve = mesh_solver(solve, opts, callback)
    mesh = np.linspace(0.0, 1.0, opts.n_intervals + 1) if mesh is None else np.asarray(mesh, dtype=float)
    degrees = list(np.broadcast_to(np.asarray(opts.degrees, dtype=int), (mesh.size - 1,)))
    tol, max_points = opts.tol, opts.max_points
    tr = LGTranscription(ocp, mesh, degrees, t_guess=t_guess)
    z = tr.initial_guess() if z0 is None else z0
    history, warm = [], None
    protected = np.zeros(len(degrees), dtype=bool)      # raised or split once: never reduced
    previous = None                                     # (mesh, degrees) of the last solve
    for it in range(opts.max_refinements + 1):
        res = solve(tr, z, warm)
        errs = interval_errors(tr, res.x)
        new_mesh, new_deg, moved = place_switches(mesh, degrees, switches(tr, res.x, opts.switch_jump),
                                                 fixed=interior_fractions(ocp))
        resolved = moved <= SWITCH_TOL
        history.append(history_row(it, tr, res, errs, switch_move=float(moved)))
        if progress is not None:
            progress(history[-1])
        reason = stop_reason(history, errs, res.x, resolved, previous == (list(mesh), list(degrees)),
                             tol, sum(degrees) >= max_points, it == opts.max_refinements)
        if reason is not None:
            break
        previous = (list(mesh), list(degrees))
        grown = protected | (errs > tol)
        new_mesh, new_deg = (refine(mesh, degrees, errs, tol, protected=protected) if resolved
                             else refined_around_switches(degrees, new_mesh, new_deg, errs, tol, protected))
        protected = inherited(mesh, grown, new_mesh)
        new_tr = LGTranscription(ocp, new_mesh, new_deg, t_guess=t_guess)
        z = transfer(tr, res.x, new_tr, opts.transfer)
        warm = warm_start(tr, res, new_tr, z) if opts.warm_starts else None
        tr, mesh, degrees = new_tr, new_mesh, new_deg
    return HPRefinement(tr, res, mesh, degrees, errs, history, reason)


def stop_reason(history: list, errs, x, resolved: bool, same_mesh: bool, tol: float, full: bool,
                last: bool) -> str | None:
    """Why the hp refinement stops after this mesh (a key of :data:`HP_REASONS`), or None:
    a non-finite answer; every error within ``tol`` with every switch resolved; the same
    intervals and degrees as the mesh before with the objective unchanged (SETTLED_OBJECTIVE,
    relative) above the tolerance; the point limit (``full``); the refinement limit (``last``)."""
    if not (np.all(np.isfinite(errs)) and np.all(np.isfinite(x))):
        return "not finite"           # NaN or inf in the NLP's answer: nothing to refine
    if errs.max() <= tol and resolved:
        return "tolerance"
    if same_mesh and len(history) >= 2:
        f0, f1 = history[-2]["objective"], history[-1]["objective"]
        if abs(f1 - f0) <= SETTLED_OBJECTIVE * max(1.0, abs(f1)):
            return "settled"
    if full:
        return "points"
    return "refinements" if last else None


def refined_around_switches(degrees, moved_mesh, moved_degrees, errs, tol: float, protected=None):
    """A mesh whose switch points moved (``moved_mesh``, :func:`place_switches`) with every
    interval also refined by its error as :func:`refine` would (raised, split or reduced); when
    a switch split an interval (the errors no longer match the intervals) the moved mesh as it
    is.  Refining while a switch settles saves the meshes that would otherwise only move it:
    on Goddard's rocket, with the switches placed first and the rest refined after, the error
    estimate was still 3e-5 after the default ten refinements."""
    if len(moved_degrees) != len(degrees):
        return moved_mesh, moved_degrees
    return refine(moved_mesh, moved_degrees, errs, tol, protected=protected)


def same_points(old: LGTranscription, new: LGTranscription) -> bool:
    """Whether two transcriptions have the same mesh and LG points (they may differ in checks)."""
    return (old.s.size == new.s.size and bool(np.all(old.s == new.s))
            and list(old.degrees) == list(new.degrees))


def transfer_multipliers(old: LGTranscription, z_old, mult: dict, new: LGTranscription, z_new) -> dict:
    """Multipliers for the NLP of ``new`` from those of a solution of ``old`` (``{"eq", "ineq"}``,
    both in :func:`sqpglide.minimize`'s sign convention).

    Same points (a check-point round): the rows are copied through the layouts; new check rows
    start at zero.  Another mesh: through the continuous multipliers the LG ones approximate
    (Garg et al. 2010): the costate lambda(t_i) = mu_i / w_i of the points' weights on f
    (:func:`.derivatives.point_weights`) and at the interval ends the continuity multipliers,
    interpolated in time; the defect multipliers are then w_i x_s (lambda(t_end) - lambda(t_i))
    per interval; the path multipliers through their density eta_i / (w_i dt_i / 2).
    """
    from .derivatives import boundary_weight, point_weights, sparse_jacobian
    nu, lam = internal(mult)
    lo, ln = old.layout, new.layout
    if same_points(old, new):
        lam_new = np.zeros(ln.m_ineq)
        lam_new[ln.path_rows] = lam[lo.path_rows]
        if lo.stop_rows is not None:
            lam_new[ln.stop_rows] = lam[lo.stop_rows]
        lam_new[ln.boundary_ineq_rows] = lam[lo.boundary_ineq_rows]
        lam_new[ln.interior_ineq_rows] = lam[lo.interior_ineq_rows]
        for k in np.unique(lo.check_interval):
            rows_new = ln.interval_check_rows(k)
            if rows_new.size:
                lam_new[rows_new] = lam[lo.interval_check_rows(k)]
        return documented(nu, lam_new)
    ocp = old.ocp
    xs = ocp.x_scale
    _, _, _, info = sparse_jacobian(old, z_old)
    mu, eta = point_weights(old, nu, lam, info["gphi"], info["gstop"], info.get("gboundary"))
    po = old.points(z_old)
    t_o, dt_o, w_o = po["t"], po["dt"], po["w"]
    tf_o = old.t_f(z_old)
    wt = np.asarray(info["gphi"], dtype=float)
    if ocp.stop is not None:
        wt = wt + nu[lo.stop_row] * np.asarray(info["gstop"])
    wt = wt + boundary_weight(old, nu, lam, info.get("gboundary"))
    # costate samples: at the points and at the interval ends (the last: the terminal weight)
    t_s = np.r_[t_o, tf_o * old.s[1:]]
    C_s = np.vstack([mu / w_o[:, None], -nu[lo.continuity_rows] / xs, wt[None]])
    order = np.argsort(t_s, kind="stable")
    t_s, C_s = t_s[order], C_s[order]
    pn = new.points(z_new)
    t_n, dt_n, w_n = pn["t"], pn["dt"], pn["w"]
    tf_n = new.t_f(z_new)
    interp = lambda tq, V: np.stack([np.interp(tq, t_s, V[:, i]) for i in range(V.shape[1])], axis=1)
    C_n = interp(t_n, C_s)
    C_end = np.vstack([interp(tf_n * new.s[1:-1], C_s), wt[None]])        # (K_new, nx)
    nu_new = np.zeros(ln.m_eq)
    nu_new[ln.defect_rows] = w_n[:, None] * xs * (C_end[ln.interval] - C_n)
    if ln.n_intervals > 1:
        nu_new[ln.continuity_rows] = -xs * C_end[:-1]
    if ocp.stop is not None:
        nu_new[ln.stop_row] = nu[lo.stop_row]
    nu_new[ln.boundary_eq_rows] = nu[lo.boundary_eq_rows]
    nu_new[ln.interior_eq_rows] = nu[lo.interior_eq_rows]
    lam_new = np.zeros(ln.m_ineq)
    lam_new[ln.boundary_ineq_rows] = lam[lo.boundary_ineq_rows]
    lam_new[ln.interior_ineq_rows] = lam[lo.interior_ineq_rows]
    if ocp.path:
        dens = eta / (0.5 * w_o * dt_o)[:, None]
        dens_n = np.stack([np.interp(t_n, t_o, dens[:, q]) for q in range(dens.shape[1])], axis=1)
        eta_n = dens_n * (0.5 * w_n * dt_n)[:, None]
        scale = np.array([pc.scale for pc in ocp.path])
        for r, (q, sign) in enumerate(zip(ln.path_q, ln.path_sign)):
            lam_new[ln.path_rows[:, r]] = np.maximum(-sign * eta_n[:, q], 0.0) * scale[q]
    return documented(nu_new, lam_new)


def hessian_start(old: LGTranscription, res, new: LGTranscription, z_new) -> dict:
    """The first Hessian for the SCP on ``new`` from the solve ``res`` on ``old``: its
    multipliers transferred (:func:`transfer_multipliers`), with the penalty and the trust
    radius left to start afresh (unlike :func:`warm_start`); empty when ``res`` has none."""
    mult = getattr(res, "multipliers", None)
    return {} if mult is None else {"multipliers": transfer_multipliers(old, res.x, mult, new, z_new)}


def warm_start(old: LGTranscription, res, new: LGTranscription, z_new) -> dict:
    """A start for the SCP on ``new`` from the solve ``res`` on ``old``: its penalty and the
    transferred multipliers (:func:`hessian_start`); see :func:`.scp_sparse.scp_sparse`."""
    out = hessian_start(old, res, new, z_new)
    if getattr(res, "rho", None) is not None:
        out["rho"] = float(res.rho)
    return out
