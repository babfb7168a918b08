"""The LG layout object, the check rows' curvature and the warm start between meshes."""
import numpy as np
import pytest

from sqpglide.collocation import LGTranscription
from sqpglide.collocation.derivatives import check_hessian_blocks, check_weights, sparse_jacobian
import sqpglide.collocation.scp_sparse as scp_module
from sqpglide.collocation.mesh import hessian_start, transfer, transfer_multipliers, warm_start
from sqpglide.collocation.derivatives import block_matrix
from sqpglide.collocation.scp_sparse import scp_sparse
from sqpglide.qp.backends import spec
from sqpglide.problems import cstr_ocp
from sqpglide.sugv.range_problem import range_ocp

from test_collocation_sparse import _lq_riding_a_bound, _perturbed


def _range_tr(checks=(True, False, True, True)):
    return LGTranscription(range_ocp(), np.linspace(0, 1, 5), [3, 4, 2, 5], t_guess=810.0,
                           path_checks=list(checks))


def test_layout_names_the_rows_and_columns_evaluate_uses():
    tr = _range_tr()
    lay, ocp = tr.layout, tr.ocp
    z = _perturbed(tr)
    e = tr.evaluate(z)
    assert (lay.n_var, lay.m_eq, lay.m_ineq) == (tr.n_var, e["ceq"].size, e["cin"].size)
    parts = tr.unpack(z)
    X, U = np.vstack([p[1] for p in parts]), np.vstack([p[2] for p in parts])
    t = np.concatenate([p[3] for p in parts])
    assert np.allclose(z[lay.xcol] * ocp.x_scale, X) and np.allclose(z[lay.ucol] * ocp.u_scale, U)
    pts = tr.points(z)
    assert np.allclose(pts["X"], X) and np.allclose(pts["U"], U) and np.allclose(pts["t"], t)
    for r, (q, sign) in enumerate(zip(lay.path_q, lay.path_sign)):
        pc = ocp.path[q]
        v = pc.fun(X, U, t)
        expect = (v - pc.lower) / pc.scale if sign > 0 else (pc.upper - v) / pc.scale
        assert np.allclose(e["cin"][lay.path_rows[:, r]], expect)
    assert np.allclose(e["cin"][lay.stop_rows], ocp.stop(X) / ocp.stop_scale)
    assert e["ceq"][lay.stop_row] == pytest.approx(float(ocp.stop(e["x_f"])) / ocp.stop_scale)
    Xc, Uc, tc, kc = tr.check_points(z)
    assert np.array_equal(kc, lay.check_interval)
    for r, (q, sign) in enumerate(zip(lay.path_q, lay.path_sign)):
        pc = ocp.path[q]
        v = pc.fun(Xc, Uc, tc)
        expect = (v - pc.lower) / pc.scale if sign > 0 else (pc.upper - v) / pc.scale
        assert np.allclose(e["cin"][lay.check_rows[:, r]], expect)
    # every row named exactly once
    named_eq = np.r_[lay.defect_rows.ravel(), lay.continuity_rows.ravel(), lay.stop_row]
    named_in = np.r_[lay.path_rows.ravel(), lay.stop_rows, lay.check_rows.ravel()]
    assert np.array_equal(np.sort(named_eq), np.arange(lay.m_eq))
    assert np.array_equal(np.sort(named_in), np.arange(lay.m_ineq))


def test_check_row_curvature_is_the_hessian_of_the_check_rows():
    tr = _range_tr()
    z = _perturbed(tr, size=1e-2)
    lay = tr.layout
    lam = np.zeros(lay.m_ineq)
    lam[lay.check_rows.ravel()] = np.random.default_rng(3).random(lay.check_rows.size)
    nu = np.zeros(lay.m_eq)
    extra = check_hessian_blocks(tr, z, check_weights(tr, lam))
    assert len(extra) == 3                                       # one block per checked interval
    nb = tr.ocp.n_x + tr.ocp.n_u + 1
    H = block_matrix(tr, np.zeros((lay.n_points, nb, nb)), 0.0, extra).toarray()

    def grad(zz):
        g, Je, Ji, _ = sparse_jacobian(tr, zz, h=1e-8)
        return Je.T @ nu - Ji.T @ lam
    cols = np.unique(np.concatenate([c for c, _ in extra]))
    Hfd = np.empty((cols.size, cols.size))
    for a, j in enumerate(cols):
        zp, zm = z.copy(), z.copy()
        zp[j] += 1e-5
        zm[j] -= 1e-5
        Hfd[:, a] = ((grad(zp) - grad(zm)) / 2e-5)[cols]
    sub = H[np.ix_(cols, cols)]
    assert np.max(np.abs(sub - Hfd)) < 2e-2 * np.max(np.abs(Hfd))


def test_multipliers_of_a_check_round_are_copied_through_the_layouts():
    old = _range_tr((True, False, False, True))
    new = _range_tr((True, True, False, True))
    rng = np.random.default_rng(0)
    mult = {"eq": rng.standard_normal(old.layout.m_eq), "ineq": rng.random(old.layout.m_ineq)}
    z = _perturbed(old)
    out = transfer_multipliers(old, z, mult, new, z)
    assert np.array_equal(out["eq"], mult["eq"])
    lo, ln = old.layout, new.layout
    assert np.array_equal(out["ineq"][ln.path_rows], mult["ineq"][lo.path_rows])
    for k in (0, 3):
        assert np.array_equal(out["ineq"][ln.interval_check_rows(k)], mult["ineq"][lo.interval_check_rows(k)])
    assert not np.any(out["ineq"][ln.interval_check_rows(1)])    # a new check row starts at zero


