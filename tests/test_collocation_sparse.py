"""Sparse derivatives, the sparse SCP and the IPOPT cross-check of the LG collocation NLP."""
import numpy as np
import pytest

import sqpglide as sg
from sqpglide.collocation import LGTranscription
from sqpglide.collocation.derivatives import hessian_blocks, point_layout, point_weights, sparse_jacobian
from sqpglide.collocation.derivatives import block_matrix
from sqpglide.collocation.scp_sparse import (STOP_TESTS, SCPOptions, convexified, scp_sparse,
                                             stop_reason)
from sqpglide.problems import cstr_ocp
from sqpglide.sugv.range_problem import range_ocp

from test_collocation import EXACT, lq_ocp


def _perturbed(tr, seed=0, size=1e-3):
    z = tr.initial_guess() + size * np.random.default_rng(seed).standard_normal(tr.n_var)
    b = tr.bounds()
    return np.clip(z, [-np.inf if l is None else l for l, _ in b], [np.inf if u is None else u for _, u in b])


@pytest.mark.parametrize("make, t_guess", [(range_ocp, 810.0), (cstr_ocp, None), (lq_ocp, None)])
def test_sparse_jacobian_matches_dense_differences(make, t_guess):
    tr = LGTranscription(make(), np.linspace(0, 1, 5), [3, 4, 2, 5], t_guess=t_guess)
    z = _perturbed(tr)
    g, Je, Ji = tr.jacobian(z)
    g2, Je2, Ji2, _ = sparse_jacobian(tr, z)
    assert np.allclose(g2, g, rtol=1e-5, atol=1e-6)
    assert np.allclose(Je2.toarray(), Je, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(Je).max()))
    if Ji.size:
        assert np.allclose(Ji2.toarray(), Ji, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(Ji).max()))
    # separability: each defect row touches only its own interval's columns (and t_f)
    assert Je2.nnz < 0.5 * Je2.shape[0] * Je2.shape[1]
    # the rows at z handed in (as the SCP does after a step) give the same derivatives
    g3, Je3, Ji3, _ = sparse_jacobian(tr, z, base=tr.evaluate(z))
    assert np.array_equal(g3, g2) and (Je3 != Je2).nnz == 0 and (Ji3 != Ji2).nnz == 0


def lagrangian_hessian_by_differences(tr, z, nu, lam):
    """The Hessian of f + nu'c_eq - lam'c_in at z by central differences of its gradient (the
    sparse Jacobian's, with a fine step): the reference the Hessian blocks are tested against."""
    def grad_lagrangian(zz):
        g, Je, Ji, _ = sparse_jacobian(tr, zz, h=1e-8)
        return g + Je.T @ nu - Ji.T @ lam
    H = np.empty((tr.n_var, tr.n_var))
    for j in range(tr.n_var):
        zp, zm = z.copy(), z.copy()
        zp[j] += 1e-5
        zm[j] -= 1e-5
        H[:, j] = (grad_lagrangian(zp) - grad_lagrangian(zm)) / 2e-5
    return H


@pytest.mark.parametrize("make, t_guess", [(cstr_ocp, None), (lq_ocp, None), (range_ocp, 810.0)])
def test_block_hessian_is_the_lagrangian_hessian_on_the_point_blocks(make, t_guess):
    """Including the rows and columns of the free final time (the range problem)."""
    rng = np.random.default_rng(1)
    tr = LGTranscription(make(), np.linspace(0, 1, 3), 3, t_guess=t_guess)
    z = _perturbed(tr, size=1e-2)
    e = tr.evaluate(z)
    nu, lam = rng.standard_normal(e["ceq"].size), rng.random(e["cin"].size)
    _, _, _, info = sparse_jacobian(tr, z)
    mu, eta = point_weights(tr, nu, lam, info["gphi"], info["gstop"])
    H = block_matrix(tr, hessian_blocks(tr, z, mu, eta), 0.0).toarray()
    Hfd = lagrangian_hessian_by_differences(tr, z, nu, lam)
    lay = point_layout(tr)
    cols = np.hstack([lay["xcol"], lay["ucol"]]).ravel()
    if tr.free_time:
        cols = np.r_[cols, tr.i_tf]
    sub = np.ix_(cols, cols)
    assert np.max(np.abs(H[sub] - Hfd[sub])) < 1e-2 * np.max(np.abs(Hfd[sub]))


def test_sparse_scp_solves_the_lq_problem_in_a_few_iterations():
    tr = LGTranscription(lq_ocp(), np.linspace(0, 1, 3), 4)
    r = scp_sparse(tr, tr.initial_guess(u_const=[0.0]))
    assert r.success and r.nit <= 10
    assert r.fun == pytest.approx(EXACT, rel=1e-7)
    assert r.kkt["stationarity"] < 1e-5


def test_sparse_scp_matches_our_dense_sqp_on_the_cstr():
    tr = LGTranscription(cstr_ocp(), np.linspace(0, 1, 6), 4)
    z0 = tr.initial_guess()
    r = scp_sparse(tr, z0)
    q = sg.minimize(**tr.nlp(), x0=z0, options={"maxiter": 300})
    assert r.success and q.success
    assert r.fun == pytest.approx(q.fun, rel=1e-6)


