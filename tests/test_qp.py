"""The QP layer: every backend, our own residual check, retries and fallbacks."""
import numpy as np
import pytest
import scipy.sparse as sp

from sqpglide.qp import QPProblem, available, check, solve_qp
from sqpglide.qp import solve as qp_solve


def small_qp():
    P = np.array([[4.0, 1.0], [1.0, 2.0]])
    return QPProblem(P, np.array([1.0, 1.0]), G=np.array([[-1.0, -1.0]]), h=np.array([-1.0]),
                     A=np.array([[1.0, -1.0]]), b=np.array([-0.4]), lb=np.zeros(2), ub=np.full(2, 0.7))


@pytest.mark.parametrize("backend", available())
def test_every_backend_solves_and_passes_the_check(backend):
    qp = small_qp()
    sol = solve_qp(qp, backend, fallback=False)
    assert sol.ok, sol.attempts
    # analytic optimum: x1 - x2 = -0.4 with x1 + x2 >= 1 active -> (0.3, 0.7)
    np.testing.assert_allclose(sol.x, [0.3, 0.7], atol=1e-6)
    r = qp.residuals(sol.x, sol.y, sol.z, sol.z_box)
    assert r["dual_scaled"] < 1e-6 and r["primal_scaled"] < 1e-7


def test_check_rejects_a_wrong_answer():
    qp = small_qp()
    sol = solve_qp(qp, "osqp")

    class Fake:
        x, y, z, z_box, found = sol.x, sol.y, sol.z * 0.5, sol.z_box, True
    ok, res = check(qp, Fake)
    assert not ok and res["dual"] > 1e-3


def test_failed_check_triggers_retry_and_is_recorded(monkeypatch):
    qp = small_qp()
    real = qp_solve.attempt
    calls = []

    def corrupt_first(problem, backend, settings, initvals):
        sol, dt, err = real(problem, backend, settings, initvals)
        calls.append(backend)
        if len(calls) == 1:
            sol.z = sol.z * 0.0 + 10.0          # "solved" with a wrong dual (cf. osqp issue 790)
        return sol, dt, err

    monkeypatch.setattr(qp_solve, "attempt", corrupt_first)
    sol = solve_qp(qp, "osqp")
    assert sol.ok and sol.status == "solved_after_retry"
    assert len(sol.attempts) >= 2 and not sol.attempts[0]["ok"] and sol.attempts[0]["found"]


def test_infeasible_qp_is_not_ok():
    qp = QPProblem(np.eye(1), np.zeros(1), G=np.array([[1.0], [-1.0]]), h=np.array([-1.0, -1.0]))
    sol = solve_qp(qp, "osqp")
    assert not sol.ok


def test_unavailable_backend():
    with pytest.raises(ValueError, match="not available"):
        solve_qp(small_qp(), "nonexistent")


def test_an_attempt_that_passed_its_check_is_returned_before_a_closer_failed_one(monkeypatch):
    """The first attempt fails its check with smaller primal/dual residuals than the retry that
    passes; the passing retry must be what comes back (and ``ok`` be True)."""
    qp = small_qp()
    real_check = qp_solve.check
    calls = []

    def staged_check(problem, sol, tol=qp_solve.CHECK_TOL):
        ok, res = real_check(problem, sol, tol)
        calls.append(ok)
        res = dict(res)
        if len(calls) == 1:          # closer, but rejected for complementarity (far: no polishing)
            res.update(primal_scaled=0.0, dual_scaled=0.0, complementarity_scaled=1.0)
            return False, res
        res.update(primal_scaled=1e-9, dual_scaled=1e-9)
        return True, res

    monkeypatch.setattr(qp_solve, "check", staged_check)
    sol = solve_qp(qp, "osqp", fallback=False)
    assert [a["ok"] for a in sol.attempts] == [False, True]
    assert sol.ok and sol.residuals["primal_scaled"] == 1e-9