@pytest.mark.parametrize("make", [cstr_ocp, _lq_riding_a_bound])
def test_transferred_multipliers_are_close_to_the_new_meshes_own(make):
    """On a finer mesh the transferred multipliers are close to the ones the SCP finds there:
    the costate-based defect and continuity multipliers within a few per cent, the path
    multipliers of an arc riding its bound (where LG multipliers oscillate) within half."""
    ocp = make()
    coarse = LGTranscription(ocp, np.linspace(0, 1, 6), 4)
    r = scp_sparse(coarse, coarse.initial_guess())
    assert r.success
    fine = LGTranscription(ocp, np.linspace(0, 1, 13), 4)
    zf = transfer(coarse, r.x, fine)
    rf = scp_sparse(fine, zf)
    out = transfer_multipliers(coarse, r.x, r.multipliers, fine, zf)
    for key, tol in (("eq", 0.05), ("ineq", 0.5)):
        ref = rf.multipliers[key]
        if ref.size:
            assert np.linalg.norm(out[key] - ref) < tol * np.linalg.norm(ref), key


def test_a_warm_started_check_round_takes_a_newton_step_at_once():
    """From the previous optimum, the cold merit SCP's first step has only the proximal term and
    moves far (to 0.15 on this problem) before coming back; the warm one's is the small Newton
    correction, and it ends at a more accurate KKT point in no more subproblems.  (The merit
    rule is the SUGV's, whose check rounds start this way; under the filter the cold first step
    is already short on this problem.)"""
    ocp = _lq_riding_a_bound()
    plain = LGTranscription(ocp, np.linspace(0, 1, 6), 4)
    r0 = scp_sparse(plain, plain.initial_guess(u_const=[0.0]), acceptance="merit")
    checked = LGTranscription(ocp, np.linspace(0, 1, 6), 4, path_checks=True)
    cold = scp_sparse(checked, r0.x, acceptance="merit")
    warm = scp_sparse(checked, r0.x, warm=warm_start(plain, r0, checked, r0.x), acceptance="merit")
    assert cold.success and warm.success
    assert warm.fun == pytest.approx(cold.fun, rel=1e-8)
    assert warm.history[0]["step"] < 0.1 * cold.history[0]["step"]
    assert len(warm.history) <= len(cold.history)
    assert warm.kkt["stationarity"] < 1e-3 * cold.kkt["stationarity"]


def test_a_check_round_started_from_the_hessian_alone_keeps_the_penalty_and_the_optimum():
    """The start the feasibility rounds use (:func:`hessian_start`): the previous multipliers
    for the first Hessian only.  The penalty and trust radius start afresh (the defaults), the
    first step is the small Newton correction rather than the proximal term's long one, and
    the optimum is the cold start's (under the merit rule, the SUGV's, as above)."""
    ocp = _lq_riding_a_bound()
    plain = LGTranscription(ocp, np.linspace(0, 1, 6), 4)
    r0 = scp_sparse(plain, plain.initial_guess(u_const=[0.0]), acceptance="merit")
    checked = LGTranscription(ocp, np.linspace(0, 1, 6), 4, path_checks=True)
    start = hessian_start(plain, r0, checked, r0.x)
    assert set(start) == {"multipliers"}
    cold = scp_sparse(checked, r0.x, acceptance="merit")
    hs = scp_sparse(checked, r0.x, warm=start, acceptance="merit")
    assert cold.success and hs.success
    assert hs.fun == pytest.approx(cold.fun, rel=1e-8)
    assert hs.history[0]["step"] < 0.1 * cold.history[0]["step"]
    assert len(hs.history) <= len(cold.history)
    assert hessian_start(plain, type("NoMultipliers", (), {"x": r0.x})(), checked, r0.x) == {}


def test_elastic_subproblems_get_the_backends_degenerate_settings_under_the_callers(monkeypatch):
    """The elastic subproblem (slacks with a linear cost only) is solved with the backend's
    ``degenerate`` settings, and a caller's ``qp_settings`` override them; the plain one keeps
    the caller's alone."""
    calls = []
    real = scp_module.solve_qp

    def recording(qp, backend, **kw):
        calls.append((qp.n, dict(kw.get("settings") or {})))
        return real(qp, backend, **kw)
    monkeypatch.setattr(scp_module, "solve_qp", recording)
    ocp = _lq_riding_a_bound()
    tr = LGTranscription(ocp, np.linspace(0, 1, 4), 3)
    res = scp_sparse(tr, tr.initial_guess(u_const=[0.0]), qp_solver="piqp", qp_settings={"max_iter": 400},
                     maxiter=3)
    assert res.nit >= 1
    degenerate = spec("piqp")["degenerate"]
    elastic = [st for n, st in calls if n > tr.n_var]
    plain = [st for n, st in calls if n == tr.n_var]
    assert elastic and all(st == {**degenerate, "max_iter": 400} for st in elastic)
    assert all(st == {"max_iter": 400} for st in plain)
