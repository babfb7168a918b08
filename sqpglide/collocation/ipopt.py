"""Independent solution of the same LG collocation NLP with IPOPT (through CasADi).

The NLP is rebuilt symbolically -- same variables (scaled, in the layout of
:class:`~.transcription.LGTranscription`), same constraints in the same order, same bounds --
from the OCP's CasADi twin (``OCP.symbolic``), and IPOPT solves it with exact first and second
derivatives.  Nothing is shared with our SCP but the problem statement, which is what makes
the two optima a cross-check of each other.  CasADi is an optional extra
(``pip install 'sqpglide[check]'``), used by tests and studies only.
"""
from __future__ import annotations

import time

import numpy as np
from scipy.optimize import OptimizeResult

from ..errors import Status
from .derivatives import sparse_jacobian
from .scp_core import internal
from .scp_sparse import kkt_residuals


def _bound_rows(ocp, sym, pts, margins) -> list:
    """Path-constraint rows at the points ``pts`` [(x, u, t), ...] in ``evaluate``'s order:
    per constraint all lower-bound rows, then all upper-bound rows, less the interval's margins."""
    rows = []
    for q, pc in enumerate(ocp.path):
        v = [sym["path"][q](*p) for p in pts]
        m = float(margins[q])
        if np.isfinite(pc.lower):
            rows += [(vi - pc.lower) / pc.scale - m for vi in v]
        if np.isfinite(pc.upper):
            rows += [(pc.upper - vi) / pc.scale - m for vi in v]
    return rows


def _boundary_rows(tr, sym, x0, xf, tf) -> tuple[list, list]:
    """The boundary rows as in :meth:`sqpglide.ocp.lowering.BoundaryRows.rows`, from the twin's
    ``boundary`` functions (one per BoundaryConstraint, on CasADi vectors)."""
    return _condition_rows(tr.bnd, sym, "boundary", "BoundaryConstraint", tr.ocp.name, (x0, xf, tf))


def _interior_rows(tr, sym, X) -> tuple[list, list]:
    """The interior-time constraints' rows, from the twin's ``interior`` functions (one per
    InteriorConstraint, on the (J, n_x) CasADi matrix of the states at the interior times)."""
    return _condition_rows(tr.inner, sym, "interior", "InteriorConstraint", tr.ocp.name, (X,))


def _condition_rows(b, sym, key: str, label: str, name: str, args: tuple) -> tuple[list, list]:
    """Equality and inequality rows of :class:`sqpglide.ocp.lowering.BoundaryRows` ``b`` from
    the twin's functions ``sym[key]`` at ``args``."""
    import casadi as ca
    if not b.constraints:
        return [], []
    if len(sym.get(key, ())) != len(b.constraints):
        raise ValueError(f"OCP.symbolic: the twin of '{name}' needs one '{key}' function per "
                         f"{label} ({len(b.constraints)})")
    v = ca.vertcat(*[fun(*args) for fun in sym[key]])
    eq = [(v[int(i)] - b.lower[i]) / b.scale[i] for i in b.eq]
    ineq = [(v[int(i)] - b.lower[i]) / b.scale[i] for i in b.lo] + \
        [(b.upper[i] - v[int(i)]) / b.scale[i] for i in b.hi]
    return eq, ineq


#: IPOPT's return statuses as the package's :class:`sqpglide.Status` (any other: NO_STEP)
IPOPT_STATUS = {"Solve_Succeeded": Status.SUCCESS, "Solved_To_Acceptable_Level": Status.SUCCESS,
                "Maximum_Iterations_Exceeded": Status.MAXITER,
                "Infeasible_Problem_Detected": Status.INFEASIBLE, "User_Requested_Stop": Status.CALLBACK}


def _support(tr, z, k):
    """Interval k's start state and LG states and controls, unscaled CasADi expressions of z."""
    import casadi as ca
    ocp, lay = tr.ocp, tr.layout
    xs, us = ocp.x_scale, ocp.u_scale
    pts = lay.interval_points(k)
    if k == 0:
        x0 = ca.vertcat(*[z[int(c)] * xs[i] if c >= 0 else ca.DM(ocp.x0[i])
                          for i, c in enumerate(lay.start_cols[0])])
    else:
        x0 = z[lay.start_cols[k].tolist()] * ca.DM(xs)
    X = [z[lay.xcol[p].tolist()] * ca.DM(xs) for p in pts]
    U = [z[lay.ucol[p].tolist()] * ca.DM(us) for p in pts]
    return x0, X, U


def _interval_rows(tr, sym, z, tf, k):
    """Interval k's defect (11) and continuity rows, its path rows (14) and stop rows, and its end
    state (12): (eq, ineq, x_end)."""
    import casadi as ca
    ocp, c, N = tr.ocp, tr.colloc[k], tr.degrees[k]
    xs = ca.DM(ocp.x_scale)
    dt = (tr.s[k + 1] - tr.s[k]) * tf
    x0, X, U = _support(tr, z, k)
    t = [tf * tr.s[k] + (c["tau"][i] + 1) * dt / 2 for i in range(N)]
    F = [sym["dynamics"](X[i], U[i], t[i]) for i in range(N)]
    S = [x0] + X
    eq = [(sum(c["D"][i, j] * S[j] for j in range(N + 1)) - dt / 2 * F[i]) / xs for i in range(N)]   # (11)
    x_end = x0 + dt / 2 * sum(c["w"][i] * F[i] for i in range(N))       # (12)
    if k + 1 < tr.layout.n_intervals:
        eq.append((z[tr.layout.start_cols[k + 1].tolist()] * xs - x_end) / xs)
    ineq = _bound_rows(ocp, sym, [(X[i], U[i], t[i]) for i in range(N)], tr.path_margins[k])   # (14)
    if ocp.stop is not None:
        ineq.extend([sym["stop"](X[i]) / ocp.stop_scale for i in range(N)])
    return eq, ineq, x_end