def test_quadprog_gets_a_singular_hessian_regularized_and_the_answer_checked_on_the_original():
    """Goldfarb-Idnani needs P positive definite; a PSD P with a zero eigenvalue (what rounding
    can make of a long BFGS run) is retried on P + delta I and checked against the original."""
    v = np.array([1.0, 2.0])
    P = np.outer(v, v)                      # rank one, as rounding left a BFGS matrix of a tank run
    qp = QPProblem(P=P, q=np.array([1.0, -0.3]), A=np.array([[2.0, -1.0]]), b=np.array([0.2]),
                   lb=np.array([-1.0, -2.0]), ub=np.array([np.inf, np.inf]))
    sol = solve_qp(qp, "quadprog", fallback=False)
    ref = solve_qp(qp, "clarabel", fallback=False)
    assert [a["settings"] for a in sol.attempts] == ["tight", "regularized"]
    assert sol.attempts[0]["error"] and sol.ok and ref.ok
    obj = lambda x: 0.5 * x @ P @ x + qp.q @ x
    assert obj(sol.x) == pytest.approx(obj(ref.x), rel=1e-7, abs=1e-9)


def test_rows_every_point_of_the_box_satisfies_are_found_and_leave_the_qp_unchanged():
    from sqpglide.qp import rows_redundant_in_box
    rng = np.random.default_rng(4)
    n = 6
    lb, ub = -np.ones(n), np.ones(n)
    ub[5] = np.inf                                   # a variable unbounded above
    G = rng.standard_normal((8, n))
    G[:, 5] = 0.0
    G[7, 5] = 1.0                                    # the last row reaches the unbounded variable
    reach = np.abs(G[:, :5]).sum(axis=1)             # max of G_i x over the box (|x_j| <= 1)
    h = np.r_[reach[:4] + 0.5, reach[4:7] - 0.5, 10.0]
    red = rows_redundant_in_box(G, h, lb, ub)
    np.testing.assert_array_equal(red, [True] * 4 + [False] * 4)
    # a row that holds only with equality at a vertex is not left out (the margin)
    assert not rows_redundant_in_box(G[:1], reach[:1], lb, ub)[0]
    # the QP's answer is the same with and without the redundant rows
    M = rng.standard_normal((n, n))
    qp = QPProblem(M @ M.T + np.eye(n), rng.standard_normal(n), G=G, h=h, lb=lb, ub=ub)
    full = solve_qp(qp, "clarabel", fallback=False)
    kept = solve_qp(QPProblem(qp.P, qp.q, G=G[~red], h=h[~red], lb=lb, ub=ub), "clarabel", fallback=False)
    assert full.ok and kept.ok
    np.testing.assert_allclose(kept.x, full.x, atol=1e-8)
    np.testing.assert_allclose(full.z[red], 0.0, atol=1e-8)
    np.testing.assert_allclose(kept.z, full.z[~red], atol=1e-7)


def _random_qp(seed: int, n: int = 30):
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    return QPProblem(M @ M.T + 1e-3 * np.eye(n), rng.standard_normal(n), G=rng.standard_normal((10, n)),
                     h=rng.random(10), A=rng.standard_normal((3, n)), b=rng.standard_normal(3),
                     lb=-np.ones(n), ub=np.ones(n))


@pytest.mark.parametrize("seed", [0, 1])
def test_proxqp_through_its_solver_object_answers_as_qpsolvers_one_shot_call(seed):
    """The adapter that caps ProxQP's inner loop poses the same problem: with the same settings
    (an inner cap it never reaches) the same optimum cold and warm (x given, the multipliers at
    zero).  (Not bit for bit: ProxQP does not repeat its own last bits, docs/runs.md.)"""
    import qpsolvers

    from sqpglide.qp.backends import spec
    from sqpglide.qp.proxqp_backend import solve_proxqp
    qp = _random_qp(seed)
    posed = qpsolvers.Problem(qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub)
    sett = {k: v for k, v in spec("proxqp")["settings"].items()
            if k not in ("max_iter_in", "preconditioner_max_iter", "nb_iterative_refinement")}
    ours = solve_proxqp(posed, None, **sett, max_iter_in=1500)
    theirs = qpsolvers.solve_problem(posed, solver="proxqp", **sett)
    assert ours.found and theirs.found
    for key in ("x", "y", "z", "z_box"):
        assert np.allclose(getattr(ours, key), getattr(theirs, key), atol=1e-8), key
    warm = solve_proxqp(posed, np.random.default_rng(seed).standard_normal(qp.n) * 0.1, **sett)
    assert warm.found and np.allclose(warm.x, ours.x, atol=1e-8)


