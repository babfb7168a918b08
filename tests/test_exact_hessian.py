"""minimize with the exact Hessian of the Lagrangian (``hess``): the same optimum as the
quasi-Newton runs, the local convergence quadratic, the shift that keeps the QP convex recorded,
and bad input named."""
import numpy as np
import pytest
import scipy.sparse as sp

import sqpglide as sg

#: Hock-Schittkowski 71 (Hock & Schittkowski 1981): its published optimum
HS071_F = 17.0140173


def _hs071():
    f = lambda x: x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
    g = lambda x: np.array([x[3] * (2 * x[0] + x[1] + x[2]), x[0] * x[3], x[0] * x[3] + 1,
                            x[0] * (x[0] + x[1] + x[2])])
    cons = [{"type": "ineq", "fun": lambda x: np.array([x[0] * x[1] * x[2] * x[3] - 25.0]),
             "jac": lambda x: np.array([[x[1] * x[2] * x[3], x[0] * x[2] * x[3], x[0] * x[1] * x[3],
                                         x[0] * x[1] * x[2]]])},
            {"type": "eq", "fun": lambda x: np.array([x @ x - 40.0]), "jac": lambda x: 2 * x[None, :]}]

    def hess(x, l_eq, l_ineq):
        s = 2 * x[0] + x[1] + x[2]
        Hf = np.array([[2 * x[3], x[3], x[3], s], [x[3], 0, 0, x[0]], [x[3], 0, 0, x[0]], [s, x[0], x[0], 0]])
        Hc = np.array([[0, x[2] * x[3], x[1] * x[3], x[1] * x[2]],
                       [x[2] * x[3], 0, x[0] * x[3], x[0] * x[2]],
                       [x[1] * x[3], x[0] * x[3], 0, x[0] * x[1]],
                       [x[1] * x[2], x[0] * x[2], x[0] * x[1], 0]])
        return Hf - l_ineq[0] * Hc - l_eq[0] * 2 * np.eye(4)
    return f, g, cons, hess


def _solve(**kw):
    f, g, cons, hess = _hs071()
    return sg.minimize(f, [1.0, 5.0, 5.0, 1.0], jac=g, bounds=[(1, 5)] * 4, constraints=cons,
                       qp_solver="clarabel", **({"hess": hess} if kw.pop("exact", False) else {}), **kw)


def test_the_exact_hessian_converges_quadratically_to_the_published_optimum():
    exact, bfgs = _solve(exact=True), _solve()
    assert exact.success and bfgs.success
    assert exact.fun == pytest.approx(HS071_F, rel=1e-7) and bfgs.fun == pytest.approx(HS071_F, rel=1e-7)
    assert {h["hessian"] for h in exact.history} == {"exact"}
    s = [h["stationarity"] for h in exact.history]
    # the last steps: s_{k+1} <= C s_k^2 (quadratic), where BFGS's ratio grows without bound
    assert all(s[k + 1] <= 100.0 * s[k] ** 2 for k in range(len(s) - 3, len(s) - 1)), s
    sb = [h["stationarity"] for h in bfgs.history]
    assert sb[-1] / sb[-2] ** 2 > 100.0


def test_an_indefinite_hessian_is_shifted_and_the_shift_is_recorded():
    """Along no active constraint to convexify over ("eigen"), the QP takes H + delta I with
    the smallest delta of the correction's ladder that factors; each row records it."""
    exact = _solve(exact=True, options={"convexify": "eigen"})
    assert exact.success and exact.fun == pytest.approx(HS071_F, rel=1e-7)
    shifts = [h["hessian_shift"] for h in exact.history]
    assert any(d > 0 for d in shifts) and {h["convexification"] for h in exact.history} == {"shift"}
    from sqpglide.sqp.hessian import inertia_shift, positive_definite
    H = np.diag([2.0, -1.0, 3.0])
    d = inertia_shift(H, 0.0)
    assert positive_definite(H + d * np.eye(3)) and not positive_definite(H + d / 100.0 * np.eye(3))
    assert inertia_shift(np.eye(3), 5.0) == 0.0


def test_a_sparse_hessian_and_bad_ones():
    f, g, cons, hess = _hs071()
    sparse = _solve(exact=False, hess=lambda x, le, li: sp.csr_matrix(hess(x, le, li)))
    assert sparse.success and sparse.fun == pytest.approx(HS071_F, rel=1e-7)
    with pytest.raises(ValueError, match=r"^hess: expected a finite \(4, 4\) matrix"):
        _solve(hess=lambda x, le, li: np.eye(3))
    with pytest.raises(ValueError, match=r"^hess: raised"):
        _solve(hess=lambda x, le, li: x[9])
    with pytest.raises(ValueError, match="needs minimize's hess"):
        _solve(options={"hessian": "exact"})
    with pytest.raises(ValueError, match="a CVP NLP has no exact Hessian"):
        sg.CVPOptions(sqp={"hessian": "exact"})


def _chain_study():
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / "studies" / "bench_nlp_scale.py"
    spec = importlib.util.spec_from_file_location("bench_nlp_scale", path)
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    return study


