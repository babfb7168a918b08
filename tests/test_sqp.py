"""The SQP: known optima, backends, derivatives, history, and every error path."""
import math

import numpy as np
import pytest
from scipy.optimize import Bounds

import sqpglide as sg
from sqpglide.problems import PROBLEMS, get, tank


def solved(p, r, ftol=1e-5):
    return r.success and r.maxcv < 1e-5 and abs(r.fun - p.f_opt) <= ftol * max(1.0, abs(p.f_opt))


@pytest.mark.parametrize("volume", [0.5, 1.0, 10.0])
def test_tank_analytic_optimum(volume):
    p = tank(volume)
    r = sg.minimize(**p.kwargs())
    R = (volume / (2 * math.pi)) ** (1 / 3)
    assert r.success
    assert r.x[0] == pytest.approx(R, rel=1e-5)               # R* = (V/2pi)^(1/3)
    assert r.x[1] == pytest.approx((4 * volume / math.pi) ** (1 / 3), rel=1e-5)   # H* = (4V/pi)^(1/3)
    assert r.fun == pytest.approx(6 * math.pi * R * R, rel=1e-6)   # within feas_tol
    # thesis Lagrangian L = A + lambda (pi R^2 H - V): lambda* = -2/R*; ours: grad f = J' l_eq
    assert -r.multipliers["eq"][0] == pytest.approx(-2 / R, rel=1e-4)


@pytest.mark.parametrize("p", PROBLEMS, ids=lambda p: p.name)
def test_known_optimum(p):
    r = sg.minimize(**p.kwargs())
    assert solved(p, r), (r.message, r.fun, p.f_opt)
    if p.x_opt is not None:
        np.testing.assert_allclose(r.x, p.x_opt, atol=2e-3 * max(1.0, np.max(np.abs(p.x_opt))))


@pytest.mark.parametrize("name", ["hs071", "hs043", "hs035", "hs014", "tank"])
@pytest.mark.parametrize("backend", ["osqp", "clarabel", "daqp", "proxqp", "quadprog"])
def test_same_optimum_from_every_backend(name, backend):
    p = get(name)
    r = sg.minimize(**p.kwargs(), qp_solver=backend, options={"qp_fallback": False})
    assert solved(p, r), (backend, r.message)
    ref = sg.minimize(**p.kwargs(), qp_solver="osqp")
    np.testing.assert_allclose(r.x, ref.x, atol=1e-4)


def _rosen(x):
    return float(np.sum(100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2))


def _rosen_grad(x):
    g = np.zeros_like(x)
    g[:-1] += -400 * x[:-1] * (x[1:] - x[:-1] ** 2) - 2 * (1 - x[:-1])
    g[1:] += 200 * (x[1:] - x[:-1] ** 2)
    return g


def test_finite_differences_match_analytic_gradients():
    from sqpglide.sqp.nlp import build_nlp
    cons = [{"type": "ineq", "fun": lambda x: np.array([1 - x @ x, x[0] - x[1] ** 3])}]
    x = np.array([0.3, -0.2, 0.5, 0.1])
    for fd, tol in (("forward", 1e-6), ("central", 1e-9)):
        nlp, _ = build_nlp(_rosen, x, None, None, cons, (), {"fd": fd})
        g, Je, Ji = nlp.derivatives(x)
        np.testing.assert_allclose(g, _rosen_grad(x), rtol=tol * 100, atol=tol * 100)
        Jexact = np.array([-2 * x, [1, -3 * x[1] ** 2, 0, 0]])
        np.testing.assert_allclose(Ji, Jexact, atol=tol * 10)
        assert Je.shape == (0, 4)


