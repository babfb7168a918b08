"""The limited-memory BFGS (``hessian="lbfgs"``): its product form is the BFGS matrix of its
pairs, its lifted QP has the dense QP's answer, and minimize reaches known optima with it."""
import numpy as np
import pytest
import scipy.sparse as sp

import sqpglide as sg
from sqpglide.qp import QPProblem, solve_qp
from sqpglide.sqp.bfgs import damped_bfgs
from sqpglide.sqp.lbfgs import LimitedMemoryBFGS, lifted_problem, pairs_to_factors
from sqpglide.sqp.hessian import CurvatureStep


def _pairs(n, k, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < k:
        s = rng.standard_normal(n)
        y = s + 0.4 * rng.standard_normal(n)
        if s @ y > 0:
            out.append((s, y))
    return out


def test_the_product_form_is_the_bfgs_matrix_of_its_pairs():
    n, sigma = 12, 1.7
    pairs = _pairs(n, 5)
    B = pairs_to_factors(sigma, pairs)
    D = sigma * np.eye(n)
    for s, y in pairs:
        D, theta = damped_bfgs(D, s, y, threshold=0.0)        # undamped: theta = 1
        assert theta == 1.0
    np.testing.assert_allclose(B.toarray(), D, rtol=0, atol=1e-12 * np.abs(D).max())
    v = np.arange(n, dtype=float)
    np.testing.assert_allclose(B @ v, D @ v, atol=1e-11)
    assert float(v @ B @ v) == pytest.approx(float(v @ D @ v), rel=1e-12)
    s, y = pairs[-1]
    np.testing.assert_allclose(B @ s, y, atol=1e-11)          # the newest secant condition


def test_the_lifted_qp_and_its_elastic_form_have_the_dense_answers():
    """The QP over (d, tau) with its extra rows gives the dense QP's d and multipliers, with a
    Hessian whose nonzeros grow as n (2m + 1) + m^2, not n^2."""
    n = 40
    B = pairs_to_factors(0.8, _pairs(n, 6, seed=2))
    D = B.toarray()
    rng = np.random.default_rng(5)
    q, A, G = rng.standard_normal(n), rng.standard_normal((3, n)), rng.standard_normal((4, n))
    base = dict(q=q, A=A, b=np.zeros(3), G=G, h=np.full(4, 0.1), lb=-np.ones(n), ub=np.ones(n))
    dense = solve_qp(QPProblem(P=D, **base), "clarabel")
    lifted = lifted_problem(B, QPProblem(P=np.zeros((n, n)), **base))
    sol = solve_qp(lifted, "clarabel")
    assert dense.ok and sol.ok
    np.testing.assert_allclose(sol.x[:n], dense.x, atol=1e-7)
    np.testing.assert_allclose(sol.y[:3], dense.y, atol=1e-6)
    np.testing.assert_allclose(sol.z, dense.z, atol=1e-6)
    assert sp.csc_matrix(lifted.P).nnz <= n * (2 * 6 + 1) + 6 ** 2
    # the elastic QP: the same Hessian on d, slacks after it, tau last
    from sqpglide.sqp.subproblem import elastic_qp
    el_dense = elastic_qp(D, q, np.full(3, 0.5), A, np.full(4, -0.2), -G, -np.ones(n), np.ones(n), 10.0)
    el_lift = elastic_qp(B, q, np.full(3, 0.5), A, np.full(4, -0.2), -G, -np.ones(n), np.ones(n), 10.0)
    a, b = solve_qp(el_dense, "clarabel"), solve_qp(el_lift, "clarabel")
    assert a.ok and b.ok
    np.testing.assert_allclose(b.x[:el_dense.n], a.x, atol=1e-6)


def test_the_memory_is_limited_and_the_matrix_stays_positive_definite():
    n = 10
    h = LimitedMemoryBFGS(n, memory=3)
    rng = np.random.default_rng(1)
    for _ in range(8):
        s = rng.standard_normal(n)
        h.update(CurvatureStep(s, -s + 0.1 * rng.standard_normal(n)))     # negative curvature: damped
    assert len(h.pairs) == 3 and h.matrix().k == 3
    assert np.linalg.eigvalsh(h.matrix().toarray())[0] > 0


def test_minimize_with_lbfgs_reaches_hs071s_optimum_and_refuses_what_it_cannot_take():
    f = lambda x: x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
    g = lambda x: np.array([x[3] * (2 * x[0] + x[1] + x[2]), x[0] * x[3], x[0] * x[3] + 1,
                            x[0] * (x[0] + x[1] + x[2])])
    cons = [{"type": "ineq", "fun": lambda x: np.array([x[0] * x[1] * x[2] * x[3] - 25.0])},
            {"type": "eq", "fun": lambda x: np.array([x @ x - 40.0])}]
    res = sg.minimize(f, [1.0, 5.0, 5.0, 1.0], jac=g, bounds=[(1, 5)] * 4, constraints=cons,
                      qp_solver="clarabel", options={"hessian": "lbfgs", "memory": 5})
    assert res.success and res.fun == pytest.approx(17.0140173, rel=1e-7)
    assert {h["hessian"] for h in res.history} == {"lbfgs"}
    with pytest.raises(ValueError, match="lbfgs' starts from a scaled identity"):
        sg.minimize(f, [1.0, 5.0, 5.0, 1.0], jac=g, options={"hessian": "lbfgs", "hessian_init": np.eye(4)})
    with pytest.raises(ValueError, match="memory"):
        sg.SQPOptions(hessian="lbfgs", memory=0)
