"""CVP multiple shooting: consistency with the simulator, sensitivities, and known optima."""
import numpy as np
import pytest

import sqpglide as sg
from sqpglide.cvp import CVPTranscription, make_grid, uniform_grid
from sqpglide.cvp.solve import solve_cvp
from sqpglide.problems import cstr_ocp
from sqpglide.sugv.range_problem import range_ocp

DEG = np.pi / 180


@pytest.fixture(scope="module")
def ocp():
    return range_ocp("reference", "thesis")


@pytest.mark.parametrize("shooting", ["multiple", "single", 3])
def test_transcription_reproduces_the_simulator(ocp, shooting):
    nodes = make_grid("exponential", 0, 850, 10)
    tr = CVPTranscription(ocp, nodes, {"shooting": shooting})
    U = np.deg2rad(np.linspace(5.5, 3.5, 10))
    z = tr.initial_guess(U)
    e = tr.evaluate(z)
    sim = sg.simulate("reference", tr.control(z), dt=0.02)
    assert e["stopped"]
    assert e["t_s"] == pytest.approx(sim.t_s, abs=2e-3)
    assert -e["f"] * ocp.objective_scale == pytest.approx(sim.R_g, abs=1.0)
    assert np.max(np.abs(e["ceq"]), initial=0.0) < 1e-12       # consistent shooting states


def test_structured_jacobian_matches_central_differences(ocp):
    nodes = make_grid("exponential", 0, 850, 8, 60.0)
    tr = CVPTranscription(ocp, nodes, {"sample_dt": 5.0, "dense_window": 5.0})
    z = tr.initial_guess(np.deg2rad(np.linspace(4.5, 5.0, 8)))
    rng = np.random.default_rng(0)
    z = z + 0.01 * rng.standard_normal(z.size)          # off the consistent point: defects nonzero
    g, Je, Ji = tr.jacobian(z)
    for v in [0, 2, 5, 7, 8, 12, 20, tr.n_var - 1]:
        h = 1e-5
        zp, zm = z.copy(), z.copy()
        zp[v] += h
        zm[v] -= h
        ep, em = tr.evaluate(zp), tr.evaluate(zm)
        assert g[v] == pytest.approx((ep["f"] - em["f"]) / (2 * h), rel=1e-3, abs=1e-7)
        np.testing.assert_allclose(Je[:, v], (ep["ceq"] - em["ceq"]) / (2 * h), atol=1e-4)
        np.testing.assert_allclose(Ji[:, v], (ep["cin"] - em["cin"]) / (2 * h), atol=1e-3)


def test_structured_jacobian_when_intervals_follow_the_stop(ocp):
    """Rows sampled after the stop take the stopping state: their derivatives with respect to
    the controls shared by the stop's interval and the next one come from both integrations."""
    nodes = uniform_grid(0, 850, 20)
    tr = CVPTranscription(ocp, nodes, {"samples": "nodes"})
    z = tr.initial_guess(np.deg2rad(np.full(20, 4.0)))
    e = tr.evaluate(z)
    assert e["stopped"] and e["j_s"] < tr.M - 2          # intervals after the stop exist
    g, Je, Ji = tr.jacobian(z)
    shared = [e["j_s"] + k for k in range(3)]     # nodal controls both intervals reach (n_u = 1)
    for v in shared:
        h = 1e-6
        zp, zm = z.copy(), z.copy()
        zp[v] += h
        zm[v] -= h
        fd = (tr.evaluate(zp)["cin"] - tr.evaluate(zm)["cin"]) / (2 * h)
        scale = max(1.0, float(np.max(np.abs(fd))))
        np.testing.assert_allclose(Ji[:, v], fd, atol=1e-3 * scale)


def test_objective_is_continuous_when_the_stop_crosses_a_node(ocp):
    # move the stop through the node at t = 755.6 s of the uniform N=10 grid
    nodes = uniform_grid(0, 850, 10)
    tr = CVPTranscription(ocp, nodes, {"sample_dt": 5.0})
    ts, fs = [], []
    for d in np.linspace(4.6, 4.9, 13):
        e = tr.evaluate(tr.initial_guess(np.full(10, d * DEG)))
        ts.append(e["t_s"])
        fs.append(e["f"])
    assert min(ts) < nodes[-2] < max(ts)
    df = np.abs(np.diff(fs))
    assert df.max() < 5 * np.median(df)          # no jump where t_s passes the node