@pytest.mark.parametrize("backend", ["clarabel", "daqp", "osqp", "piqp", "quadprog"])
def test_a_backend_of_the_chain_repeats_its_answer_bit_for_bit_wherever_the_arrays_lie(backend):
    """The same QP, warm-started, from copies at other addresses (the heap moved between calls):
    one answer.  (ProxQP gave two answers to such a sequence, and comes last in the fallback
    chain: docs/runs.md.)"""
    from sqpglide.qp.backends import FALLBACKS
    repeatable = {"clarabel", "daqp", "osqp", "piqp", "quadprog"}
    assert FALLBACKS[-1] == "proxqp" and set(FALLBACKS[:-1]) <= repeatable
    qp = _random_qp(4, n=60)
    x0 = np.random.default_rng(4).standard_normal(qp.n) * 0.1
    answers, keep = set(), []
    for r in range(12):
        keep.append(np.zeros(1 + 7 * r))                  # other addresses for the next copies
        posed = QPProblem(*(None if v is None else np.array(v) for v in
                            (qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub)))
        sol = solve_qp(posed, backend, initvals=x0.copy(), fallback=False)
        assert sol.ok, sol.attempts
        answers.add((sol.x.tobytes(), sol.z.tobytes(), sol.y.tobytes(), sol.z_box.tobytes()))
    assert len(answers) == 1


def test_aligned_copies_start_at_the_alignment_and_equal_the_original():
    import scipy.sparse as sp

    from sqpglide.qp.aligned import ALIGN, aligned
    a = np.arange(12.0).reshape(3, 4)[:, 1:]
    b = aligned(a)
    assert b.ctypes.data % ALIGN == 0 and np.array_equal(a, b) and b.flags.c_contiguous
    m = aligned(sp.random(20, 10, density=0.3, random_state=0, format="csr"))
    assert m.format == "csc" and all(v.ctypes.data % ALIGN == 0 for v in (m.data, m.indices, m.indptr))
    assert (m != sp.random(20, 10, density=0.3, random_state=0, format="csr")).nnz == 0
    assert aligned(None) is None


def test_proxqp_honours_its_inner_and_outer_caps_and_refuses_an_unknown_setting():
    import qpsolvers

    from sqpglide.qp.proxqp_backend import solve_proxqp
    qp = _random_qp(3)
    posed = qpsolvers.Problem(qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub)
    capped = solve_proxqp(posed, eps_abs=1e-14, eps_rel=0.0, max_iter=3, max_iter_in=2)
    assert not capped.found and capped.extras["info"].iter_ext <= 3 and capped.extras["info"].iter <= 3 * 2
    with pytest.raises(ValueError, match="max_iter_inn"):
        solve_proxqp(posed, max_iter_inn=5)


def test_every_shipped_backend_caps_its_iterations():
    """Each backend entry bounds the work of every loop the backend has by a count (the fallback
    chain's time budget is only a safety net above them)."""
    from sqpglide.qp.backends import BACKENDS
    caps = {"osqp": ("max_iter",), "clarabel": ("max_iter",), "proxqp": ("max_iter", "max_iter_in"),
            "piqp": ("max_iter",), "daqp": ("iter_limit",), "scs": ("max_iters",)}
    for name, keys in caps.items():
        assert all(key in BACKENDS[name]["settings"] for key in keys), name
    # quadprog (a finite active-set method) and HiGHS (its own simplex/IPM limits) need none
    assert set(BACKENDS) - set(caps) <= {"quadprog", "highs", "qpalm"}