def test_symbolic_model_matches_the_compiled_one():
    ca = pytest.importorskip("casadi")
    from sqpglide.sugv.model import symbolic
    from sqpglide.sugv.model.aero import load_factor_squared
    from sqpglide.sugv.model.longitudinal import state_derivative
    from sqpglide.sugv.vehicle import get_airframe, get_scenario
    sc = get_scenario("thesis")
    p = get_airframe("reference").parameter_vector(sc.g)
    x, u = ca.SX.sym("x", 7), ca.SX.sym("u")
    f = ca.Function("f", [x, u], [symbolic.derivative(x, u, p), symbolic.load_factor_squared(x, u, p)])
    rng = np.random.default_rng(3)
    for _ in range(20):
        xv = sc.x0 + rng.normal(size=7) * np.array([50, 0.05, 0.05, 0.2, 1e4, 3e3, 1e4])
        xv[5] = rng.uniform(-500, 15000)
        de = rng.uniform(-0.1, 0.1)
        dx, lf2 = f(xv, de)
        assert np.allclose(np.asarray(dx).ravel(), state_derivative(xv, de, p), rtol=1e-12, atol=1e-12)
        assert float(lf2) == pytest.approx(
            float(load_factor_squared(xv[0], xv[1], xv[2], xv[5], de, p)), rel=1e-12
        )


def lq_with_twin():
    ocp = lq_ocp()

    def twin():
        import casadi as ca
        return {"dynamics": lambda x, u, t: ca.vertcat(u[0], 0.5 * (x[0] ** 2 + u[0] ** 2)), "path": [],
                "stop": None, "objective": lambda xf, tf: xf[1]}
    ocp.symbolic = twin
    return ocp


@pytest.mark.parametrize("make", [cstr_ocp, lq_with_twin])
def test_ipopt_and_the_sparse_scp_reach_the_same_optimum(make):
    pytest.importorskip("casadi")
    from sqpglide.collocation.ipopt import solve_ipopt
    ocp = make()
    tr = LGTranscription(ocp, np.linspace(0, 1, 6), 4)
    z0 = tr.initial_guess()
    a, b = scp_sparse(tr, z0), solve_ipopt(tr, z0)
    assert a.success and b.success
    assert a.fun == pytest.approx(b.fun, rel=1e-7)


def test_sugv_collocation_scp_and_ipopt_agree():
    """The acceptance check of the comparator on the SUGV problem, on a coarse mesh."""
    pytest.importorskip("casadi")
    from sqpglide.collocation.ipopt import solve_ipopt
    from sqpglide.cvp.grids import exponential_grid
    tr = LGTranscription(range_ocp(), exponential_grid(0.0, 1.0, 31, 1000.0), 4, t_guess=766.0)
    z0 = tr.initial_guess(u_const=[5 * np.pi / 180])
    a, b = scp_sparse(tr, z0), solve_ipopt(tr, z0)
    assert a.success and b.success
    assert a.fun == pytest.approx(b.fun, rel=1e-4)
    assert a.maxcv < 1e-6 and b.maxcv < 1e-6


def test_graded_mesh_is_fine_at_release_and_uniform_after():
    from sqpglide.collocation.solve import graded_mesh
    m = graded_mesh(40, 60, 1000.0, 0.02)
    d = np.diff(m)
    assert m[0] == 0.0 and m[-1] == 1.0 and np.all(d > 0)
    assert d[0] < 1e-2 * d[-1]                                   # fine first interval
    tail = d[m[1:] > 0.05]
    assert np.allclose(tail, 1 / 40)                             # the equal intervals after
    assert np.array_equal(graded_mesh(40, 0, 1000.0, 0.02), np.linspace(0, 1, 41))


def test_transfer_by_resimulation_satisfies_the_dynamics_on_the_new_mesh():
    """The 'simulate' transfer gives states consistent with the old control, so the new mesh
    starts nearly feasible even when the old solution was coarse."""
    from sqpglide.collocation.mesh import transfer
    ocp = cstr_ocp()
    old = LGTranscription(ocp, np.linspace(0, 1, 3), 3)
    z_old = old.initial_guess(u_const=[0.7])
    new = LGTranscription(ocp, np.linspace(0, 1, 9), 5)
    z_new = transfer(old, z_old, new, how="simulate")
    assert np.max(np.abs(new.evaluate(z_new)["ceq"])) < 1e-4


def test_violated_intervals_finds_where_the_dense_check_fails():
    from sqpglide.collocation.solve import violated_intervals
    from sqpglide.ocp.problem import PathConstraint
    ocp = lq_ocp()
    ocp.path = [PathConstraint("x", lambda x, u, t: x[..., 0], -1.0, 0.9, scale=1.0)]
    tr = LGTranscription(ocp, np.linspace(0, 1, 11), 3)
    t = np.linspace(0, 1, 1001)
    X = np.zeros((t.size, 2))
    X[(t > 0.52) & (t < 0.53), 0] = 0.95                   # violates x <= 0.9 inside interval 5 only
    rep = {"t": t, "X": X, "u": np.zeros((t.size, 1))}
    assert violated_intervals(tr, tr.initial_guess(), rep).tolist() == [4, 5, 6]
    X[:, 0] = 0.9
    assert violated_intervals(tr, tr.initial_guess(), rep).size == 0


def _lq_riding_a_bound():
    """The LQ problem with x >= 0.7: the optimum decays onto the bound and rides it."""
    from sqpglide.ocp.problem import PathConstraint
    ocp = lq_with_twin()
    ocp.path = (PathConstraint("x", lambda x, u, t: x[..., 0], lower=0.7, scale=1.0),)
    twin = ocp.symbolic

    def twin_with_path():
        return {**twin(), "path": [lambda x, u, t: x[0]]}
    ocp.symbolic = twin_with_path
    return ocp