def test_cstr_sqp_and_slsqp_agree_and_shooting_variants_agree():
    ocp = cstr_ocp()
    grid = uniform_grid(0, 0.8, 11)
    res = {}
    for shooting in ("multiple", "single"):
        for solver in ("sqpglide", "slsqp"):
            r = solve_cvp(ocp, grid,
                          {"kind": "linear", "shooting": shooting, "nlp_solver": solver,
                           "qp_solver": "osqp", "dt_max": 0.01, "sample_dt": 0.01})
            assert r.nlp.success
            res[shooting, solver] = r.nlp.fun * ocp.objective_scale
    vals = np.array(list(res.values()))
    assert np.ptp(vals) < 1e-7 * vals.mean() + 1e-10
    assert 0.026 < vals.mean() < 0.0275          # Kirk's CSTR: J* ~ 0.027 on t in [0, 0.8]


def test_elements_add_up_to_the_jacobian_and_the_sparse_one_equals_it(ocp):
    nodes = uniform_grid(0, 850, 20)
    tr = CVPTranscription(ocp, nodes, {"samples": "nodes"})
    z = tr.initial_guess(np.deg2rad(np.full(20, 4.0)))
    z = z + 1e-3 * np.random.default_rng(0).standard_normal(z.size)
    g, Je, Ji = tr.jacobian(z)
    els = tr.elements(z)
    assert len(els) == tr.M
    gs, Js = np.zeros_like(g), np.zeros_like(Ji)
    for e in els:
        gs[e.variables] += e.grad
        Js[np.ix_(e.ineq_rows, e.variables)] += e.jac_ineq
    np.testing.assert_allclose(gs, g, atol=1e-12)
    np.testing.assert_allclose(Js, Ji, atol=1e-12)
    Se, Si = tr.sparse_jacobian(z)
    np.testing.assert_array_equal(Se.toarray(), Je)
    np.testing.assert_array_equal(Si.toarray(), Ji)
    assert Se.nnz < 0.1 * Je.size                    # the multiple-shooting sparsity


def test_element_pieces_change_only_next_to_a_secant_that_changes_sign(ocp):
    nodes = uniform_grid(0, 850, 12)
    tr = CVPTranscription(ocp, nodes, {"samples": "nodes"})
    u = np.deg2rad(np.linspace(5.0, 4.0, 12))
    p0 = tr.element_pieces(tr.join(u, np.zeros((tr.M - 1, tr.dyn.size))))
    u2 = u.copy()
    u2[6] = u[5] + 1e-4          # secant 5 (nodes 5-6) turns positive
    p1 = tr.element_pieces(tr.join(u2, np.zeros((tr.M - 1, tr.dyn.size))))
    changed = [j for j in range(tr.M) if p0[j] != p1[j]]
    assert changed == [4, 5, 6]  # the intervals whose slopes use secant 5
    linear = CVPTranscription(ocp, nodes, {"kind": "linear", "samples": "nodes"})
    assert linear.element_pieces(tr.join(u, np.zeros((tr.M - 1, tr.dyn.size)))) == [None] * tr.M


def test_cstr_sparse_and_partitioned_give_the_same_optimum():
    ocp = cstr_ocp()
    grid = uniform_grid(0, 0.8, 11)
    ref = solve_cvp(ocp, grid, {"kind": "linear", "qp_solver": "clarabel", "dt_max": 0.01, "sample_dt": 0.01})
    for opts in ({"sparse": True}, {"hessian": "partitioned-sr1"}, {"hessian": "partitioned-bfgs"},
                 {"hessian": "fd"}):
        r = solve_cvp(ocp, grid,
                      {"kind": "linear", "qp_solver": "clarabel", "dt_max": 0.01, "sample_dt": 0.01,
                       "sqp": opts})
        assert r.nlp.success, opts
        assert r.nlp.fun == pytest.approx(ref.nlp.fun, rel=1e-7), opts


def test_dense_verification_reports_violations(ocp):
    from sqpglide.ocp.options import preferred
    from sqpglide.ocp.verify import dense_verify
    rep = dense_verify(ocp, lambda t: np.full(np.shape(t), 6 * DEG), preferred(ocp, sg.CVPOptions).dense_dt)
    v = rep["violations"]
    assert rep["stopped"] and rep["t_s"] == pytest.approx(839.351, abs=0.01)
    assert v["alpha"]["max"] == pytest.approx(4.6652, abs=2e-3)          # the max_de column
    assert v["alpha"]["max_violation"] == pytest.approx(4.6652 - 2.65, abs=2e-3)
    assert v["LF"]["max"] == pytest.approx(1.7466, abs=1e-3)


