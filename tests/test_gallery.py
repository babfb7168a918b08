"""The gallery of problems with known optima, each solved by collocation with default settings
(no scales given) and by CVP, within the error the method's discretization implies."""
import numpy as np
import pytest

from sqpglide import solve_collocation, solve_cvp
from sqpglide.problems import brachistochrone, design_parameter, goddard, min_time
from sqpglide.problems.cstr import cstr_ocp


def _rel(a, b):
    return abs(a - b) / abs(b)


def test_brachistochrone_by_both_methods_meets_the_cycloid():
    T = brachistochrone.brachistochrone_time()
    assert T == pytest.approx(1.8016, abs=5e-5)          # the value dymos' example reports
    col = solve_collocation(brachistochrone.brachistochrone_ocp(), **brachistochrone.GUESS)
    assert col.converged and _rel(col.objective, T) < 1e-4 and _rel(col.t_f, T) < 1e-4
    # the end point is met by the dense re-simulation of the collocated control
    assert col.verification["violations"]["boundary:end"]["max_violation"] < 1e-3
    # CVP: a smooth optimal control, so linear interpolation on 21 nodes is within O(h^2)
    cvp = solve_cvp(brachistochrone.brachistochrone_ocp(), 21, kind="linear", **brachistochrone.GUESS)
    assert cvp.nlp.certificate == "kkt" and cvp.verification["agrees"]
    assert _rel(cvp.t_f, T) < 1e-4


def test_minimum_time_double_integrator_is_bang_bang():
    T = min_time.min_time()
    col = solve_collocation(min_time.min_time_ocp(), **min_time.GUESS)
    assert col.converged and _rel(col.t_f, T) < 1e-4
    t = np.linspace(0.05, 0.95, 10) * col.t_f
    u = col.control(t)[:, 0]
    np.testing.assert_allclose(u[t < 0.4 * T], -1.0, atol=1e-6)    # full braking, then full thrust
    np.testing.assert_allclose(u[t > 0.6 * T], 1.0, atol=1e-6)
    # CVP with continuous (linear) controls cannot switch inside a node interval: the switch is
    # smeared over one interval of length h = T/(N-1), which costs O(h^2) in t_f -- and halving h
    # cuts the gap by about four
    gaps = []
    for N in (11, 21):
        r = solve_cvp(min_time.min_time_ocp(), N, kind="linear", **min_time.GUESS)
        assert r.nlp.certificate == "kkt" and r.verification["agrees"]
        assert r.t_f > T
        gaps.append(_rel(r.t_f, T))
    assert gaps[1] < 0.4 * gaps[0] and gaps[1] < 2.0 * (1 / 20) ** 2


def test_a_static_parameter_is_found_by_both_methods():
    opt = design_parameter.OPTIMUM
    col = solve_collocation(design_parameter.design_parameter_ocp(), **design_parameter.GUESS)
    assert col.converged and _rel(col.objective, opt["objective"]) < 1e-4
    assert col.parameters == pytest.approx([opt["p"]], abs=1e-4)
    # the optimal control is constant: CVP represents it exactly on any grid
    cvp = solve_cvp(design_parameter.design_parameter_ocp(), 6, kind="linear", **design_parameter.GUESS)
    assert cvp.nlp.certificate == "kkt" and _rel(cvp.objective, opt["objective"]) < 1e-7
    assert cvp.parameters == pytest.approx([opt["p"]], abs=1e-5)
    np.testing.assert_allclose(cvp.U[:, 0], opt["u"], atol=1e-5)


def test_goddard_rocket_reaches_the_published_altitude():
    """Bang-singular-bang thrust: the hp error estimate does not settle on the singular arc
    within the default refinements, so the result is not reported converged; the optimum the
    NLP reaches (KKT) and its dense re-simulation both agree with the published 1.01283."""
    col = solve_collocation(goddard.goddard_ocp(), **goddard.GUESS)
    assert col.nlp.success and col.kkt["stationarity"] < 1e-5
    assert _rel(-col.objective, goddard.H_F_PUBLISHED) < 1e-4
    assert col.verification["objective_gap"] < 1e-4
    assert not col.hp_converged or col.converged
    # CVP: 21 linear nodes, within 1e-4 of the published altitude; with the dense BFGS Hessian
    # (the partitioned SR1 default crawls on the singular arc: 1201 iterations, docs/ocp.md)
    cvp = solve_cvp(goddard.goddard_ocp(), 21, kind="linear", options={"hessian": "bfgs", "maxiter": 400},
                    **goddard.GUESS)
    assert cvp.nlp.certificate == "kkt" and cvp.verification["agrees"]
    assert _rel(-cvp.objective, goddard.H_F_PUBLISHED) < 1e-4


def test_cstr_collocation_and_cvp_agree_with_pontryagin():
    from sqpglide.problems.pontryagin import control_vector_iteration
    cvi = control_vector_iteration(cstr_ocp(), n_grid=161, W=0.5, tol=1e-7, maxiter=600)
    col = solve_collocation(cstr_ocp(), u_guess=[0.5])
    assert col.converged and _rel(col.objective, cvi.cost) < 2e-3
    cvp = solve_cvp(cstr_ocp(), 41, kind="linear", u_guess=[0.5])
    assert cvp.nlp.certificate == "kkt" and _rel(cvp.objective, col.objective) < 1e-3
