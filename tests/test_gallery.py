"""The gallery of problems with known optima, each solved by collocation with default settings
(no scales given) and by CVP, within the error the method's discretization implies."""
import numpy as np
import pytest

from sqpglide import solve_collocation, solve_cvp
from sqpglide.collocation.mesh import place_switches, switches
from sqpglide.collocation.options import CollocationOptions
from sqpglide.collocation.transcription import LGTranscription
from sqpglide.problems import (GALLERY, brachistochrone, bryson_denham, design_parameter, goddard,
                               hyper_sensitive, known_optimum, min_time, moon_lander, van_der_pol, zermelo)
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
    cvp = solve_cvp(brachistochrone.brachistochrone_ocp(), 21, {"kind": "linear"}, **brachistochrone.GUESS)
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
        r = solve_cvp(min_time.min_time_ocp(), N, {"kind": "linear"}, **min_time.GUESS)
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
    cvp = solve_cvp(design_parameter.design_parameter_ocp(), 6, {"kind": "linear"}, **design_parameter.GUESS)
    assert cvp.nlp.certificate == "kkt" and _rel(cvp.objective, opt["objective"]) < 1e-7
    assert cvp.parameters == pytest.approx([opt["p"]], abs=1e-5)
    np.testing.assert_allclose(cvp.U[:, 0], opt["u"], atol=1e-5)


def test_goddard_rocket_reaches_the_published_altitude():
    """Bang-singular-bang thrust: with default settings the hp refinement settles (every
    interval within the tolerance, the coast switch on a mesh point) within the default
    refinements and 150 interior-point iterations over all meshes, the final mesh's NLP carries
    a KKT certificate, and the optimum and its dense re-simulation agree with the published
    1.01283 to its 5 digits."""
    col = solve_collocation(goddard.goddard_ocp(), **goddard.GUESS)
    assert col.converged and col.hp_reason == "tolerance"
    assert sum(h["iterations"] for h in col.history) <= 150
    assert col.nlp.success and col.kkt["stationarity"] < 1e-6
    assert _rel(-col.objective, goddard.H_F_PUBLISHED) < GALLERY["goddard"].accuracy
    assert col.verification["objective_gap"] < 1e-4
    # CVP: 21 linear nodes, default options, within 1e-4 of the published altitude.  The
    # partitioned SR1 crawls on the singular arc through its re-seeds and gives way to a dense
    # BFGS (without that switch: no certificate in 400 iterations, docs/ocp.md)
    cvp = solve_cvp(goddard.goddard_ocp(), 21, {"kind": "linear"}, **goddard.GUESS)
    assert cvp.nlp.certificate == "kkt" and cvp.verification["agrees"]
    assert _rel(-cvp.objective, goddard.H_F_PUBLISHED) < 1e-4
    used = [r["hessian"] for r in cvp.nlp.history]
    assert used[0] == "partitioned-sr1" and used[-1] == "bfgs"


def test_cstr_collocation_and_cvp_agree_with_pontryagin():
    from sqpglide.problems.pontryagin import control_vector_iteration
    cvi = control_vector_iteration(cstr_ocp(), n_grid=161, W=0.5, tol=1e-7, maxiter=600)
    col = solve_collocation(cstr_ocp(), u_guess=[0.5])
    assert col.converged and _rel(col.objective, cvi.cost) < 2e-3
    cvp = solve_cvp(cstr_ocp(), 41, {"kind": "linear"}, u_guess=[0.5])
    assert cvp.nlp.certificate == "kkt" and _rel(cvp.objective, col.objective) < 1e-3