def _chain_run(study, n, **kw):
    chain = study.Chain(n)
    hess = kw.pop("hess", chain.hessian)
    return chain, sg.minimize(chain.objective, chain.x0(), jac=chain.gradient, hess=hess,
                              constraints={"type": "eq", "fun": chain.constraints, "jac": chain.jacobian},
                              qp_solver="clarabel", options={"sparse": True, "maxiter": 60}, **kw)


def test_the_hanging_chain_converges_in_iterations_that_do_not_grow_with_its_size():
    """COPS' hanging chain (studies/bench_nlp_scale.py) with 404 and 804 variables, only
    equality constraints: every QP is its KKT system, solved by one LDL' factorization whose
    inertia certifies the reduced Hessian; the same few iterations at both sizes, to IPOPT's
    optimum of the identical NLP, the last steps superlinear (each cuts the stationarity more
    than twentyfold; the default BFGS takes 300 iterations at 204 variables, the scale study)."""
    pytest.importorskip("casadi")
    study = _chain_study()
    its = []
    for n in (100, 200):
        chain, res = _chain_run(study, n)
        assert res.success, res.message
        assert res.fun == pytest.approx(study.run_ipopt(chain)["f"], rel=1e-8)
        its.append(res.nit)
        assert {(h["convexification"], h["qp_backend"]) for h in res.history} == {("inertia", "ldl")}
        s = [h["stationarity"] for h in res.history]
        assert s[-1] < 0.05 * s[-2] and s[-2] < 0.05 * s[-3], s
    assert max(its) <= 25
    assert abs(res.fun - study.catenary_optimum()) / study.catenary_optimum() < 2e-4


def test_bounds_keep_the_kkt_route_and_a_dense_hessian_gives_the_same_iterates():
    """The chain with bounds that never become active (|u| <= 1000): the QP's KKT system over
    its working set (here the equality rows) passes the check on the whole QP, so every step is
    the same as without bounds, with a dense or a sparse Hessian."""
    from scipy.optimize import Bounds
    study = _chain_study()
    chain = study.Chain(100)
    lb, ub = np.full(4 * chain.N, -np.inf), np.full(4 * chain.N, np.inf)
    lb[:chain.N], ub[:chain.N] = -1e3, 1e3
    _, free = _chain_run(study, 100)
    _, boxed = _chain_run(study, 100, bounds=Bounds(lb, ub))
    dense_hess = lambda z, le, li: chain.hessian(z, le).toarray()
    _, dense = _chain_run(study, 100, bounds=Bounds(lb, ub), hess=dense_hess)
    assert free.success and boxed.success and dense.success
    assert boxed.nit == free.nit == dense.nit
    np.testing.assert_allclose(boxed.x, free.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dense.x, free.x, rtol=0, atol=1e-9)


def test_ill_conditioned_rows_take_the_projector_form_with_the_same_reduced_hessian():
    """At the chain's optimum with 804 variables the Hessian is indefinite and positive definite
    on the null space of the constraint rows, but the rows are so ill-conditioned that
    B + rho A'A stays indefinite up to RHO_MAX: the convexification then takes B + rho Q Q'
    (Q orthonormal rows of the same span), positive definite with B's reduced Hessian."""
    from scipy.linalg import null_space
    from sqpglide.sqp.hessian import ExactHessian, CurvaturePoint
    from sqpglide.sqp.iterate import start
    from sqpglide.sqp.nlp import build_nlp
    from sqpglide.sqp.options import resolve, with_exact
    from sqpglide.sqp.subproblem import active_sets, convexified
    study = _chain_study()
    chain, res = _chain_run(study, 200)
    dense_hess = lambda z, le, li=None: chain.hessian(z, le).toarray()
    cons = {"type": "eq", "fun": chain.constraints, "jac": lambda z: chain.jacobian(z).toarray()}
    nlp, x = build_nlp(chain.objective, res.x, chain.gradient, None, cons, (), resolve(with_exact(None)),
                       dense_hess)
    it = start(nlp, x)
    hess = ExactHessian(nlp.n, nlp.hess_fun)
    hess.begin(CurvaturePoint(it.x, None, -res.multipliers["eq"], np.zeros(0)))
    B = hess.raw()
    assert np.linalg.eigvalsh(B)[0] < 0
    H = convexified(hess, it, active_sets(np.zeros(0), np.zeros(nlp.n)))
    assert H.kind == "projected"
    Z = null_space(it.Je)
    assert np.linalg.eigvalsh(H.P)[0] > 0
    np.testing.assert_allclose(Z.T @ H.P @ Z, Z.T @ B @ Z, atol=1e-8 * np.abs(B).max())


def test_a_wrong_working_set_falls_back_to_the_convexified_matrix():
    """HS071's first QPs: the KKT system over the bounds held in the start point gives an answer
    the check on the whole QP refuses (a multiplier of the wrong sign or a row left violated);
    the iteration then takes the convexified matrix through the backend, later iterations the
    KKT route, and the optimum is the published one."""
    exact = _solve(exact=True)
    kinds = [(h["convexification"], h["qp_backend"]) for h in exact.history]
    assert kinds[0] != ("inertia", "ldl") and kinds[-1] == ("inertia", "ldl")
    assert exact.success and exact.fun == pytest.approx(HS071_F, rel=1e-7)
