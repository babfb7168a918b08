"""OCP features: boundary conditions, free final time, free initial states, static parameters,
automatic scaling, horizon-relative defaults, and the errors of malformed problems."""
import numpy as np
import pytest

import sqpglide as sg
from sqpglide import BoundaryConstraint, OCP, PathConstraint, solve_collocation, solve_cvp
from sqpglide.collocation import LGTranscription
from sqpglide.collocation.derivatives import sparse_jacobian
from sqpglide.cvp.transcription import CVPTranscription
from sqpglide.ocp.lowering import autoscaled, guess_trajectory, lower


def _energy_ocp(**kw):
    """x'' = u from (1, 0) to (0, 0) in t_f = 1, min 1/2 int u^2: u = 12 t - 6, J = 6."""
    base = dict(dynamics=lambda x, u, t: np.stack([x[..., 1], u[..., 0], 0.5 * u[..., 0] ** 2], -1),
                x0=[1.0, 0.0, 0.0], final_time=1.0, u_lower=[-20.0], u_upper=[20.0],
                objective=lambda xf, tf: xf[2], quadrature=(2,),
                boundary=[BoundaryConstraint("rest", lambda x0, xf, tf: xf[:2])])
    base.update(kw)
    return OCP(**base)


def test_terminal_conditions_by_both_methods():
    col = solve_collocation(_energy_ocp(), u_guess=[0.0])
    assert col.converged and col.objective == pytest.approx(6.0, rel=1e-6)
    cvp = solve_cvp(_energy_ocp(), 11, {"kind": "linear"}, u_guess=[0.0])
    # the optimal control is linear in t: linear interpolation represents it exactly
    assert cvp.nlp.certificate == "kkt" and cvp.objective == pytest.approx(6.0, rel=1e-6)
    np.testing.assert_allclose(cvp.U[:, 0], 12 * cvp.nodes - 6, atol=1e-4)


def _free_start_ocp(lo, hi):
    """x' = u, x(0) free in [lo, hi], x(1) = 2, min 1/2 int u^2: with 2 inside the bounds the
    flight starts at 2 and rests (J = 0); with hi = 1.5 it starts at 1.5 and u = 0.5 (J = 1/8)."""
    return OCP(dynamics=lambda x, u, t: np.stack([u[..., 0], 0.5 * u[..., 0] ** 2], -1), x0=[0.0, 0.0],
               x0_lower=[lo, 0.0], x0_upper=[hi, 0.0], final_time=1.0, u_lower=[-10.0], u_upper=[10.0],
               objective=lambda xf, tf: xf[1], quadrature=(1,),
               boundary=[BoundaryConstraint("end", lambda x0, xf, tf: xf[:1] - 2.0)])


@pytest.mark.parametrize("method", ["collocation", "cvp"])
def test_a_free_initial_state_inside_its_bounds_and_on_one(method):
    def solve(ocp):
        if method == "collocation":
            return solve_collocation(ocp, u_guess=[1.0])
        return solve_cvp(ocp, 6, {"kind": "linear"}, u_guess=[1.0])
    r = solve(_free_start_ocp(-5.0, 5.0))
    assert r.objective == pytest.approx(0.0, abs=1e-9) and r.x0[0] == pytest.approx(2.0, abs=1e-5)
    r = solve(_free_start_ocp(-5.0, 1.5))
    assert r.objective == pytest.approx(0.125, rel=1e-6) and r.x0[0] == pytest.approx(1.5, abs=1e-8)


def _jacobian_case(**kw):
    return OCP(dynamics=lambda x, u, t: np.stack([x[..., 1] * np.cos(x[..., 0]), u[..., 0] - x[..., 1] ** 2,
                                                  0.5 * (u[..., 0] ** 2 + x[..., 0] ** 2)], -1),
               x0=[1.0, 0.0, 0.0], u_lower=[-20.0], u_upper=[20.0], quadrature=(2,),
               objective=lambda xf, tf: xf[2] + xf[0] * tf,
               boundary=[BoundaryConstraint("mixed", lambda x0, xf, tf: np.r_[xf[:2] * tf, x0[0] + xf[1]],
                                            lower=[0, 0, -1], upper=[0, 0, 1])], **kw)