def test_transcription_input_errors(ocp):
    with pytest.raises(ValueError, match="span"):
        CVPTranscription(ocp, np.linspace(0, 800, 5))
    with pytest.raises(ValueError, match="shooting"):
        CVPTranscription(ocp, uniform_grid(0, 850, 5), {"shooting": "double"})
    with pytest.raises(ValueError, match="kind"):
        CVPTranscription(ocp, uniform_grid(0, 850, 5), {"kind": "spline"})
    with pytest.raises(ValueError, match="nlp_solver"):
        solve_cvp(ocp, uniform_grid(0, 850, 5), {"nlp_solver": "ipopt"})


def test_dense_verification_of_a_zero_bound_is_relative_to_the_constraint_scale():
    """A path bound of 0 used to give relative violations of about 1e295."""
    from sqpglide.ocp.problem import OCP, PathConstraint
    from sqpglide.ocp.verify import dense_verify, worst_violation
    ocp = OCP(dynamics=lambda x, u, t: u[..., :1], x0=np.zeros(1), t_max=1.0, u_lower=[-1.0], u_upper=[1.0],
              objective=lambda xf, tf: xf[0],
              path=[PathConstraint("x", lambda x, u, t: x[..., 0], -np.inf, 0.0, scale=0.5)])
    rep = dense_verify(ocp, lambda t: np.full(np.shape(t), 0.2), dt=0.01)
    v = rep["violations"]["x"]
    assert v["max_violation"] == pytest.approx(0.2, rel=1e-9)          # x(1) = 0.2 over the bound 0
    assert v["relative"] == pytest.approx(0.2 / 0.5, rel=1e-9)
    assert worst_violation(rep) == pytest.approx(0.4, rel=1e-9)


def test_an_ocp_with_an_infinite_control_box_asks_for_a_guess_by_name():
    from sqpglide.collocation import LGTranscription
    from sqpglide.ocp.problem import OCP
    ocp = OCP(dynamics=lambda x, u, t: u[..., :1], x0=np.zeros(1), t_max=1.0, u_lower=[-np.inf],
              u_upper=[np.inf], objective=lambda xf, tf: xf[0] ** 2)
    with pytest.raises(ValueError, match=r"OCP.u_lower/u_upper: the control box is not finite"):
        solve_cvp(ocp, uniform_grid(0, 1, 5))
    with pytest.raises(ValueError, match=r"OCP.u_lower/u_upper"):
        LGTranscription(ocp, np.linspace(0, 1, 3), 3).initial_guess()
    with pytest.raises(ValueError, match=r"OCP.x0"):
        OCP(
            dynamics=ocp.dynamics,
            x0=[np.nan],
            t_max=1.0,
            u_lower=[0.0],
            u_upper=[1.0],
            objective=ocp.objective,
        )
    with pytest.raises(ValueError, match=r"OCP.t_max"):
        OCP(
            dynamics=ocp.dynamics,
            x0=[0.0],
            t_max=np.inf,
            u_lower=[0.0],
            u_upper=[1.0],
            objective=ocp.objective,
        )


def test_a_dip_below_the_manifold_between_two_steps_is_a_stop():
    """h(t) = (t - 0.55)^2 - 1e-4 is positive at every 0.1 s step point but touches zero at
    t = 0.54: the first crossing is there, as the dense re-simulation sees it, not at the end."""
    from sqpglide.ocp.problem import OCP
    ocp = OCP(dynamics=lambda x, u, t: (2.0 * (t - 0.55))[..., None] + 0.0 * u[..., :1],
              x0=[0.55 ** 2 - 1e-4], t_max=1.0, u_lower=[-1.0], u_upper=[1.0], objective=lambda xf, tf: -tf,
              stop=lambda x: x[..., 0])
    tr = CVPTranscription(ocp, np.linspace(0.0, 1.0, 3), {"kind": "linear", "dt_max": 0.1, "sample_dt": 0.1})
    h_steps = (0.1 * np.arange(11) - 0.55) ** 2 - 1e-4
    assert np.all(h_steps > 0)                      # no sign change at the step points
    e = tr.evaluate(tr.initial_guess(np.zeros(3)))
    assert e["stopped"] and e["t_s"] == pytest.approx(0.54, abs=1e-9)