def test_the_attempts_on_one_qp_stop_at_the_budget_and_say_so(monkeypatch):
    """A first attempt that fails its check and spends the budget: the retry and the fallbacks are
    not tried, each is recorded with the reason, and the QP is not ok."""
    qp = small_qp()
    real = qp_solve.attempt

    def slow_and_wrong(problem, backend, settings, initvals):
        sol, dt, err = real(problem, backend, settings, initvals)
        sol.z = sol.z * 0.0 + 10.0
        return sol, 5.0, err                       # as if it had taken 5 s
    monkeypatch.setattr(qp_solve, "attempt", slow_and_wrong)
    sol = solve_qp(qp, "osqp", budget=4.0)
    assert not sol.ok and len(sol.attempts) >= 3 and sol.status == "budget"
    assert sol.attempts[0]["time"] == 5.0 and not sol.attempts[0]["ok"]
    assert all(a["error"].startswith("budget") and a["time"] == 0.0 for a in sol.attempts[1:])


def _write_mat(path, P, q, r, C, cl, cu, lb, ub):
    """A QP in the Maros-Meszaros .mat form: A = [C; I], 1e20 for infinity."""
    import scipy.io as sio
    import scipy.sparse as sp
    n = len(q)
    big = lambda v: np.where(np.isinf(v), np.sign(v) * 1e20, v)
    A = sp.vstack([sp.csc_matrix(np.atleast_2d(C)), sp.identity(n)], format="csc")
    sio.savemat(path, {"P": sp.csc_matrix(P), "q": np.reshape(q, (-1, 1)), "r": np.array([[r]]), "A": A,
                       "l": big(np.concatenate([cl, lb])).reshape(-1, 1),
                       "u": big(np.concatenate([cu, ub])).reshape(-1, 1), "n": np.array([[n]]),
                       "m": np.array([[A.shape[0]]])})


# Three problems of the set, stated from their definitions (Hock and Schittkowski), with their optima
MM_PROBLEMS = {
    # HS21: 0.01 x1^2 + x2^2 - 100, 10 x1 - x2 >= 10, 2 <= x1 <= 50, -50 <= x2 <= 50
    "HS21": (np.diag([0.02, 2.0]), [0.0, 0.0], -100.0, [[10.0, -1.0]], [10.0], [np.inf], [2.0, -50.0],
             [50.0, 50.0], -99.96),
    # HS35: 9 - 8x1 - 6x2 - 4x3 + 2x1^2 + 2x2^2 + x3^2 + 2x1x2 + 2x1x3, x1 + x2 + 2x3 <= 3, x >= 0
    "HS35": ([[4.0, 2.0, 2.0], [2.0, 4.0, 0.0], [2.0, 0.0, 2.0]], [-8.0, -6.0, -4.0], 9.0, [[1.0, 1.0, 2.0]],
             [-np.inf], [3.0], [0.0] * 3, [np.inf] * 3, 1.0 / 9.0),
    # HS51: (x1 - x2)^2 + (x2 + x3 - 2)^2 + (x4 - 1)^2 + (x5 - 1)^2 with three equalities
    "HS51": ([[2, -2, 0, 0, 0], [-2, 4, 2, 0, 0], [0, 2, 2, 0, 0], [0, 0, 0, 2, 0], [0, 0, 0, 0, 2]],
             [0.0, -4.0, -4.0, -2.0, -2.0], 6.0,
             [[1, 3, 0, 0, 0], [0, 0, 1, 1, -2], [0, 1, 0, 0, -1]], [4.0, 0.0, 0.0], [4.0, 0.0, 0.0],
             [-np.inf] * 5, [np.inf] * 5, 0.0),
}