@pytest.mark.parametrize("kw", [dict(final_time=1.0), dict(final_time=(0.5, 2.0)),
                                dict(final_time=1.0, x0_lower=[0, -1, 0], x0_upper=[2, 1, 0])])
def test_collocation_sparse_jacobian_with_boundary_rows_equals_forward_differences(kw):
    tr = LGTranscription(_jacobian_case(**kw), np.linspace(0, 1, 4), 3)
    z = tr.initial_guess(u_const=[0.3]) + 0.01 * np.random.default_rng(0).standard_normal(tr.n_var)
    g, Je, Ji = tr.jacobian(z)
    g2, Je2, Ji2, _ = sparse_jacobian(tr, z)
    assert tr.layout.boundary_eq_rows.size == 2 and tr.layout.boundary_ineq_rows.size == 2
    np.testing.assert_allclose(g2, g, atol=1e-6)
    np.testing.assert_allclose(Je2.toarray(), Je, atol=1e-6)
    np.testing.assert_allclose(Ji2.toarray(), Ji, atol=1e-6)


@pytest.mark.parametrize("shooting", ["multiple", "single"])
def test_cvp_jacobian_with_boundary_rows_and_a_free_start_equals_central_differences(shooting):
    ocp = _jacobian_case(final_time=1.0, x0_lower=[0, -1, 0], x0_upper=[2, 1, 0])
    tr = CVPTranscription(ocp, np.linspace(0, 1, 5),
                          {"kind": "linear", "shooting": shooting, "dt_max": 0.01, "sample_dt": 0.1})
    z = tr.initial_guess(np.full(5, 0.3), x0=[1.2, 0.1, 0.0])
    z = z + 0.01 * np.random.default_rng(1).standard_normal(z.size)
    g, Je, Ji = tr.jacobian(z)
    assert tr.free0.tolist() == [0, 1] and tr.bnd.m_eq == 2 and tr.bnd.m_ineq == 2
    for v in range(z.size):
        zp, zm = z.copy(), z.copy()
        zp[v] += 1e-6
        zm[v] -= 1e-6
        ep, em = tr.evaluate(zp), tr.evaluate(zm)
        np.testing.assert_allclose(g[v], (ep["f"] - em["f"]) / 2e-6, atol=1e-5)
        np.testing.assert_allclose(Je[:, v], (ep["ceq"] - em["ceq"]) / 2e-6, atol=1e-5)
        np.testing.assert_allclose(Ji[:, v], (ep["cin"] - em["cin"]) / 2e-6, atol=1e-5)
    if shooting == "multiple":
        Jse, Jsi = tr.sparse_jacobian(z)
        np.testing.assert_allclose(Jse.toarray(), Je, atol=1e-12)
        np.testing.assert_allclose(Jsi.toarray(), Ji, atol=1e-12)


def test_free_final_time_is_a_state_on_the_normalized_horizon_for_cvp():
    ocp = _energy_ocp(final_time=(0.5, 2.0))
    low = lower(ocp, normalize_time=True, t_guess=1.5)
    assert low.ocp.t_max == 1.0 and low.tf_col == 3 and low.ocp.x0[3] == 1.5
    assert (low.ocp.x0_lower[3], low.ocp.x0_upper[3]) == (0.5, 2.0)
    # dx/ds = t_f f: the same flight on either clock
    x = np.array([[1.0, 0.3, 0.0, 1.5]])
    np.testing.assert_allclose(low.ocp.dynamics(x, np.array([[2.0]]), np.array([0.5])),
                               [[0.45, 3.0, 3.0, 0.0]])
    assert not lower(ocp, normalize_time=False).ocp.x0.size == 4