def test_check_points_enter_the_sparse_jacobian_and_the_ipopt_rows():
    tr = LGTranscription(range_ocp(), np.linspace(0, 1, 5), [3, 4, 2, 5], t_guess=810.0,
                         path_checks=[True, False, True, True])
    assert tr.n_check_points == (3 + 2) + (2 + 2) + (5 + 2)
    plain = LGTranscription(range_ocp(), np.linspace(0, 1, 5), [3, 4, 2, 5], t_guess=810.0)
    z = _perturbed(tr)
    e, e0 = tr.evaluate(z), plain.evaluate(z)
    n_bounds = sum(int(np.isfinite(pc.lower)) + int(np.isfinite(pc.upper)) for pc in tr.ocp.path)
    n_rows = n_bounds * tr.n_check_points
    assert e["cin"].size == e0["cin"].size + n_rows
    assert np.array_equal(e["cin"][:e0["cin"].size], e0["cin"])       # appended after the others
    _, _, Ji = tr.jacobian(z)
    _, _, Ji2, _ = sparse_jacobian(tr, z)
    assert np.allclose(Ji2.toarray(), Ji, rtol=1e-5, atol=1e-5 * np.abs(Ji).max())
    casadi = pytest.importorskip("casadi")
    from sqpglide.collocation.ipopt import build_nlp
    zs, _, g, _, _, _ = build_nlp(tr)
    G = np.asarray(casadi.Function("g", [zs], [g])(z)).ravel()
    assert np.allclose(G, np.r_[e["ceq"], e["cin"]], atol=1e-10)


def test_path_checks_are_validated():
    with pytest.raises(ValueError, match="path_checks"):
        LGTranscription(range_ocp(), np.linspace(0, 1, 5), 3, path_checks=[True, False])
    assert LGTranscription(range_ocp(), np.linspace(0, 1, 5), 3, path_checks=True).n_check_points == 4 * 5


def test_check_points_hold_the_bound_between_the_lg_points():
    from sqpglide.collocation.mesh import evaluate_polynomials
    t = np.linspace(0, 1, 4001)
    worst, obj = [], []
    for checks in (False, True):
        tr = LGTranscription(_lq_riding_a_bound(), np.linspace(0, 1, 6), 4, path_checks=checks)
        r = scp_sparse(tr, tr.initial_guess(u_const=[0.0]))
        assert r.success and r.maxcv < 1e-7
        worst.append(0.7 - evaluate_polynomials(tr, r.x, t)[0][:, 0].min())
        obj.append(r.fun)
    assert worst[0] > 1e-5                          # between the LG points the state dips below
    assert worst[1] < 0.05 * worst[0]
    assert obj[1] == pytest.approx(obj[0], rel=1e-5)   # the price of holding it: tiny
    assert obj[1] >= obj[0] - 1e-12                    # and never a gain (more constraints)


def test_feasibility_step_checks_first_then_splits():
    from sqpglide.collocation.solve import feasibility_step
    mesh = np.linspace(0, 1, 5)
    margins = np.array([[0.0], [0.0], [0.2], [0.0]])
    m, d, c, mg, n_new, n_split = feasibility_step(mesh, [4, 4, 6, 4], [False, False, True, False], margins,
                                                    [1, 2])
    assert (n_new, n_split) == (1, 1)
    assert np.allclose(m, [0, 0.25, 0.5, 0.625, 0.75, 1.0])       # interval 2 halved (6 -> 2 x 3)
    assert d == [4, 4, 3, 3, 4] and c == [False, True, True, True, False]
    assert np.allclose(mg[:, 0], [0, 0, 0.2, 0.2, 0])               # its pieces keep its margin


def test_solve_collocation_takes_any_nlp_solver_and_both_reach_the_same_optimum():
    """The whole pipeline (hp refinement, dense check, check points) with IPOPT in place of the
    SCP, on the LQ problem riding x >= 0.7: same optimum, both dense-feasible."""
    pytest.importorskip("casadi")
    from sqpglide.collocation.ipopt import solve_ipopt
    from sqpglide.collocation.solve import solve_collocation
    calls = []

    def ipopt(tr, z):
        calls.append(tr.n_var)
        return solve_ipopt(tr, z)
    opts = dict(degrees=4, max_refinements=1, tol=1e-8, feasibility_refinements=2, feasibility_tol=1e-6,
                dense_dt=1e-3)
    kw = dict(mesh=np.linspace(0, 1, 6), u_guess=[0.0])
    a = solve_collocation(_lq_riding_a_bound(), opts, **kw)
    b = solve_collocation(_lq_riding_a_bound(), opts, solve=ipopt, **kw)
    assert calls and len(calls) == len(b.history)
    assert a.nlp.success and b.nlp.success
    assert a.nlp.fun == pytest.approx(b.nlp.fun, rel=1e-7)
    assert a.degrees == b.degrees and a.transcription.path_checks == b.transcription.path_checks
    assert any(b.transcription.path_checks)         # the dense check did add check points