@pytest.mark.parametrize("name", sorted(MM_PROBLEMS))
def test_a_maros_meszaros_file_is_read_into_our_form_and_solved_to_its_optimum(tmp_path, name):
    from sqpglide.qp.maros_meszaros import load_mat, objective
    *data, optimum = MM_PROBLEMS[name]
    _write_mat(tmp_path / f"{name}.mat", *[np.asarray(v, dtype=float) if i != 2 else v
                                           for i, v in enumerate(data)])
    problem, r = load_mat(tmp_path / f"{name}.mat")
    n_eq = 0 if problem.A is None else problem.A.shape[0]
    assert n_eq == (3 if name == "HS51" else 0) and np.all(problem.lb <= problem.ub)
    sol = solve_qp(problem, "clarabel")
    assert sol.ok and abs(objective(problem, sol.x, r) - optimum) <= 1e-6 * (1 + abs(optimum))
    with pytest.raises(ValueError, match="not a QP in the Maros-Meszaros"):
        (tmp_path / "bad.mat").write_text("x")
        load_mat(tmp_path / "bad.mat")


def test_backends_print_nothing_through_python_or_the_c_streams(capfd):
    """OSQP's polishing note ("Polishing not needed ...") goes through Python's sys.stdout, as in
    a notebook or under redirect_stdout: a solve with disp off prints nothing on either stream."""
    import contextlib
    import io

    import sqpglide as sg
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        res = sg.minimize(lambda x: (x[0] - 1) ** 2 + (x[1] + 0.5) ** 2, [3.0, 3.0], qp_solver="osqp",
                          constraints=[{"type": "ineq", "fun": lambda x: 5 - x[0] - x[1]}])
    assert res.success and buf.getvalue() == ""
    res = sg.minimize(lambda x: (x[0] - 1) ** 2 + (x[1] + 0.5) ** 2, [3.0, 3.0], qp_solver="osqp",
                      constraints=[{"type": "ineq", "fun": lambda x: 5 - x[0] - x[1]}])
    out, err = capfd.readouterr()             # Python's streams and the file descriptors
    assert res.success and (out, err) == ("", "")


def test_ldl_inertia_is_that_of_the_eigenvalues():
    """The signs of qdldl's D are those of the eigenvalues (Sylvester), for definite, indefinite
    and KKT matrices; the reduced-Hessian test agrees with the eigenvalues of Z'HZ."""
    from scipy.linalg import null_space
    from sqpglide.qp.ldl import kkt_matrix, ldl, positive_definite_sparse, reduced_positive_definite
    rng = np.random.default_rng(7)
    for trial in range(20):
        n, m = 12, 4
        H = rng.standard_normal((n, n))
        H = H + H.T + rng.uniform(-3.0, 6.0) * np.eye(n)
        A = rng.standard_normal((m, n))
        w = np.linalg.eigvalsh(H)
        assert ldl(H).inertia == (int(np.sum(w > 0)), int(np.sum(w < 0)), 0)
        assert positive_definite_sparse(sp.csc_matrix(H)) == bool(w[0] > 0)
        wk = np.linalg.eigvalsh(kkt_matrix(H, A).toarray())
        assert ldl(kkt_matrix(H, A)).inertia == (int(np.sum(wk > 0)), int(np.sum(wk < 0)), 0)
        Z = null_space(A)
        ok, _ = reduced_positive_definite(H, A)
        assert ok == bool(np.linalg.eigvalsh(Z.T @ H @ Z)[0] > 0), trial