def test_unset_scales_are_chosen_and_given_ones_kept():
    ocp = _energy_ocp(x_scale=[2.0, 1.0, 1.0])
    assert {"u_scale", "objective_scale"} <= ocp.unset_scales
    assert "x_scale" not in ocp.unset_scales
    assert "stop_scale" not in ocp.unset_scales          # no stop: no stop scale to choose
    t, X, U = guess_trajectory(ocp, lambda t: np.full((np.size(t), 1), -1.0))
    s = autoscaled(ocp, t, X, U)
    np.testing.assert_allclose(s.x_scale, [2.0, 1.0, 1.0])          # kept
    assert s.u_scale[0] == 20.0                                      # the control bound
    assert s.objective_scale == pytest.approx(0.5, rel=1e-9)         # J at the guess: 1/2 * 1^2 * 1
    assert s.boundary[0].scale.tolist() == pytest.approx([0.5, 1.0], rel=1e-6)   # |x_f| at the guess
    assert not s.unset_scales
    # a state that is zero along the guess falls back to 1
    assert autoscaled(_energy_ocp(), t, np.zeros_like(X), U).x_scale.tolist() == [1.0, 1.0, 1.0]


def test_cvp_defaults_follow_the_horizon_and_the_problem():
    from sqpglide.cvp.options import cvp_settings
    from sqpglide.ocp.options import preferred
    short = cvp_settings(_energy_ocp(), 11)
    assert short["dt_max"] == pytest.approx(1.0 / 500) and short["sample_dt"] == pytest.approx(1 / 200)
    own = _energy_ocp(preferred=(sg.CVPOptions(dt_max=0.01),))
    assert cvp_settings(own, 11, preferred(own, sg.CVPOptions))["dt_max"] == 0.01
    from sqpglide.sugv.range_problem import range_ocp
    sugv = range_ocp("reference", "thesis")
    assert cvp_settings(sugv, 20, preferred(sugv, sg.CVPOptions)) == {"dt_max": 0.1, "sample_dt": 1.0,
                                                                     "dense_window": 20.0}


@pytest.mark.parametrize("kw, match", [
    (dict(final_time=(2.0, 1.0)), r"OCP.final_time: need finite 0 <= lower < upper"),
    (dict(final_time=(0.0, np.inf)), r"OCP.final_time"),
    (dict(final_time=(0.5, 2.0), stop=lambda x: x[..., 0]),
     r"OCP.final_time: a free final time and a stopping"),
    (dict(x0_lower=[2.0, 0.0, 0.0], x0_upper=[3.0, 0.0, 0.0]), r"OCP.x0: the guess .* outside x0_lower"),
    (dict(x0_lower=[0.0, 0.0]), r"OCP.x0_lower: expected 3 values"),
    (dict(p_lower=[0.0]), r"OCP.p0: parameter bounds or scales without p0"),
    (dict(x0_lower=[0.0, 0.0, -1.0], x0_upper=[1.0, 0.0, 1.0]), r"quadrature state"),
])
def test_malformed_problem_fields_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        _energy_ocp(**kw)


@pytest.mark.parametrize("boundary, match", [
    (BoundaryConstraint("end", lambda x0, xf, tf: np.ones((2, 2))),
     r"BoundaryConstraint 'end'.fun: expected a vector"),
    (BoundaryConstraint("end", lambda x0, xf, tf: xf[:2], lower=[0, 0, 0]),
     r"BoundaryConstraint 'end'.lower: 3 values for 2 conditions"),
    (BoundaryConstraint("end", lambda x0, xf, tf: np.log(xf[:2] - 5)),
     r"BoundaryConstraint 'end'.fun: not finite"),
])
def test_malformed_boundary_functions_are_named_before_any_transcription(boundary, match):
    ocp = _energy_ocp(boundary=[boundary])
    with pytest.raises(ValueError, match=match):
        solve_collocation(ocp, u_guess=[0.0])
    with pytest.raises(ValueError, match=match):
        solve_cvp(ocp, 5, u_guess=[0.0])


def test_ipopt_twin_with_boundary_rows_agrees_with_the_scp():
    pytest.importorskip("casadi")
    from sqpglide.collocation.ipopt import solve_ipopt
    from sqpglide.problems.brachistochrone import GUESS, brachistochrone_ocp
    col = solve_collocation(brachistochrone_ocp(), **GUESS)
    ip = solve_ipopt(col.transcription, col.z)
    assert ip.success
    assert ip.fun == pytest.approx(col.nlp.fun, rel=1e-8)