def test_analytic_and_fd_runs_agree():
    cons = [{"type": "ineq", "fun": lambda x: 1.5 - x @ x, "jac": lambda x: -2 * x}]
    x0 = np.full(5, -0.5)
    ra = sg.minimize(_rosen, x0, jac=_rosen_grad, constraints=cons)
    rf = sg.minimize(_rosen, x0, constraints=cons)
    rt = sg.minimize(lambda x: (_rosen(x), _rosen_grad(x)), x0, jac=True, constraints=cons)
    assert ra.success and rf.success and rt.success
    np.testing.assert_allclose(ra.x, rf.x, atol=1e-5)
    np.testing.assert_allclose(ra.x, rt.x, atol=1e-8)
    assert rf.nfev > ra.nfev


def test_batched_evaluator_is_used_and_agrees():
    calls = []
    c1 = lambda x: x[0] * x[1] - 1.0
    def batch(X):
        calls.append(X.shape)
        F = np.array([_rosen(x) for x in X])
        return F, np.zeros((len(X), 0)), np.array([[c1(x)] for x in X])
    x0 = np.array([2.0, 2.0, 1.0])
    cons = [{"type": "ineq", "fun": c1}]
    rb = sg.minimize(_rosen, x0, constraints=cons, options={"batch": batch})
    rs = sg.minimize(_rosen, x0, constraints=cons)
    assert rb.success and rs.success
    assert calls and all(shape == (3, 3) for shape in calls)       # n perturbed points per call
    np.testing.assert_allclose(rb.x, rs.x, atol=1e-6)


def test_history_records_and_display(capsys):
    p = get("hs071")
    r = sg.minimize(**p.kwargs(), options={"disp": True})
    out = capsys.readouterr().out
    assert "merit" in out and "Optimization terminated successfully" in out
    h = r.history
    assert len(h) >= r.nit
    keys = {"f", "cv", "stationarity", "complementarity", "step", "merit", "penalty", "d_norm",
            "active", "damping", "qp_status", "qp_time", "qp_backend", "qp_iterations", "qp_residual"}
    assert keys <= set(h[0])
    assert h[-1]["f"] == pytest.approx(r.fun)
    assert h[-1]["kkt"] <= 1e-6 and h[0]["kkt"] > 1e-3
    assert all(0 < rec["damping"] <= 1 for rec in h)
    assert all(rec["qp_residual"] <= 1e-7 for rec in h)          # every QP answer passed our check
    assert r.kkt["stationarity"] <= 1e-6


def test_elastic_qp_on_inconsistent_linearization():
    # at x0 = 0 the linearization of x^2 - 1 = 0 reads -1 = 0: inconsistent
    con = {"type": "eq", "fun": lambda x: x[0] ** 2 - 1, "jac": lambda x: np.array([[2 * x[0]]])}
    r = sg.minimize(lambda x: x[0], [0.0], constraints=[con])
    assert r.history[0]["elastic"]
    assert r.success and r.x[0] == pytest.approx(-1.0, abs=1e-6)


def test_infeasible_problem_is_reported():
    r = sg.minimize(lambda x: x[0] ** 2, [1.0], constraints=[{"type": "eq", "fun": lambda x: x[0] ** 2 + 1}],
                    options={"maxiter": 50})
    assert not r.success
    assert r.maxcv >= 1.0 - 1e-9


def test_iteration_limit():
    r = sg.minimize(_rosen, np.full(6, -1.0), options={"maxiter": 3})
    assert not r.success and r.status == 1 and "Iteration limit" in r.message


def test_callback_and_stop():
    seen = []
    r = sg.minimize(_rosen, np.zeros(3), callback=lambda xk: seen.append(xk.copy()))
    assert r.success and len(seen) == r.nit
    r2 = sg.minimize(_rosen, np.zeros(3), callback=lambda xk: True)
    assert r2.status == 6 and not r2.success
    got = []
    sg.minimize(_rosen, np.zeros(3), callback=lambda intermediate_result: got.append(intermediate_result.fun))
    assert got and got[-1] < got[0]