def test_initial_guess_from_a_control_history():
    """A callable control: the same guess as the constant one when it is constant, and for a
    varying one the LG-point controls follow it and the states satisfy the dynamics."""
    ocp = cstr_ocp()
    tr = LGTranscription(ocp, np.linspace(0, 1, 33), 5)
    assert np.allclose(
        tr.initial_guess(control=lambda t: np.full(np.size(t), 0.7)), tr.initial_guess(u_const=[0.7])
    )
    law = lambda t: 0.5 + 0.3 * np.sin(3 * np.asarray(t))
    z = tr.initial_guess(control=law)
    for (_, _, U, t, _) in tr.unpack(z):
        assert np.allclose(U[:, 0], np.clip(law(t), ocp.u_lower[0], ocp.u_upper[0]))
    assert np.max(np.abs(tr.evaluate(z)["ceq"])) < 1e-4


def test_every_qp_of_the_sparse_scp_gets_the_callers_settings(monkeypatch):
    """The second-order-correction QP too (under the merit rule the LQ problem takes that
    correction)."""
    from sqpglide.collocation import scp_sparse as mod
    seen = []
    real = mod.solve_qp

    def spy(problem, backend, **kw):
        seen.append(kw.get("settings"))
        return real(problem, backend, **kw)

    monkeypatch.setattr(mod, "solve_qp", spy)
    tr = LGTranscription(lq_ocp(), np.linspace(0, 1, 3), 4)
    settings = {"max_iter": 150}
    r = scp_sparse(tr, tr.initial_guess(u_const=[0.0]), qp_settings=settings, acceptance="merit")
    assert r.success and any(h.get("soc") for h in r.history)
    assert seen and all(s == settings for s in seen)


def test_an_unchecked_qp_answer_never_ends_the_sparse_scp(monkeypatch):
    """The same answers with their check flag cleared: steps still go through the merit test,
    but no subproblem that failed our QP check may certify convergence."""
    from sqpglide.collocation import scp_sparse as mod
    real = mod.solve_qp

    def unchecked(problem, backend, **kw):
        sol = real(problem, backend, **kw)
        sol.ok = False
        return sol

    tr = LGTranscription(lq_ocp(), np.linspace(0, 1, 3), 4)
    z0 = tr.initial_guess(u_const=[0.0])
    ref = scp_sparse(tr, z0)
    monkeypatch.setattr(mod, "solve_qp", unchecked)
    r = scp_sparse(tr, z0, maxiter=15)
    assert ref.success and ref.nit < 15
    assert not r.success and r.status in (1, 3)          # iteration limit or collapsed trust region
    assert all(h["qp_ok"] is False for h in r.history)
    assert r.fun == pytest.approx(EXACT, rel=1e-6)          # the steps themselves were fine


def test_sugv_collocation_scp_reaches_the_same_optimum_with_piqp_and_clarabel():
    """The backend of ``--colloc-qp``: the proximal interior point (bounds natively) and the
    conic interior point (bounds as rows) give the same SCP optimum on a coarse SUGV mesh."""
    import qpsolvers
    if "piqp" not in qpsolvers.available_solvers:
        pytest.skip("piqp not installed")
    from sqpglide.cvp.grids import exponential_grid
    tr = LGTranscription(range_ocp(), exponential_grid(0.0, 1.0, 31, 1000.0), 4, t_guess=766.0)
    z0 = tr.initial_guess(u_const=[5 * np.pi / 180])
    a, b = scp_sparse(tr, z0, qp_solver="piqp"), scp_sparse(tr, z0, qp_solver="clarabel")
    assert a.success and b.success
    assert all(h["qp_ok"] for h in a.history[-3:])
    assert a.fun == pytest.approx(b.fun, rel=1e-6)
    assert a.maxcv < 1e-6 and a.kkt["stationarity"] < 1e-5


def test_path_margins_tighten_exactly_their_intervals_rows_in_both_nlps():
    """A back-off shifts the rows of its interval (LG and check points) by the margin, nothing
    else; the IPOPT twin states the same rows."""
    K = 4
    margins = np.zeros((K, len(range_ocp().path)))
    margins[2, 1] = 0.01
    kw = dict(t_guess=810.0, path_checks=[True, False, True, True])
    tr = LGTranscription(range_ocp(), np.linspace(0, 1, K + 1), [3, 4, 2, 5], path_margins=margins, **kw)
    plain = LGTranscription(range_ocp(), np.linspace(0, 1, K + 1), [3, 4, 2, 5], **kw)
    z = _perturbed(tr)
    diff = tr.evaluate(z)["cin"] - plain.evaluate(z)["cin"]
    shifted = np.flatnonzero(diff != 0)
    assert np.allclose(diff[shifted], -0.01)
    # the LG-point rows of constraint 1 in interval 2 and its check rows, both bounds it has
    pc = tr.ocp.path[1]
    n_sides = int(np.isfinite(pc.lower)) + int(np.isfinite(pc.upper))
    n_check = tr.checks[2]["tau"].size
    assert shifted.size == n_sides * (tr.degrees[2] + n_check)
    casadi = pytest.importorskip("casadi")
    from sqpglide.collocation.ipopt import build_nlp
    zs, _, g, _, _, _ = build_nlp(tr)
    G = np.asarray(casadi.Function("g", [zs], [g])(z)).ravel()
    e = tr.evaluate(z)
    assert np.allclose(G, np.r_[e["ceq"], e["cin"]], atol=1e-10)