def test_one_multiplier_sign_convention_for_sqp_scp_and_ipopt():
    """grad f = J_eq' l_eq + J_ineq' l_ineq + l_lower - l_upper with l_ineq >= 0, whichever
    solver answered: the SQP, the SCP and (if installed) IPOPT give the same multipliers."""
    import sqpglide as sg
    from sqpglide.collocation.scp_sparse import scp_sparse
    from test_collocation_sparse import _lq_riding_a_bound
    tr = LGTranscription(_lq_riding_a_bound(), np.linspace(0, 1, 5), 4)
    z0 = tr.initial_guess(u_const=[0.0])
    sqp = sg.minimize(**tr.nlp(), x0=z0)
    scp = scp_sparse(tr, z0)
    g, Je, Ji = tr.jacobian(scp.x)
    m = scp.multipliers
    assert np.max(np.abs(g - Je.T @ m["eq"] - Ji.T @ m["ineq"])) < 1e-5
    assert m["ineq"].min() >= 0 and m["ineq"].max() > 1e-2           # the bound is active
    np.testing.assert_allclose(m["eq"], sqp.multipliers["eq"], atol=1e-5)
    np.testing.assert_allclose(m["ineq"], sqp.multipliers["ineq"], atol=1e-5)
    try:
        from sqpglide.collocation.ipopt import solve_ipopt
        ip = solve_ipopt(tr, z0)
    except ImportError:
        return
    np.testing.assert_allclose(ip.multipliers["eq"], sqp.multipliers["eq"], atol=1e-5)
    np.testing.assert_allclose(ip.multipliers["ineq"], sqp.multipliers["ineq"], atol=1e-5)


def test_status_codes_mean_the_same_in_every_solver():
    import sqpglide as sg
    from sqpglide.collocation.cvxpy_scp import scp
    from sqpglide.collocation.scp_sparse import scp_sparse
    from sqpglide.errors import MEANINGS, MESSAGES, SCP_MESSAGES
    from test_collocation_sparse import _lq_riding_a_bound
    assert set(MEANINGS) == set(MESSAGES) == set(SCP_MESSAGES) == set(sg.Status)
    tr = LGTranscription(_lq_riding_a_bound(), np.linspace(0, 1, 5), 4)
    z0 = tr.initial_guess(u_const=[0.0])
    sqp = sg.minimize(**tr.nlp(), x0=z0, options={"maxiter": 2})
    sparse = scp_sparse(tr, z0, maxiter=2)
    small = scp(tr, z0, maxiter=2)
    for res in (sqp, sparse, small):
        assert res.status is sg.Status.MAXITER and not res.success
        assert res.message == SCP_MESSAGES[sg.Status.MAXITER] == MESSAGES[sg.Status.MAXITER]


def test_piecewise_resimulation_restarts_at_mesh_points():
    """x' = x + u on [0, 2] (unstable, growth e^t): from exact mesh-point states the restarted
    re-simulation has no restart defect and reproduces the exact end state, while an open-loop
    re-simulation from a start off by 1e-4 misses it by e^2 times that; a start off by 1e-4 at
    one mesh point shows as gaps at it (1e-4) and at the next (1e-4 e^0.25, the largest)."""
    from sqpglide.ocp.verify import dense_verify, piecewise_verify
    ocp = OCP(dynamics=lambda x, u, t: x + u, x0=[1.0], t_max=2.0, u_lower=[-1.0], u_upper=[1.0],
              objective=lambda xf, tf: xf[0])
    u = lambda t: np.full_like(np.asarray(t, dtype=float), -0.5)[..., None]   # noqa: E731
    exact = lambda t: 0.5 + 0.5 * np.exp(t)                                     # noqa: E731
    t_mesh = np.linspace(0.0, 2.0, 9)
    starts = exact(t_mesh)[:, None]
    pw = piecewise_verify(ocp, u, t_mesh, starts, dt=1e-3)
    assert pw["restart_defect"] < 1e-10 and abs(pw["x_f"][0] - exact(2.0)) < 1e-9
    off = dense_verify(ocp, u, 1e-3, x0=[1.0 + 1e-4])
    assert abs(off["x_f"][0] - exact(2.0)) == pytest.approx(1e-4 * np.exp(2.0), rel=1e-3)
    starts[3, 0] += 1e-4
    pw = piecewise_verify(ocp, u, t_mesh, starts, dt=1e-3)
    size = 1.0 + np.max(np.abs(pw["X"]))
    assert pw["restart_defect"] == pytest.approx(1e-4 * np.exp(0.25) / size, rel=1e-3)
    assert pw["restart_defect_at"] == pytest.approx(t_mesh[4])