def test_bounds_conventions():
    f = lambda x: (x[0] - 3) ** 2 + (x[1] + 1) ** 2
    r1 = sg.minimize(f, [0.0, 0.0], bounds=[(None, 1.0), (0.0, None)])
    r2 = sg.minimize(f, [0.0, 0.0], bounds=Bounds([-np.inf, 0.0], [1.0, np.inf]))
    for r in (r1, r2):
        assert r.success
        np.testing.assert_allclose(r.x, [1.0, 0.0], atol=1e-8)
        assert r.multipliers["upper"][0] == pytest.approx(4.0, rel=1e-6)   # df/dx0 = -4 at x0 = 1
        assert r.multipliers["lower"][1] == pytest.approx(2.0, rel=1e-6)
    r3 = sg.minimize(f, [5.0, -5.0], bounds=[(None, 1.0), (0.0, None)])   # x0 outside: projected
    assert r3.success and r3.x[0] == pytest.approx(1.0)


@pytest.mark.parametrize("kwargs, msg", [
    (dict(constraints=[{"type": "bogus", "fun": lambda x: x[0]}]), "unknown constraint type"),
    (dict(constraints=[{"type": "eq"}]), "'fun' must be callable"),
    (dict(constraints=[{"type": "eq", "fun": lambda x: x[0], "hess": None}]), "unknown key"),
    (dict(constraints=[{"type": "eq", "fun": lambda x: np.nan}]), "non-finite value at x0"),
    (dict(constraints=["x >= 0"]), "expected a dict"),
    (dict(bounds=[(0, 1)]), "got 1 pairs for 2 variables"),
    (dict(bounds=[(0, 1), (2, 1)]), "lower bound 2.0 above upper bound"),
    (dict(bounds=[(0, 1), 5]), "expected a \\(lo, hi\\) pair"),
    (dict(x0=[np.nan, 0.0]), "x0: contains non-finite"),
    (dict(x0=np.zeros((2, 2))), "x0: must be one-dimensional"),
    (dict(fun=lambda x: np.inf), "fun: non-finite value at x0"),
    (dict(fun=lambda x: x), "fun: must return a scalar"),
    (dict(jac=lambda x: np.zeros(3)), "jac: must return shape"),
    (dict(jac="exact"), "jac: expected"),
    (dict(options={"maxiters": 3}), "unknown option"),
    (dict(qp_solver="no_such_qp"), "is not available"),
    (dict(fun="f"), "fun: must be callable"),
])
def test_invalid_inputs_raise_value_error(kwargs, msg):
    args = dict(fun=lambda x: float(x @ x), x0=np.array([1.0, 2.0]))
    args.update(kwargs)
    with pytest.raises(ValueError, match=msg):
        sg.minimize(**args)


def test_a_callback_raising_stopiteration_stops_cleanly_with_its_own_status():
    calls = []

    def cb(xk):
        calls.append(xk.copy())
        if len(calls) == 2:
            raise StopIteration
    r = sg.minimize(_rosen, np.zeros(3), callback=cb)
    assert r.status == 7 and not r.success and "StopIteration" in r.message
    assert len(calls) == 2 and np.array_equal(r.x, calls[-1])


@pytest.mark.parametrize("name", ["hs071", "hs043", "hs035", "hs014", "tank"])
@pytest.mark.parametrize("backend", ["clarabel", "osqp", "daqp", "quadprog"])
def test_sparse_jacobians_and_qps_give_the_dense_optimum(name, backend):
    """options['sparse']: Jacobians and QPs in CSC form (dense-only backends get them dense)."""
    p = get(name)
    dense = sg.minimize(**p.kwargs(), qp_solver=backend, options={"qp_fallback": False})
    r = sg.minimize(**p.kwargs(), qp_solver=backend, options={"qp_fallback": False, "sparse": True})
    assert solved(p, r), (backend, r.message)
    np.testing.assert_allclose(r.x, dense.x, atol=1e-6)
    assert abs(r.nit - dense.nit) <= 2