def test_path_margins_are_validated():
    with pytest.raises(ValueError, match="path_margins"):
        LGTranscription(_lq_riding_a_bound(), np.linspace(0, 1, 3), 3, path_margins=[[0.1]])
    with pytest.raises(ValueError, match="path_margins"):
        LGTranscription(_lq_riding_a_bound(), np.linspace(0, 1, 3), 3, path_margins=[[0.1], [-0.1]])


def test_a_backed_off_interval_holds_its_bound_by_the_margin():
    """On the LQ problem riding x >= 0.7: the collocated state keeps 0.7 + margin in the
    backed-off intervals and rides 0.7 elsewhere; ``backed_off`` raises a margin, and its
    neighbours', by the dense excess it is shown."""
    from sqpglide.collocation.solve import BACKOFF_FACTOR, backed_off
    ocp = _lq_riding_a_bound()
    margins = np.array([[0.0], [0.0], [0.0], [0.02], [0.02]])
    tr = LGTranscription(ocp, np.linspace(0, 1, 6), 4, path_checks=True, path_margins=margins)
    r = scp_sparse(tr, tr.initial_guess(u_const=[0.0]))
    assert r.success and r.maxcv < 1e-7
    pts = tr.points(r.x)
    k = tr.layout.interval
    x = pts["X"][:, 0]
    assert x[k >= 3].min() >= 0.72 - 1e-7 and x[k >= 3].min() < 0.72 + 1e-3      # rides 0.7 + margin
    t = np.linspace(0.61, 0.79, 10)                       # inside interval 3: a synthetic report
    report = {"t": t, "X": np.full((t.size, 1), 0.69), "u": np.zeros((t.size, 1))}
    m = backed_off(tr, r.x, report, np.array([3]))
    raised = BACKOFF_FACTOR * 0.01
    assert m[3, 0] == pytest.approx(0.02 + raised)
    assert m[2, 0] == pytest.approx(raised) and m[4, 0] == pytest.approx(0.02 + raised)   # its neighbours
    assert np.array_equal(m[:2], margins[:2])


def test_a_rejected_step_shrinks_the_trust_radius_to_where_the_ratio_would_reach_the_target():
    """A model that predicts a decrease a r at radius r where the merit decreases a r - b r^2 has
    the ratio 1 - (b / a) r; one rejection lands on the radius where it is the target ratio."""
    from sqpglide.collocation.scp_core import RADIUS_SHRINK, RADIUS_TARGET_RATIO, rejected_radius

    def ratio(r, a, b):
        return (a * r - b * r * r) / (a * r)
    for a, b, step in [(1e-6, 1e-5, 0.5), (2.0, 300.0, 0.04), (1e-7, 2e-4, 1e-2)]:
        rho = ratio(step, a, b)
        assert rho < 0.1                                  # rejected
        r = rejected_radius(step, rho)
        assert RADIUS_SHRINK[0] * step < r < RADIUS_SHRINK[1] * step
        assert ratio(r, a, b) == pytest.approx(RADIUS_TARGET_RATIO, rel=1e-12)
    # a ratio at the acceptance threshold or undefined: the plain quarter; far below: the floor
    assert rejected_radius(0.4, 0.1) == pytest.approx(0.1)
    assert rejected_radius(0.4, -np.inf) == pytest.approx(0.1)
    assert rejected_radius(0.4, -1e6) == pytest.approx(RADIUS_SHRINK[0] * 0.4)


@pytest.mark.parametrize("plain, u, radius", [(True, -0.4, 0.1), (False, -1.0, 0.05)])
def test_a_subproblem_without_the_rows_its_trust_box_cannot_reach_has_the_full_ones_answer(plain, u, radius):
    """The LQ problem riding x >= 0.7 from a decaying guess: the rows near the start cannot be
    reached within the box.  Plain: a feasible linearization with one row active; elastic: the
    late rows violated beyond the box's reach, their slacks active."""
    import scipy.sparse as sps
    from sqpglide.collocation.scp_sparse import subproblem_solver
    from sqpglide.qp import QPProblem, check, rows_redundant_in_box, solve_qp
    tr = LGTranscription(_lq_riding_a_bound(), np.linspace(0, 1, 5), 4)
    z = tr.initial_guess(u_const=[u])
    e = tr.evaluate(z)
    g, Je, Ji, _ = sparse_jacobian(tr, z)
    nb = tr.ocp.n_x + tr.ocp.n_u
    H = block_matrix(tr, np.zeros((sum(tr.degrees), nb, nb)), 1.0)
    lo, hi = np.full(tr.n_var, -radius), np.full(tr.n_var, radius)
    rho = 10.0
    left_out = rows_redundant_in_box(-Ji, e["cin"], lo, hi)
    assert 0 < left_out.sum() < left_out.size
    sol = subproblem_solver(H, g, Je, Ji, lo, hi, rho, "clarabel", None)(e["ceq"], e["cin"], plain)
    me, mi, n = Je.shape[0], Ji.shape[0], tr.n_var
    ns = 2 * me + mi
    if plain:
        full = QPProblem(P=H, q=g, G=-Ji, h=e["cin"], A=Je, b=-e["ceq"], lb=lo, ub=hi)
    else:
        full = QPProblem(P=sps.block_diag([H, sps.csc_matrix((ns, ns))], format="csc"),
                         q=np.r_[g, np.full(ns, rho)], b=-e["ceq"], h=e["cin"],
                         A=sps.hstack([Je, -sps.identity(me), sps.identity(me), sps.csc_matrix((me, mi))]),
                         G=sps.hstack([-Ji, sps.csc_matrix((mi, 2 * me)), -sps.identity(mi)]),
                         lb=np.r_[lo, np.zeros(ns)], ub=np.r_[hi, np.full(ns, np.inf)])
    ref = solve_qp(full, "clarabel", fallback=False)
    assert sol.ok and ref.ok
    assert sol.x.size == n + ns and sol.z.size == mi
    assert (ref.z > 1e-6).any() and np.all(sol.z[left_out] == 0.0)
    np.testing.assert_allclose(sol.x[:n], ref.x[:n], atol=1e-7)
    np.testing.assert_allclose(sol.z, ref.z, atol=1e-6 * max(1.0, np.abs(ref.z).max()))
    np.testing.assert_allclose(sol.y, ref.y, atol=1e-6 * max(1.0, np.abs(ref.y).max()))
    if not plain:
        assert np.max(sol.x[n:]) > 1e-3                  # the slacks carry the violation
        assert check(full, sol)[0]                       # the expanded answer passes the full QP's check