def test_both_transfers_refine_to_the_same_optimum_and_an_unknown_one_is_refused_first():
    """A refined mesh starts from the previous polynomials (the default) or from a re-simulation
    (``transfer="simulate"``, here as the problem's preferred setting): the same optimum either
    way (the CSTR, refined twice); a misspelt transfer is refused before anything is solved."""
    from dataclasses import replace

    from sqpglide.problems import cstr_ocp
    by = {how: solve_collocation(replace(cstr_ocp(), preferred=(sg.CollocationOptions(transfer=how),)),
                                 {"max_refinements": 2})
          for how in ("polynomials", "simulate")}
    assert all(len(r.history) == 3 for r in by.values())
    assert by["polynomials"].objective == pytest.approx(by["simulate"].objective, rel=1e-7)
    with pytest.raises(ValueError, match=r"collocation options: transfer must be one of"):
        solve_collocation(_energy_ocp(), {"transfer": "simulated"}, u_guess=[0.0])


def test_cvp_time_spans_are_in_the_problems_time_with_a_free_final_time():
    """dt_max and sample_dt given to solve_cvp are seconds of the problem: on the normalized
    horizon of a free final time they become fractions of t_f's upper bound, as the problem's
    own defaults do."""
    ocp = _energy_ocp(final_time=(0.5, 2.0),
                      path=[PathConstraint("speed", lambda x, u, t: x[..., 1], -10.0, 10.0)])
    low = lower(ocp, normalize_time=True, t_guess=1.0)
    assert low.span(0.5) == pytest.approx(0.25) and low.span(None) is None
    assert lower(_energy_ocp(), normalize_time=True).span(0.5) == 0.5
    res = solve_cvp(ocp, np.linspace(0.0, 1.0, 3),
                    {"kind": "linear", "dt_max": 0.02, "sample_dt": 0.5, "dense_window": 0.0,
                     "sqp": {"maxiter": 1}}, u_guess=[0.0], t_guess=1.0)
    tr = res.transcription
    assert max(iv.dt for iv in tr.intervals) == pytest.approx(0.01)
    same = CVPTranscription(tr.ocp, tr.nodes,
                            {"kind": "linear", "dt_max": 0.01, "sample_dt": 0.25, "dense_window": 0.0})
    coarse = CVPTranscription(tr.ocp, tr.nodes,
                              {"kind": "linear", "dt_max": 0.01, "sample_dt": 0.5, "dense_window": 0.0})
    assert tr.m_ineq == same.m_ineq > coarse.m_ineq


def _bryson_denham_with_a_running_cost():
    L = 1.0 / 9.0
    return OCP(dynamics=lambda x, u, t: np.stack([x[..., 1], u[..., 0]], axis=-1), x0=[0.0, 1.0],
               final_time=1.0, u_lower=[-np.inf], u_upper=[np.inf], objective=lambda xf, tf: 0.0,
               running_cost=lambda x, u, t: 0.5 * u[..., 0] ** 2,
               path=[PathConstraint("x <= l", lambda x, u, t: x[..., 0], upper=L)],
               boundary=[BoundaryConstraint("end", lambda x0, xf, tf: xf - np.array([0.0, -1.0]))])


def test_a_running_cost_gives_what_a_hand_made_quadrature_state_gives():
    """Bryson-Denham with L = u^2/2 stated as ``running_cost``: by collocation and by CVP the
    objective of the gallery's formulation (a quadrature state by hand) on the same grid, to 1e-9,
    and the analytic 4 within each method's accuracy; the results show the problem's two states."""
    from sqpglide.problems import GALLERY
    gp = GALLERY["bryson_denham"]
    ref_col, ref_cvp = solve_collocation(gp.make(), **gp.guess), solve_cvp(gp.make(), 21, **gp.guess)
    col = solve_collocation(_bryson_denham_with_a_running_cost(), u_guess=[0.0])
    cvp = solve_cvp(_bryson_denham_with_a_running_cost(), 21, u_guess=[0.0])
    assert col.converged and col.verified and cvp.converged and cvp.verified
    assert col.objective == pytest.approx(ref_col.objective, rel=1e-9)
    assert cvp.objective == pytest.approx(ref_cvp.objective, rel=1e-9)
    assert col.objective == pytest.approx(4.0, rel=1e-6) and cvp.objective == pytest.approx(4.0, rel=1e-3)
    assert col.state(np.array([0.0, 0.5])).shape == (2, 2) == cvp.state(np.array([0.0, 0.5])).shape