def test_structured_jacobian_is_accurate_next_to_a_pchip_kink(ocp):
    """Three neighbouring nodal elevators 1e-6 rad apart: the harmonic-mean slope between two
    such secants curves like 1/(1e-6 rad), and forward differences of the nodal values (step
    1e-7 scaled) would be off by about one percent.  The controls are perturbed along their
    exact derivative, so the Jacobian agrees with a central difference of the smooth NLP of
    that piece."""
    nodes = make_grid("exponential", 0, 850, 8, 60.0)
    tr = CVPTranscription(ocp, nodes, {"sample_dt": 5.0, "dense_window": 5.0})
    U = np.deg2rad(np.linspace(4.5, 5.0, 8))
    U[4], U[5] = U[3] + 1e-6, U[3] + 2e-6
    z = tr.initial_guess(U)
    tr.set_branch(tr.natural_branch(z))              # the piece that holds z: a smooth NLP
    g, Je, Ji = tr.jacobian(z)
    for v in (2, 3, 4, 5):
        h = 1e-9                 # well inside the gap, where the slopes are smooth
        zp, zm = z.copy(), z.copy()
        zp[v] += h
        zm[v] -= h
        ep, em = tr.evaluate(zp), tr.evaluate(zm)
        fd = np.concatenate([[(ep["f"] - em["f"]) / (2 * h)], (ep["ceq"] - em["ceq"]) / (2 * h),
                             (ep["cin"] - em["cin"]) / (2 * h)])
        ours = np.concatenate([[g[v]], Je[:, v], Ji[:, v]])
        np.testing.assert_allclose(ours, fd, atol=1e-5 * max(1.0, np.max(np.abs(fd))))


def _double_integrator():
    """Minimum time from rest at 0 to rest at 3, |u| <= 1, v <= 1.2: accelerate for 1.2 s, coast
    1.3 s, brake 1.2 s, t_f = 3.7."""
    f = lambda x, u, t: np.stack([x[..., 1], u[..., 0]], axis=-1)
    return sg.OCP(dynamics=f, x0=[0.0, 0.0], final_time=(1.0, 10.0), u_lower=[-1.0], u_upper=[1.0],
                  objective=lambda xf, tf: tf,
                  path=[sg.PathConstraint("speed", lambda x, u, t: x[..., 1], upper=1.2)],
                  boundary=[sg.BoundaryConstraint("at rest at 3",
                                                  lambda x0, xf, tf: xf - np.array([3.0, 0.0]))],
                  name="double_integrator")


def test_two_user_problems_converge_with_the_default_settings():
    """A user's problems with no settings given: linear controls by default (the NLP is smooth in
    the node values), a KKT certificate and an agreeing dense re-simulation; the Dubins car's
    time is the quarter turn and the straight, pi/2 + 2, within the 21-node grid's error, the
    double integrator's the bang-coast-bang 3.7 s within it."""
    from sqpglide.problems.dubins import DUBINS_T_F, GUESS, dubins_ocp
    dub = solve_cvp(dubins_ocp(), 21, **GUESS)
    assert dub.transcription.kind == "linear" and dub.converged and dub.verified
    assert dub.t_f == pytest.approx(DUBINS_T_F, rel=1e-3)
    di = solve_cvp(_double_integrator(), 21, u_guess=[0.5], t_guess=5.0)
    assert di.converged and di.verified and di.certificate == "kkt"
    assert di.t_f == pytest.approx(3.7, rel=2e-3)


def test_a_failed_kink_certificate_says_what_to_try():
    """With PCHIP controls the double integrator's optimum sits on a kink whose one-sided test
    fails: not converged, and the message names the remedy (linear controls)."""
    res = solve_cvp(_double_integrator(), 21, {"kind": "pchip"}, u_guess=[0.5], t_guess=5.0)
    assert not res.converged and "kind='linear'" in res.nlp.message


def test_the_sugv_keeps_the_thesis_pchip_controls():
    """The thesis' interpolation (Eqs. 4.52-4.57) is the SUGV problem's preferred setting, and the
    reproduction's default; a user's problem gets linear controls."""
    from sqpglide.ocp.options import preferred
    from sqpglide.runs.config import RunConfig
    assert preferred(range_ocp(), sg.CVPOptions, None).kind == "pchip" == RunConfig().interp
    assert sg.CVPOptions().kind == "linear"