def test_a_sparse_constraint_jacobian_is_taken_as_it_is():
    import scipy.sparse as sparse
    seen = []

    def jac(x):
        J = sparse.csr_matrix(np.array([[2 * x[0], 2 * x[1], 0.0]]))
        seen.append(J)
        return J
    con = {"type": "eq", "fun": lambda x: np.array([x[0] ** 2 + x[1] ** 2 - 1.0]), "jac": jac}
    r = sg.minimize(lambda x: x[0] + x[1] + x[2] ** 2, np.array([1.0, 0.5, 1.0]), constraints=[con])
    assert r.success and seen
    np.testing.assert_allclose(r.x, [-np.sqrt(0.5), -np.sqrt(0.5), 0.0], atol=1e-5)


@pytest.mark.parametrize("theta", [0.3, 1.4])
def test_second_order_corrections_take_the_full_step_on_powells_maratos_example(theta):
    """min 2(x1^2 + x2^2 - 1) - x1 on the unit circle (optimum (1, 0)), from a point of the
    circle: the QP step leaves the circle, the L1 merit rejects it (the Maratos effect) and
    without corrections the steps are cut.  The corrections take the full step; from
    theta = 1.4 one correction leaves too much violation and a second one is needed."""
    x0 = np.array([np.cos(theta), np.sin(theta)])
    f = lambda x: 2 * (x[0] ** 2 + x[1] ** 2 - 1) - x[0]
    circle = {"type": "eq", "fun": lambda x: x[0] ** 2 + x[1] ** 2 - 1}
    with_soc = sg.minimize(f, x0, constraints=[circle], qp_solver="clarabel")
    without = sg.minimize(f, x0, constraints=[circle], qp_solver="clarabel", options={"soc": False})
    for r in (with_soc, without):
        assert r.success
        np.testing.assert_allclose(r.x, [1.0, 0.0], atol=1e-5)
    first = with_soc.history[0]
    assert first["soc"] and first["step"] > 0.8
    assert first["soc_rounds"] == (1 if theta < 1 else 2)
    assert without.history[0]["step"] < 0.2
    assert with_soc.nit < without.nit


def test_penalty_weights_keep_a_floor_relative_to_the_largest():
    """A constraint with a zero multiplier keeps a weight: otherwise violating it is free."""
    from sqpglide.sqp.merit import PENALTY_FLOOR, update_penalty
    mu = update_penalty(None, np.array([0.0, 50.0, -200.0]))
    assert mu[0] == pytest.approx(PENALTY_FLOOR * 200.0)
    np.testing.assert_allclose(mu[1:], [50.0, 200.0])
    mu = update_penalty(mu, np.array([0.0, 10.0, 1.0]))       # Powell's average lets them fall
    np.testing.assert_allclose(mu, [max(1.0, 0.01 * 100.5), 30.0, 100.5])


@pytest.mark.parametrize("backend", ["clarabel", "piqp"])
def test_a_constant_satisfied_row_gets_a_zero_multiplier_and_leaves_the_penalty_alone(backend):
    """min (x1 - 1)^2 + (x2 - 2)^2 on x1 + x2 <= 2, with a second row that is 0 >= 0 everywhere
    (a path constraint on its bound at a fixed initial state): optimum (0.5, 1.5), multipliers
    (1, 0).  Left in the QP as 0'd >= 0, the row took an arbitrary multiplier from Clarabel
    (1.16 here), which the penalty floor spread to every weight of the merit."""
    cons = [{"type": "ineq", "fun": lambda x: np.array([2.0 - x[0] - x[1], 0.0]),
             "jac": lambda x: np.array([[-1.0, -1.0], [0.0, 0.0]])}]
    r = sg.minimize(lambda x: (x[0] - 1.0) ** 2 + (x[1] - 2.0) ** 2, np.zeros(2),
                    jac=lambda x: np.array([2.0 * (x[0] - 1.0), 2.0 * (x[1] - 2.0)]), constraints=cons,
                    qp_solver=backend)
    assert r.success
    np.testing.assert_allclose(r.x, [0.5, 1.5], atol=1e-7)
    assert r.multipliers["ineq"][0] == pytest.approx(1.0, abs=1e-6)
    assert abs(r.multipliers["ineq"][1]) <= 1e-8
    assert max(h["penalty"] for h in r.history) <= 2.0 + 1e-6