def test_a_problem_without_controls_fits_its_parameter():
    """x' = -k x, x(0) = 1, fitted to exp(-0.7 t) on [0, 2] by the running cost (x - data)^2, no
    controls: both methods find k = 0.7 with the residual near zero, certified and verified, and
    the interior point raises no warning on the fixed control it is given."""
    import warnings
    fit = OCP(dynamics=lambda x, u, t, p: -p[..., :1] * x, x0=[1.0], final_time=2.0,
              objective=lambda xf, tf, p: 0.0,
              running_cost=lambda x, u, t, p: (x[..., 0] - np.exp(-0.7 * t)) ** 2,
              p0=[0.2], p_lower=[0.0], p_upper=[5.0])
    assert fit.n_u == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        col = solve_collocation(fit)
    cvp = solve_cvp(fit, 11)
    for res in (col, cvp):
        assert res.converged and res.verified, res.diagnosis
        assert res.parameters[0] == pytest.approx(0.7, rel=1e-5)
        assert abs(res.objective) < 1e-10
        assert res.control(np.array([0.1, 0.2])).shape == (2, 0)


def test_controls_and_running_costs_are_checked_by_name():
    f = lambda x, u, t: -x
    with pytest.raises(ValueError, match="^OCP.u_lower/u_upper: give both"):
        OCP(dynamics=f, x0=[1.0], final_time=1.0, u_lower=[0.0], objective=lambda xf, tf: 0.0)
    with pytest.raises(ValueError, match="^OCP.running_cost: expected a callable"):
        OCP(dynamics=f, x0=[1.0], final_time=1.0, objective=lambda xf, tf: 0.0, running_cost=3.0)


# --- interior-time terms (OCP.interior_times, OCP.interior_cost) ------------------------------------

def test_a_parameter_estimation_with_interior_time_terms_by_collocation():
    """The alpha-pinene problem (COPS 3.0): seven measurements as interior-time terms, the eighth
    at t_f, five rate constants, no control.  Collocation with default settings certifies the
    optimum an independent method finds (SciPy's least squares on a BDF integration), with the
    same rate constants, and the dense re-simulation reproduces the objective; COPS' six
    digits (19.8721, truncated) agree."""
    import warnings
    from sqpglide.problems.pinene import COPS_OPTIMUM, TAU, pinene_ocp, pinene_reference
    ref = pinene_reference()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        col = solve_collocation(pinene_ocp())
    assert col.converged and col.hp_reason == "tolerance" and col.verified
    assert col.objective == pytest.approx(ref["objective"], rel=1e-7)
    assert col.parameters == pytest.approx(ref["p"], rel=1e-5)
    assert np.floor(col.objective * 1e4) / 1e4 == COPS_OPTIMUM          # COPS truncates
    assert col.verification["objective_gap"] <= 1e-6
    fr = np.asarray(col.mesh)
    assert all(np.isclose(fr, t / TAU[-1], rtol=0.0, atol=1e-12).any() for t in TAU[:-1])