def test_the_kkt_system_on_a_working_set_gives_the_backends_answer():
    """A convex QP with inequality rows and bounds: solved by Clarabel, then on the KKT system of
    its active rows (found from Clarabel's multipliers): the same x and multipliers, and the check
    passes on the whole QP; with a row of the working set left out the check refuses the
    answer."""
    from sqpglide.qp.ldl import WorkingSet, solve_on_working_set_kkt
    rng = np.random.default_rng(3)
    n = 8
    M = rng.standard_normal((n, n))
    P = M @ M.T + np.eye(n)
    q = rng.standard_normal(n) * 5
    x_in = rng.uniform(-0.1, 0.1, n)                 # a point inside everything: a feasible QP
    G, A = rng.standard_normal((4, n)), rng.standard_normal((2, n))
    h, b = G @ x_in + rng.uniform(0.0, 0.2, 4), A @ x_in
    lb, ub = -0.3 * np.ones(n), 0.3 * np.ones(n)
    problem = QPProblem(P=P, q=q, G=G, h=h, A=A, b=b, lb=lb, ub=ub)
    ref = solve_qp(problem, "clarabel")
    assert ref.ok
    ws = WorkingSet(np.flatnonzero(ref.z > 1e-7), np.flatnonzero(ref.z_box < -1e-7),
                    np.flatnonzero(ref.z_box > 1e-7))
    assert ws.ineq.size + ws.low.size + ws.high.size > 0
    sol = solve_on_working_set_kkt(problem, ws)
    assert sol.ok and sol.backend == "ldl"
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-6)
    np.testing.assert_allclose(sol.z_box, ref.z_box, atol=1e-5)
    if ws.low.size:
        fewer = WorkingSet(ws.ineq, ws.low[:-1], ws.high)
    elif ws.high.size:
        fewer = WorkingSet(ws.ineq, ws.low, ws.high[:-1])
    else:
        fewer = WorkingSet(ws.ineq[:-1], ws.low, ws.high)
    assert not solve_on_working_set_kkt(problem, fewer).ok


def test_a_near_miss_is_polished_on_its_active_rows_instead_of_handed_on(monkeypatch):
    """OSQP stopped early (a loose eps, no polishing of its own) misses our check by a little on
    a bounded QP: the answer is polished on the rows it holds and passes, with no retry and no
    fallback backend; Clarabel's answer is the same."""
    rng = np.random.default_rng(11)
    n = 20
    M = rng.standard_normal((n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    qp = QPProblem(P=P, q=rng.standard_normal(n) * 10, A=rng.standard_normal((3, n)), b=np.zeros(3),
                   lb=-np.ones(n), ub=np.ones(n))
    loose = {"eps_abs": 1e-5, "eps_rel": 1e-5, "polishing": False}
    sol = solve_qp(qp, "osqp", settings=loose)
    labels = [a["settings"] for a in sol.attempts]
    assert labels == ["tight", "polished"], labels
    assert not sol.attempts[0]["ok"] and sol.ok and sol.status == "solved_after_retry"
    ref = solve_qp(qp, "clarabel")
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-7)


def test_an_equality_only_qp_is_polished_whatever_the_miss():
    """Equality rows only: the KKT system is the exact answer, so even an answer far off (OSQP
    stopped at eps 1e-2) is polished into the solution of the linear system."""
    rng = np.random.default_rng(4)
    n = 15
    M = rng.standard_normal((n, n))
    P, q = M @ M.T + np.eye(n), rng.standard_normal(n)
    A, b = rng.standard_normal((4, n)), rng.standard_normal(4)
    qp = QPProblem(P=P, q=q, A=A, b=b)
    sol = solve_qp(qp, "osqp", settings={"eps_abs": 1e-2, "eps_rel": 1e-2, "polishing": False})
    assert [a["settings"] for a in sol.attempts] == ["tight", "polished"]
    assert sol.attempts[0]["residuals"]["dual_scaled"] > 1e3 * 1e-7       # far beyond a near miss
    K = np.block([[P, A.T], [A, np.zeros((4, 4))]])
    xy = np.linalg.solve(K, np.concatenate([-q, b]))
    assert sol.ok
    np.testing.assert_allclose(sol.x, xy[:n], atol=1e-10)
    np.testing.assert_allclose(sol.y, xy[n:], atol=1e-9)