def test_a_switch_gets_a_mesh_point_moved_onto_it():
    """The moon lander's thrust switches from 0 to 3 once; on the default first mesh the switch
    falls inside an interval.  Its estimate from the control's integral is within that
    interval's length of the analytic one, and that interval is split there (no mesh point is
    near); a mesh point within a quarter of the interval moves instead."""
    ocp = moon_lander.moon_lander_ocp()
    opt = moon_lander.moon_lander_optimum()
    col = solve_collocation(ocp, {"max_refinements": 0, "feasibility_refinements": 0}, **moon_lander.GUESS)
    found = switches(col.transcription, col.z, CollocationOptions.default("switch_jump"))
    assert len(found) == 1
    assert abs(found[0] - opt["t_switch"] / opt["t_f"]) < 0.1
    mesh, degs, moved = place_switches(col.mesh, col.degrees, found)
    assert mesh.size == col.mesh.size + 1 and moved > 0 and np.any(mesh == found[0])
    assert LGTranscription(col.transcription.ocp, mesh, degs).n_var > col.transcription.n_var
    # a mesh point near: it moves; a point at the switch already: nothing moves
    mesh2, degs2, moved2 = place_switches(np.array([0.0, 0.5, 1.0]), [4, 5], [0.45])
    assert list(mesh2) == [0.0, 0.45, 1.0] and degs2 == [4, 5] and moved2 == pytest.approx(0.05)
    assert place_switches(mesh2, degs2, [0.45])[2] == 0.0


def test_moon_lander_converges_on_its_bang_bang_thrust():
    opt = moon_lander.moon_lander_optimum()
    assert opt["objective"] == pytest.approx(np.sqrt(68.0), rel=1e-14)
    col = solve_collocation(moon_lander.moon_lander_ocp(), **moon_lander.GUESS)
    assert col.converged and col.hp_reason == "tolerance"
    assert _rel(col.objective, opt["objective"]) < 1e-8 and _rel(col.t_f, opt["t_f"]) < 1e-7
    assert np.min(np.abs(col.mesh * col.t_f - opt["t_switch"])) < 1e-6     # a mesh point on the switch
    t = np.array([0.3, 0.9, 1.1, 1.5, 2.5, 4.0])
    np.testing.assert_allclose(col.control(t)[:, 0], np.where(t < opt["t_switch"], 0.0, 3.0), atol=1e-6)


def test_bryson_denham_rides_its_state_constraint():
    opt = bryson_denham.bryson_denham_optimum()
    col = solve_collocation(bryson_denham.bryson_denham_ocp(), **bryson_denham.GUESS)
    assert col.converged and _rel(col.objective, opt["objective"]) < 1e-5
    a, b = opt["arc"]
    t = np.linspace(a + 0.02, b - 0.02, 7)
    np.testing.assert_allclose(col.state(t)[:, 0], bryson_denham.L_BOUND, atol=1e-5)   # on the arc
    assert np.max(col.verification["X"][:, 0]) <= bryson_denham.L_BOUND * (1 + 1e-3)     # never above


def test_zermelo_follows_the_linear_tangent_law():
    opt = zermelo.zermelo_optimum()
    col = solve_collocation(zermelo.zermelo_ocp(), **zermelo.GUESS)
    assert col.converged and _rel(col.t_f, opt["t_f"]) < 1e-8
    t = np.linspace(0.1, 0.9, 5) * opt["t_f"]
    np.testing.assert_allclose(np.tan(col.control(t)[:, 0]), np.tan(opt["theta0"]) - zermelo.C * t, atol=1e-4)


def test_hyper_sensitive_meets_the_two_boundary_layers():
    col = solve_collocation(hyper_sensitive.hyper_sensitive_ocp(), **hyper_sensitive.GUESS)
    assert col.converged and _rel(col.objective, hyper_sensitive.hyper_sensitive_optimum()) < 1e-7
    assert abs(col.state(np.array([25.0]))[0, 0]) < 1e-6                # at rest in the middle


def test_van_der_pol_agrees_with_an_independent_shooting_solve():
    pytest.importorskip("casadi")
    ref = known_optimum("van_der_pol")
    col = solve_collocation(van_der_pol.van_der_pol_ocp(), **van_der_pol.GUESS)
    assert col.nlp.success and col.hp_converged
    assert _rel(col.objective, ref) < 1e-6
    assert col.verification["agrees"]
    # the oscillator is unstable near rest: re-simulated open loop, the collocated control misses
    # the end state (rest) by more than the tolerance; restarted at every mesh point it does not
    ver = col.verification
    assert ver["violations"]["boundary:rest"]["relative"] > ver["tol"]
    assert ver["resimulation"] == "piecewise" and ver["piecewise"]["restart_defect"] < 1e-4
    assert col.converged