def test_check_blocks_of_mixed_sizes_areconvexified_in_order_with_their_columns():
    rng = np.random.default_rng(5)

    def sym(n):
        A = rng.standard_normal((n, n))
        return A + A.T
    points = np.stack([sym(4) for _ in range(3)])
    extra = [(np.arange(n) + 10 * i, sym(n)) for i, n in enumerate((5, 3, 5, 7, 3))]
    floor = 1e-3
    blocks, out = convexified((points, extra), floor)
    assert len(out) == len(extra)
    for (c, B), (c2, C) in zip(extra, out):
        assert np.array_equal(c, c2)
        w, V = np.linalg.eigh(B)
        assert np.allclose(C, (V * np.maximum(w, floor)) @ V.T, atol=1e-12)
        assert np.linalg.eigvalsh(C).min() >= floor * (1 - 1e-9)
    w, V = np.linalg.eigh(points[1])
    assert np.allclose(blocks[1], (V * np.maximum(w, floor)) @ V.T, atol=1e-12)


def test_the_sparse_scp_counts_its_qp_solves_and_their_iterations(monkeypatch):
    import sqpglide.collocation.scp_sparse as S
    real, seen = S.solve_qp, []

    def counted(problem, backend, **kw):
        sol = real(problem, backend, **kw)
        seen.append(sol.iterations)
        return sol
    monkeypatch.setattr(S, "solve_qp", counted)
    tr = LGTranscription(cstr_ocp(), np.linspace(0, 1, 5), 3)
    r = scp_sparse(tr, tr.initial_guess(), qp_solver="piqp")
    assert r.success
    assert r.nqp == len(seen) >= len(r.history) > 0
    assert r.qp_iterations == sum(seen) > r.nqp


@pytest.mark.parametrize("share", [0.0, -1.0, float("nan")])
def test_the_correction_share_is_validated(share):
    tr = LGTranscription(lq_ocp(), np.linspace(0, 1, 3), 4)
    with pytest.raises(ValueError, match="soc_share"):
        scp_sparse(tr, tr.initial_guess(u_const=[0.0]), soc_share=share)


def _stop(**kw):
    args = {"qp_ok": True, "cv": 1e-9, "kkt": {"stationarity": 1e-3, "complementarity": 0.0}, "step": 0.1,
            "radius": 1.0, "pred": 1.0, "phi0": -1.2}
    args.update(kw)
    return stop_reason(**args, feas_tol=1e-7, kkt_tol=1e-6, xtol=1e-7, ftol=1e-10)


def test_kkt_residuals_within_tolerance_stop_the_sparse_scp_whatever_the_trust_radius():
    kkt = {"stationarity": 5e-7, "complementarity": 1e-9}
    assert _stop(kkt=kkt, step=0.1, radius=0.1) == "kkt"            # the step is at the radius
    assert _stop(kkt=kkt, step=0.1, radius=1.0) == "kkt"
    assert _stop(kkt={"stationarity": 5e-7, "complementarity": 1e-5}) is None


def test_a_short_step_stops_the_sparse_scp_only_if_the_radius_did_not_cut_it():
    assert _stop(step=1e-8, radius=1e-8) is None
    assert _stop(step=1e-8, radius=1e-3) == "step"
    assert _stop(pred=1e-12) == "decrease"


@pytest.mark.parametrize("bad", [{"qp_ok": False}, {"cv": 1e-5}])
def test_no_stop_test_holds_for_an_unchecked_answer_or_an_infeasible_point(bad):
    kkt = {"stationarity": 0.0, "complementarity": 0.0}
    assert _stop(kkt=kkt, step=0.0, pred=0.0, **bad) is None


def test_the_sparse_scp_names_the_stop_test_that_held():
    tr = LGTranscription(lq_ocp(), np.linspace(0, 1, 3), 4)
    r = scp_sparse(tr, tr.initial_guess(u_const=[0.0]))
    reason = r.history[-1]["stop"]
    assert r.success and reason in STOP_TESTS
    assert r.message == f"SCP converged (feasible; {STOP_TESTS[reason]})"