def test_an_indefinite_hessian_is_convexified_along_the_constraints_not_clipped():
    """min -x1^2 + 3 x2^2 on x1 + x2 = 1 (optimum (1.5, -0.5)): the Hessian diag(-2, 6) is
    indefinite, the reduced one (4 along the line) is not.  B + rho A'A keeps the reduced
    Hessian, so the exact Hessian takes Newton's step; clipping the eigenvalues (diag(2, 6))
    doubles the reduced curvature and the SQP converges linearly with rate 1/2.  On the working
    set's KKT system ("inertia") the step is Newton's too, without any convex matrix."""
    f = lambda x: -x[0] ** 2 + 3 * x[1] ** 2
    line = {"type": "eq", "fun": lambda x: x[0] + x[1] - 1}
    runs = {c: sg.minimize(f, np.array([0.0, 1.0]), constraints=[line], qp_solver="clarabel",
                           options={"hessian": "fd", "convexify": c})
            for c in ("augmented", "eigen", "inertia")}
    for r in runs.values():
        assert r.success
        np.testing.assert_allclose(r.x, [1.5, -0.5], atol=1e-5)
    assert runs["augmented"].nit <= 2 < 10 < runs["eigen"].nit
    assert {h["convexification"] for h in runs["augmented"].history} == {"augmented"}
    assert runs["augmented"].history[0]["rho_augmented"] > 0
    assert runs["inertia"].nit <= 2
    assert {h["convexification"] for h in runs["inertia"].history} == {"inertia"}
    assert runs["inertia"].history[0]["hessian_shift"] == 0.0     # the reduced Hessian is convex
    with pytest.raises(ValueError, match="convexify"):
        sg.minimize(f, np.array([0.0, 1.0]), constraints=[line], options={"convexify": "clip"})


def test_a_vanishing_step_is_no_optimum_where_the_multipliers_say_otherwise():
    """A Hessian of 1e20 I shrinks every QP step below working precision; the SQP used to take
    that for convergence at any point.  It now stops with status 8 unless x is stationary."""
    f = lambda x: (x[0] - 1.0) ** 2 + (x[1] + 2.0) ** 2
    line = {"type": "eq", "fun": lambda x: x[0] - x[1] - 3.0}
    r = sg.minimize(f, np.array([3.0, 0.0]), constraints=[line], qp_solver="clarabel",
                    options={"hessian_init": 1e20 * np.eye(2)})
    assert not r.success and r.status == 8
    good = sg.minimize(f, np.array([3.0, 0.0]), constraints=[line], qp_solver="clarabel")
    assert good.success and good.x == pytest.approx([1.0, -2.0], abs=1e-6)


def test_disp_prints_every_row_of_the_history_also_of_a_failed_line_search(capsys):
    """A gradient of the wrong sign: every step goes uphill, the line search fails, the Hessian is
    reset once, it fails again (Status.NO_STEP).  Each of those rows is in the history and, with
    disp, printed (two exits used to append to the history without printing)."""
    from sqpglide.errors import Status
    from sqpglide.sqp.history import HEADER
    r = sg.minimize(lambda x: float(x @ x), np.array([1.0, -2.0]), jac=lambda x: -2.0 * x,
                    qp_solver="clarabel", options={"disp": True})
    assert r.status == Status.NO_STEP and not r.success and len(r.history) == 2
    lines = capsys.readouterr().out.splitlines()
    rows = [line for line in lines[lines.index(HEADER) + 1:] if line[:4].strip().isdigit()]
    assert len(rows) == len(r.history)
    assert [int(row.split()[0]) for row in rows] == [h["iter"] for h in r.history]