def _check_rows(tr, sym, z, tf, k):
    """The path rows at interval k's check points (between its LG points)."""
    ch, N = tr.checks[k], tr.degrees[k]
    dt = (tr.s[k + 1] - tr.s[k]) * tf
    x0, X, U = _support(tr, z, k)
    S = [x0] + X
    pts = [(sum(ch["Lx"][a, j] * S[j] for j in range(N + 1)), sum(ch["Lu"][a, i] * U[i] for i in range(N)),
            tf * tr.s[k] + (ch["tau"][a] + 1) * dt / 2) for a in range(ch["tau"].size)]
    return _bound_rows(tr.ocp, sym, pts, tr.path_margins[k])


def build_nlp(tr):
    """(z, f, g, lbg, ubg) CasADi expressions of the collocation NLP, rows as in ``evaluate``."""
    import casadi as ca

    ocp = tr.ocp
    if ocp.symbolic is None:
        raise ValueError(f"ocp: '{ocp.name}' has no CasADi twin (OCP.symbolic)")
    sym = ocp.symbolic()
    z = ca.SX.sym("z", tr.n_var)
    tf = z[tr.i_tf] * ocp.t_max if tr.free_time else ocp.t_max
    eq, ineq = [], []
    for k in range(len(tr.colloc)):
        e, i, xf = _interval_rows(tr, sym, z, tf, k)
        eq += e
        ineq += i
    for k, ch in enumerate(tr.checks):                                       # check points
        if ch is not None:
            ineq += _check_rows(tr, sym, z, tf, k)
    if ocp.stop is not None:
        eq.append(sym["stop"](xf) / ocp.stop_scale)
    beq, bin_ = _boundary_rows(tr, sym, _support(tr, z, 0)[0], xf, tf)
    X = ca.horzcat(*[_support(tr, z, int(k))[0] for k in tr.interior_intervals]).T \
        if tr.interior_intervals.size else None
    ieq, iin = _interior_rows(tr, sym, X)
    eq += beq + ieq
    ineq += bin_ + iin
    f = sym["objective"](xf, tf)
    if tr.ocp.interior_cost is not None:
        f += sym["interior_cost"](X)
    f = f / ocp.objective_scale
    ge, gi = ca.vertcat(*eq), ca.vertcat(*ineq) if ineq else ca.SX(0, 1)
    g = ca.vertcat(ge, gi)
    lbg = np.r_[np.zeros(ge.shape[0]), np.zeros(gi.shape[0])]
    ubg = np.r_[np.zeros(ge.shape[0]), np.full(gi.shape[0], np.inf)]
    return z, f, g, lbg, ubg, ge.shape[0]


def solve_ipopt(tr, z0, *, tol: float = 1e-10, max_iter: int = 3000, print_level: int = 0,
                from_optimum: bool = False) -> OptimizeResult:
    """Solve the collocation NLP of ``tr`` with IPOPT from z0 (exact Hessian).

    ``from_optimum=True`` starts the barrier close to the boundary (mu_init 1e-9, small bound push), as
    for checking whether a given point is a local optimum IPOPT accepts.
    """
    import casadi as ca

    z, f, g, lbg, ubg, me = build_nlp(tr)
    bnds = tr.bounds()
    lbx = np.array([-np.inf if b[0] is None else b[0] for b in bnds])
    ubx = np.array([np.inf if b[1] is None else b[1] for b in bnds])
    solver = ca.nlpsol("lg", "ipopt", {"x": z, "f": f, "g": g},
                       {"ipopt.tol": tol, "ipopt.max_iter": max_iter, "ipopt.print_level": print_level,
                        "print_time": False, "ipopt.sb": "yes",
                        **({"ipopt.mu_init": 1e-9, "ipopt.warm_start_init_point": "yes",
                            "ipopt.warm_start_bound_push": 1e-12, "ipopt.warm_start_mult_bound_push": 1e-12,
                            "ipopt.bound_push": 1e-12, "ipopt.bound_frac": 1e-12} if from_optimum else {})})
    t0 = time.perf_counter()
    out = solver(x0=np.clip(z0, lbx, ubx), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    x = np.asarray(out["x"]).ravel()
    e = tr.evaluate(x)
    cv = max(float(np.max(np.abs(e["ceq"]), initial=0.0)), float(np.max(-e["cin"], initial=0.0)))
    # CasADi's lam_g belongs to f + lam_g' g: minimize's convention is its negative
    lam_g = -np.asarray(out["lam_g"]).ravel()
    multipliers = {"eq": lam_g[:me], "ineq": lam_g[me:]}
    g, Je, Ji, _ = sparse_jacobian(tr, x, base=e)
    nu, lam = internal(multipliers)
    kkt = kkt_residuals(tr, x, g, Je, Ji, nu, lam, lbx, ubx, e)      # our certificate's residuals
    return OptimizeResult(
        x=x, fun=float(out["f"]), success=bool(stats["success"]),
        status=IPOPT_STATUS.get(stats["return_status"], Status.NO_STEP),
        ipopt_status=str(stats["return_status"]), message=str(stats["return_status"]),
        nit=int(stats["iter_count"]), maxcv=cv, multipliers=multipliers, kkt=kkt, wall_time=wall,
        solver="ipopt")