def test_the_interior_cost_enters_the_gradient_and_the_hessian():
    """On a first pinene mesh away from the optimum, the objective gradient of the sparse
    Jacobian and the Hessian block of the interior cost agree with differences of the NLP's
    objective (the cost is quadratic in the states: second differences are exact to rounding)."""
    from sqpglide.collocation.derivatives import interior_hessian_block
    from sqpglide.problems.pinene import pinene_ocp
    col = solve_collocation(pinene_ocp(), {"max_refinements": 0, "feasibility_refinements": 0},
                            solve=lambda tr, z: _Start(z))
    tr = col.transcription
    z = col.z + 0.01 * np.random.default_rng(3).normal(size=col.z.size)
    g = sparse_jacobian(tr, z)[0]
    h = 1e-6
    for j in [*tr.layout.start_cols[tr.interior_intervals].ravel()[::7], tr.layout.start_cols[-1][0]]:
        e = np.zeros(z.size); e[j] = h
        fd = (tr.evaluate(z + e)["f"] - tr.evaluate(z - e)["f"]) / (2 * h)
        assert g[j] == pytest.approx(fd, rel=1e-6, abs=1e-9)
    cols, H = interior_hessian_block(tr, z, np.zeros(tr.layout.m_eq), np.zeros(tr.layout.m_ineq))
    k = cols.size // 2
    ek = np.zeros(z.size); ek[cols[k]] = 1e-3
    second = (tr.evaluate(z + ek)["f"] - 2 * tr.evaluate(z)["f"] + tr.evaluate(z - ek)["f"]) / 1e-6
    assert H[k, k] == pytest.approx(second, rel=1e-5)


class _Start:
    """A 'solve' that returns its start."""
    def __init__(self, z):
        self.x, self.fun, self.success, self.nit = z, 0.0, False, 0


@pytest.mark.parametrize("change, field", [
    ({"interior_times": (3.0, 2.0)}, "OCP.interior_times"),
    ({"interior_times": (0.0, 1.0)}, "OCP.interior_times"),
    ({"interior_times": (1.0, 36420.0)}, "OCP.interior_times"),
    ({"interior_cost": None}, "OCP.interior_times: given without"),
    ({"final_time": (100.0, 40000.0)}, "OCP.interior_times"),
])
def test_interior_times_are_checked_when_the_problem_is_made(change, field):
    import dataclasses
    from sqpglide.problems.pinene import pinene_ocp
    base = pinene_ocp()
    kw = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)
          if f.init and f.name != "unset_scales"}
    kw.update(x_scale=None, objective_scale=None, **change)
    with pytest.raises(ValueError, match=field.replace("/", ".")) as err:
        OCP(**kw)
    assert "\n" not in str(err.value)


def test_a_parameter_estimation_with_interior_time_terms_by_cvp():
    """The same problem by CVP with default settings on 21 nodes (the seven interior times
    added as shooting nodes): a KKT certificate at the collocation's optimum, the rate constants
    the independent reference finds; the interior term's gradient in the shooting states
    agrees with central differences of the NLP's objective."""
    from sqpglide.problems.pinene import TAU, pinene_ocp, pinene_reference
    ref = pinene_reference()
    res = solve_cvp(pinene_ocp(), 21)
    assert res.converged and res.nlp.certificate == "kkt" and res.verified
    assert res.objective == pytest.approx(ref["objective"], rel=1e-7)
    assert res.parameters == pytest.approx(ref["p"], rel=1e-4)
    assert all(np.isclose(res.transcription.nodes, t).any() for t in TAU[:-1])
    tr = res.transcription
    z = res.z * (1.0 + 0.01 * np.random.default_rng(5).normal(size=res.z.size))
    g = tr.jacobian(z)[0]
    for v in tr.interior_cols.ravel()[::6]:
        h = 1e-6 * max(1.0, abs(z[v]))
        zp, zm = z.copy(), z.copy()
        zp[v] += h
        zm[v] -= h
        fd = (tr.evaluate(zp)["f"] - tr.evaluate(zm)["f"]) / (2 * h)
        assert g[v] == pytest.approx(fd, rel=1e-4, abs=1e-8)


def test_solve_cvp_refuses_interior_time_terms_on_quadrature_states_in_one_line():
    """The CVP reads the states at interior times from its shooting states, which quadrature
    states are not."""
    ocp = OCP(dynamics=lambda x, u, t: np.stack([u[..., 0], u[..., 0] ** 2], -1), x0=[0.0, 0.0],
              final_time=1.0, u_lower=[-1.0], u_upper=[1.0], objective=lambda xf, tf: xf[1], quadrature=(1,),
              interior_times=(0.5,), interior_cost=lambda X: (X[0, 0] - 0.3) ** 2)
    with pytest.raises(ValueError, match="OCP.interior_times: solve_cvp reads") as err:
        solve_cvp(ocp, 11)
    assert "\n" not in str(err.value)