def test_the_trust_box_leaves_the_quadrature_states_out():
    """The running cost of the hyper-sensitive problem is a quadrature state: outside the box its
    step follows the other columns', and the SCP needs fewer subproblems to the same optimum."""
    from sqpglide.collocation.scp_sparse import trusted_columns
    from sqpglide.problems.hyper_sensitive import hyper_sensitive_ocp
    ocp = hyper_sensitive_ocp()
    tr = LGTranscription(ocp, np.linspace(0, 1, 11), 4)
    lay = tr.layout
    free = trusted_columns(tr)
    quad = np.r_[np.asarray(lay.xcol)[:, 1], np.asarray(lay.start_cols)[:, 1]]
    quad = quad[quad >= 0]
    assert not free[quad].any() and free.sum() == tr.n_var - np.unique(quad).size
    assert trusted_columns(tr, quadrature_too=True).all()
    z0 = tr.initial_guess()
    out = scp_sparse(tr, z0, maxiter=300)
    boxed = scp_sparse(tr, z0, maxiter=300, trust_quadrature=True)
    assert out.success and boxed.success
    assert out.fun == pytest.approx(boxed.fun, rel=1e-6)
    assert out.nit < boxed.nit


def test_a_model_more_curved_than_the_merit_gets_flatter():
    """The curvature rule: an accepted step inside the radius with ratio near 2 scales the blocks
    down by CURVATURE_CUT (to CURVATURE_MIN at most); a rejection restores them; a step at the
    radius says nothing about the curvature."""
    from sqpglide.collocation.scp_sparse import CURVATURE_CUT, CURVATURE_MIN, SCPOptions, SparseSCP
    tr = LGTranscription(cstr_ocp(), np.linspace(0, 1, 5), 3)
    run = SparseSCP(tr, tr.initial_guess(u_const=[0.5]), SCPOptions())
    run.adapt_curvature(True, 1.97, 0.01, 1.0)
    assert run.curvature == pytest.approx(1 / CURVATURE_CUT)
    H = run.model_hessian()
    assert np.allclose(H.toarray(), block_matrix(tr, run.blocks / CURVATURE_CUT, run.o.prox, []).toarray())
    run.adapt_curvature(True, 1.97, 1.0, 1.0)                  # at the radius: unchanged
    assert run.curvature == pytest.approx(1 / CURVATURE_CUT)
    for _ in range(20):
        run.adapt_curvature(True, 1.97, 0.01, 1.0)
    assert run.curvature == pytest.approx(CURVATURE_MIN)
    run.adapt_curvature(False, -1.0, 0.5, 1.0)
    assert run.curvature == 1.0


def test_refine_reduces_degrees_where_the_error_has_room_to_spare():
    """Mesh size reduction: an interval far below the tolerance loses degrees by the error model
    of the increase (a factor N per degree) with a factor N of margin, never below p_min; one
    within a factor N^2 of the tolerance keeps its degree; one over it is refined as before."""
    from sqpglide.collocation.mesh import degree_reduction, refine
    tol = 1e-6
    assert degree_reduction(8, tol / 8 ** 2, tol) == 1 and degree_reduction(8, tol / 8, tol) == 0
    assert degree_reduction(8, tol / 8 ** 5 / 2, tol) == 4
    mesh, deg = refine([0.0, 0.5, 0.75, 1.0], [8, 8, 4], [tol / 8 ** 5 / 2, tol / 4, 1e-4], tol)
    assert list(mesh) == [0.0, 0.5, 0.75, 1.0] and deg == [4, 8, 8]
    mesh, deg = refine([0.0, 1.0], [4], [0.0], tol)
    assert deg == [3]                                           # p_min
    assert refine([0.0, 1.0], [8], [1e-12], tol, reduce=False)[1] == [8]


def test_a_raised_interval_is_never_reduced_and_keeps_its_mark_when_split():
    """Hysteresis: an interval marked as raised keeps its degree however small its error; the
    mark follows an interval into its parts and through a moved mesh point."""
    from sqpglide.collocation.mesh import inherited, refine
    tol = 1e-6
    mesh, deg = refine([0.0, 0.5, 1.0], [8, 8], [1e-14, 1e-14], tol, protected=[True, False])
    assert deg[0] == 8 and deg[1] < 8
    marks = inherited([0.0, 0.5, 1.0], [True, False], [0.0, 0.2, 0.45, 0.7, 1.0])
    assert list(marks) == [True, True, False, False]


def test_the_refinement_stops_on_a_settled_mesh_and_says_so():
    """The same intervals and degrees as the mesh before, the objective unchanged, the error
    above the tolerance: reason "settled", which is not convergence; a changed objective goes on."""
    from sqpglide.collocation.mesh import HP_REASONS, stop_reason
    hist = [{"objective": 1.2345678}, {"objective": 1.2345678 * (1 + 1e-10)}]
    errs, x = np.array([2e-6, 1e-7]), np.zeros(3)
    assert stop_reason(hist, errs, x, True, True, 1e-6, False, False) == "settled"
    assert "settled" in HP_REASONS
    moved = [{"objective": 1.0}, {"objective": 1.001}]
    assert stop_reason(moved, errs, x, True, True, 1e-6, False, False) is None
    assert stop_reason(hist, errs, x, True, False, 1e-6, False, True) == "refinements"
    assert stop_reason(hist, np.array([1e-7]), x, True, True, 1e-6, False, False) == "tolerance"


@pytest.mark.parametrize("name", ["van_der_pol", "cstr"])
def test_a_tight_tolerance_no_longer_makes_the_mesh_go_back_and_forth(name):
    """At tol = 1e-8 the refinement used to undo its own increases (Van der Pol's LG points
    194 -> 172 -> 163 -> 183 -> 172 -> 181 -> 176 -> 184, the CSTR's 84 -> 72 -> 93 -> 84 -> ...):
    with the hysteresis the point count never falls and the estimate reaches the tolerance
    within the default ten refinements."""
    from sqpglide.problems import GALLERY
    gp = GALLERY[name]
    res = sg.solve_collocation(gp.make(), {"tol": 1e-8}, **gp.guess)
    points = [h["points"] for h in res.mesh_history]
    assert res.hp_reason == "tolerance" and res.mesh_converged, (res.hp_reason, points)
    assert all(b >= a for a, b in zip(points, points[1:])), points
    assert res.objective == pytest.approx(gp.optimum() if callable(gp.optimum) else gp.optimum, rel=1e-6)


def test_refined_meshes_start_warm_unless_the_problem_says_otherwise():
    """By default every solve after the first starts from the previous one's penalty and
    multipliers: on the hyper-sensitive problem the refined meshes then take fewer SCP
    iterations to the same optimum.  The SUGV range problem turns it off."""
    from sqpglide.problems.hyper_sensitive import hyper_sensitive_ocp
    warm = sg.solve_collocation(hyper_sensitive_ocp())
    cold = sg.solve_collocation(hyper_sensitive_ocp(), {"warm_starts": False})
    assert warm.converged and cold.converged
    assert warm.objective == pytest.approx(cold.objective, rel=1e-8)
    its = [sum(h["iterations"] for h in r.history[1:]) for r in (warm, cold)]
    assert its[0] < its[1]
    from sqpglide.ocp.options import preferred
    assert preferred(range_ocp(), sg.CollocationOptions).warm_starts is False


def test_the_filter_takes_a_point_that_improves_on_every_entry_in_one_measure():
    """A point dominated by an entry (or by the current point) is refused, one better in either
    violation or objective than each is taken, and a new entry removes those it dominates."""
    from sqpglide.collocation.scp_core import Filter
    f = Filter(theta0=1.0)
    f.add(1.0, 5.0)
    f.add(0.5, 6.0)
    current = (0.2, 7.0)
    assert not f.acceptable(0.6, 6.5, current)           # worse than (0.5, 6.0) in both
    assert not f.acceptable(0.3, 7.5, current)           # worse than the current point in both
    assert f.acceptable(0.1, 8.0, current)               # less violation than every entry
    assert f.acceptable(2.0, 4.0, current)               # a lower objective than every entry
    assert not f.acceptable(1e5, -1e9, current)          # above theta_max
    f.add(0.4, 4.0)                                      # dominates both entries
    assert f.entries == [(0.4, 4.0)]


def test_an_f_type_step_needs_an_objective_decrease_a_theta_type_one_only_the_filter():
    from sqpglide.collocation.scp_core import Filter, filter_verdict
    f = Filter(theta0=1e-3)
    current = (1e-6, 1.0)
    # the model promises an objective decrease that dominates the violation: f-type
    v = filter_verdict(f, current, (1e-6 * (1 - 1e-3), 1.0 + 1e-9), dq=1e-2, dtheta=0.0)
    assert v.f_type and not v.accepted                   # filter-acceptable, but f went up
    v = filter_verdict(f, current, (2e-6, 1.0 - 5e-3), dq=1e-2, dtheta=0.0)
    assert v.f_type and v.accepted and v.ratio == pytest.approx(0.5) and not v.augment
    # a large violation: theta-type; accepted on the filter alone, and it augments the filter
    current = (1.0, 1.0)
    v = filter_verdict(f, current, (0.5, 1.2), dq=1e-3, dtheta=0.8)
    assert not v.f_type and v.accepted and v.augment and v.ratio == pytest.approx(0.625)


def test_the_filter_and_the_merit_reach_the_same_cstr_optimum_the_filter_in_fewer_steps():
    """The CSTR's first mesh from the mid-box guess: both acceptance rules end at the same KKT
    point; the merit refuses the long steps that raise the violation (IPOPT's first one raises it
    from 0.1 to 7), so it needs several times the filter's subproblems."""
    tr = LGTranscription(cstr_ocp(), np.linspace(0, 1, 11), 4)
    z0 = tr.initial_guess(u_const=[0.6])
    by = {rule: scp_sparse(tr, z0, acceptance=rule, maxiter=300) for rule in ("filter", "merit")}
    assert all(r.success and r.kkt["stationarity"] < 1e-6 for r in by.values())
    assert by["filter"].fun == pytest.approx(by["merit"].fun, rel=1e-7)
    assert np.max(np.abs(by["filter"].x - by["merit"].x)) < 1e-3
    assert 2 * len(by["filter"].history) < len(by["merit"].history)


def test_an_unknown_acceptance_rule_is_refused_by_name():
    with pytest.raises(ValueError, match="acceptance"):
        SCPOptions(acceptance="armijo")


def test_a_result_stopped_above_its_tolerance_says_where_it_stands():
    """The one-line diagnosis of a refinement cut short names the reason and the largest
    interval error against the tolerance."""
    from sqpglide.problems.dubins import GUESS, dubins_ocp
    res = sg.solve_collocation(dubins_ocp(), {"max_refinements": 2}, **GUESS)
    assert not res.converged and res.hp_reason == "refinements"
    assert f"largest interval error {max(res.errors):.1e} > tol 1e-06" in res.diagnosis
