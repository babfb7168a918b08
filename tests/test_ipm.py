"""The interior-point method of the collocation NLP: IPOPT's optimum on the same NLPs, the
Hessian it needs, its options and its fallback."""
import numpy as np
import pytest

from sqpglide import Status, solve_collocation
from sqpglide.collocation.derivatives import sparse_jacobian, terminal_hessian_block
from sqpglide.collocation.ipm import IPMOptions, ipm
from sqpglide.collocation.derivatives import block_matrix, hessian_parts
from sqpglide.collocation.scp_sparse import scp_sparse
from sqpglide.problems import GALLERY, design_parameter

from test_collocation_sparse import lagrangian_hessian_by_differences


def _first_mesh(name):
    """The transcription of a gallery problem's first mesh (scales as the pipeline chooses
    them) and the pipeline's initial guess on it."""
    entry = GALLERY[name]
    col = solve_collocation(entry.make(), {"max_refinements": 0, "feasibility_refinements": 0},
                            solve=lambda tr, z: _Stub(z), **entry.guess)
    return col.transcription, col.z


class _Stub:
    """A 'solve' that returns its start: the pipeline's first guess, unsolved."""
    def __init__(self, z):
        self.x, self.fun, self.success, self.nit = z, 0.0, False, 0


@pytest.mark.parametrize("name, most", [("goddard", 40), ("cstr", 40), ("hyper_sensitive", 40),
                                        ("design_parameter", 15)])
def test_the_interior_point_reaches_ipopts_optimum_of_the_same_nlp(name, most):
    """From the same guess, a KKT certificate at IPOPT's optimum.  On Goddard's first mesh the
    SCP ends at its 300-iteration limit with the objective 7e-3 short of it."""
    pytest.importorskip("casadi")
    from sqpglide.collocation.ipopt import solve_ipopt
    tr, z0 = _first_mesh(name)
    ours, ref = ipm(tr, z0), solve_ipopt(tr, z0)
    assert ours.success and ref.success
    assert ours.kkt["stationarity"] <= 1e-6 and ours.maxcv <= 1e-7
    assert ours.fun == pytest.approx(ref.fun, rel=1e-7, abs=1e-9)
    assert ours.nit <= most


def test_the_interior_point_and_the_scp_find_the_static_parameter():
    """p = u = 1/2, J = 1/4 (analytic), by both NLP solvers on the same mesh."""
    tr, z0 = _first_mesh("design_parameter")
    a, b = ipm(tr, z0), scp_sparse(tr, z0, maxiter=300)
    assert a.success and b.success
    assert a.fun == pytest.approx(b.fun, rel=1e-8)
    col = solve_collocation(design_parameter.design_parameter_ocp(), **design_parameter.GUESS)
    assert col.converged and col.objective == pytest.approx(0.25, rel=1e-8)
    assert {h["solver"] for h in col.history} == {"ipm"}


def test_the_terminal_functions_complete_the_lagrangian_hessian():
    """The point blocks miss the curvature of the terminal objective 1/2 p^2 in the final state;
    with the terminal block the matrix is the Hessian of the Lagrangian on every column
    (against differences of its gradient)."""
    tr, z = _first_mesh("design_parameter")
    rng = np.random.default_rng(2)
    z = z + 1e-2 * rng.standard_normal(z.size)
    e = tr.evaluate(z)
    nu, lam = rng.standard_normal(e["ceq"].size), rng.random(e["cin"].size)
    _, _, _, info = sparse_jacobian(tr, z)
    blocks, extra = hessian_parts(tr, z, nu, lam, info)
    without = block_matrix(tr, blocks, 0.0, extra).toarray()
    H = block_matrix(tr, blocks, 0.0, [*extra, terminal_hessian_block(tr, z, nu, lam, info)]).toarray()
    Hfd = lagrangian_hessian_by_differences(tr, z, nu, lam)
    scale = np.max(np.abs(Hfd))
    assert np.max(np.abs(H - Hfd)) < 1e-3 * scale
    assert np.max(np.abs(without - Hfd)) > 0.1 * scale


def test_unknown_or_bad_ipm_settings_are_refused_by_name_before_solving():
    with pytest.raises(ValueError, match="bogus"):
        IPMOptions.of({"bogus": 1})
    with pytest.raises(ValueError, match="mu_init"):
        IPMOptions(mu_init=-1.0)
    with pytest.raises(ValueError, match="maxiter"):
        IPMOptions(maxiter=0)
    calls = []

    def never(tr, z):
        calls.append(1)
        raise AssertionError("solved")
    ocp = design_parameter.design_parameter_ocp()
    with pytest.raises(ValueError, match="nlp"):
        solve_collocation(ocp, {"nlp": "newton"}, **design_parameter.GUESS)
    with pytest.raises(ValueError, match="bogus"):
        solve_collocation(ocp, {"ipm": {"bogus": 1}}, **design_parameter.GUESS)
    assert not calls


def test_a_mesh_where_the_interior_point_finds_no_optimum_falls_back_to_the_scp():
    """Two interior-point iterations are not enough on the CSTR's first mesh: the SCP takes
    over from the same guess, the history says so, and the optimum is the same."""
    entry = GALLERY["cstr"]
    short = solve_collocation(entry.make(),
                              {"max_refinements": 0, "feasibility_refinements": 0, "ipm": {"maxiter": 2}},
                              **entry.guess)
    full = solve_collocation(entry.make(), {"max_refinements": 0, "feasibility_refinements": 0},
                             **entry.guess)
    assert [h["solver"] for h in short.history] == ["scp_sparse"]
    assert [h["solver"] for h in full.history] == ["ipm"]
    assert short.nlp.fallback_from.startswith("Iteration limit")
    assert short.nlp.success and short.nlp.fun == pytest.approx(full.nlp.fun, rel=1e-6)


def test_a_fixed_control_is_a_parameter_and_raises_no_warning():
    """The brachistochrone with a second control fixed by its bounds (lower = upper = 0, a
    variable on both its bounds) and its initial state a "free" one with equal bounds: the
    interior point treats the
    fixed entries as parameters (no barrier term, no step; IPOPT's make_parameter), raises no
    RuntimeWarning, and reaches the cycloid's time on every mesh without the SCP fallback."""
    import warnings
    import sqpglide as sg
    from sqpglide.problems.brachistochrone import END, G, START, brachistochrone_time

    def dyn(x, u, t):
        v, th = x[..., 2], u[..., 0]
        return np.stack([v * np.sin(th), -v * np.cos(th), G * np.cos(th) + 0.0 * u[..., 1]], axis=-1)
    ocp = sg.OCP(dynamics=dyn, x0=[START[0], START[1], 0.0], final_time=(0.5, 10.0),
                 u_lower=[0.0, 0.0], u_upper=[np.pi, 0.0], x0_lower=[START[0], START[1], 0.0],
                 x0_upper=[START[0], START[1], 0.0],
                 objective=lambda xf, tf: tf,
                 boundary=[sg.BoundaryConstraint("end", lambda x0, xf, tf: xf[:2] - np.asarray(END))])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = solve_collocation(ocp, u_guess=[1.0, 0.0], t_guess=2.0)
    assert res.converged and {h["solver"] for h in res.mesh_history} == {"ipm"}
    assert res.t_f == pytest.approx(brachistochrone_time(), rel=1e-8)
    assert np.all(res.control(np.linspace(0.0, res.t_f, 7))[:, 1] == 0.0)


def _scattered_start(name, seed=0):
    """A gallery problem's first mesh and its guess scattered by unit-relative normal noise
    (clipped to the bounds): far from feasible."""
    from sqpglide.collocation.scp_core import bound_arrays
    tr, z0 = _first_mesh(name)
    lb, ub = bound_arrays(tr)
    rng = np.random.default_rng(seed)
    return tr, z0, np.clip(z0 + rng.normal(0.0, 1.0, z0.size) * np.maximum(1.0, np.abs(z0)), lb, ub)


def test_the_restoration_phase_recovers_where_the_line_search_fails():
    """The minimum-time double integrator's first mesh from a scattered start: without the
    restoration phase the line search fails at the second iteration (the step cut below
    alpha_min) with t_f at 5 % of its optimum; with it the phase reduces the violation, the
    original iterations resume (rows after the phase) and end certified at the optimum the
    unscattered start reaches."""
    tr, z0, z = _scattered_start("min_time")
    plain = ipm(tr, z, restoration=False)
    assert plain.status == Status.NO_STEP and plain.history[-1]["stop"] == "no_step"
    res, ref = ipm(tr, z), ipm(tr, z0)
    assert res.success and ref.success and res.kkt["stationarity"] <= 1e-6
    assert res.fun == pytest.approx(ref.fun, rel=1e-8)
    phases = [h.get("phase") == "restoration" for h in res.history]
    entered = [k for k, h in enumerate(res.history) if h.get("stop") == "restoration"]
    assert entered and any(phases)
    back = [k for k, h in enumerate(res.history) if h.get("stop") == "success"]
    assert back and all(k > entered[0] for k in back)
    after = res.history[back[-1] + 1:]
    assert after and not any(h.get("phase") for h in after) and after[-1]["stop"] == "kkt"
    # every restoration row that ends the phase has the original violation reduced by KAPPA_RESTO
    for k, j in zip(entered, back):
        assert res.history[j]["cv"] < res.history[k]["cv"]


def test_a_restoration_phase_entered_at_a_warm_starts_mu_returns_a_feasible_point():
    """Bryson-Denham's first mesh with its path rows backed off (x <= 1/9 - 0.05, as a
    feasibility round tightens them) from the optimum of the untightened rows, which violates
    them: entered at the warm start's mu (WARM_MU) the restoration phase returns a point whose
    largest violation is within that barrier problem's tolerance, KAPPA_EPS mu; entered at the
    cold start's mu it returns once the violation is reduced by KAPPA_RESTO and the filter
    accepts; both runs then end certified at the optimum a cold start from the pipeline's guess
    finds."""
    from sqpglide.collocation.ipm import (KAPPA_EPS, KAPPA_RESTO, RHO_RESTO, WARM_MU, InteriorPoint,
                                          Restoration)
    from sqpglide.collocation.mesh import hessian_start
    from sqpglide.collocation.transcription import LGTranscription
    tr, z0 = _first_mesh("bryson_denham")
    loose = ipm(tr, z0)
    tight = LGTranscription(tr.ocp, np.asarray(tr.s), list(tr.degrees),
                            path_margins=np.full(tr.path_margins.shape, 0.05))
    ref = ipm(tight, z0)
    assert loose.success and ref.success and ref.fun > loose.fun + 1.0
    warm = hessian_start(tr, loose, tight, loose.x)
    for start in (warm, None):
        run = InteriorPoint(tight, loose.x, IPMOptions(), warm=start)
        assert (run.mu <= WARM_MU) == (start is not None)
        theta0 = run.theta
        # the phase starts on or beyond its central path: w at least mu_R / RHO_RESTO inside its
        # bounds (the warm start leaves it WARM_PUSH from them), z_l (w - L) >= mu_R below the cap
        resto = Restoration(run)
        nw, fl = run.w.size, run.fl
        gap = (resto.w[:nw] - run.L)[fl]
        assert resto.mu >= theta0 / run.c.size and np.all(gap >= 0.99 * resto.mu / RHO_RESTO)
        if start is not None:
            assert np.min((run.w - run.L)[fl]) < 0.01 * resto.mu / RHO_RESTO
        zl = resto.zl[:nw][fl]
        below_cap = zl < RHO_RESTO
        assert below_cap.any() and np.all(zl <= RHO_RESTO)
        assert np.all(zl[below_cap] * gap[below_cap] >= resto.mu * (1.0 - 1e-12))
        assert theta0 > 0.1 and not run.restore(0, 0.0)       # the phase succeeded: resume
        worst = float(np.max(np.abs(run.c)))
        assert run.theta <= KAPPA_RESTO * theta0
        if start is None:         # the cold phase stopped early, not at feasibility
            assert worst > 1e3 * KAPPA_EPS * WARM_MU
        else:                     # within the barrier problem's own tolerance
            assert worst <= KAPPA_EPS * WARM_MU
        while run.nit < run.o.maxiter and not run.iteration(run.nit):
            pass
        res = run.result()
        assert res.success and res.fun == pytest.approx(ref.fun, rel=1e-8)


def test_a_soft_restoration_step_lowers_the_primal_dual_error_or_changes_nothing():
    """Van der Pol's first mesh from a scattered start: the line search fails at a point where
    the fraction-to-the-boundary step, though the filter refuses it, lowers the barrier
    problem's primal-dual system error by SOFT_REDUCTION, and the soft restoration phase takes
    it; a soft step it refuses leaves the iterate and the iteration count as they were; the
    run ends certified at the optimum of the pipeline's own start."""
    from sqpglide.collocation.ipm import SOFT_REDUCTION, InteriorPoint
    tr, z0, z = _scattered_start("van_der_pol", seed=2)
    ref = ipm(tr, z0)
    seen = []

    class Watched(InteriorPoint):
        def soft_step(self, it, steps, alpha, delta_w):
            before, w, nit, rows = self.system_error(self.mu), self.w.copy(), self.nit, len(self.history)
            took = super().soft_step(it, steps, alpha, delta_w)
            kind = self.history[-1].get("soft") if took else None
            seen.append((took, kind, before, self.system_error(self.mu), np.array_equal(self.w, w),
                         self.nit - nit, len(self.history) - rows))
            return took

    run = Watched(tr, z, IPMOptions())
    with np.errstate(all="ignore"):
        while run.nit < run.o.maxiter and not run.iteration(run.nit):
            pass
    res = run.result()
    taken = [s for s in seen if s[1] == "error"]
    assert taken, seen
    for _, _, before, after, _, nit, rows in taken:
        assert after <= SOFT_REDUCTION * before and nit == 1 and rows == 1
    for _, _, before, after, same, nit, rows in (s for s in seen if not s[0]):
        assert same and after == before and nit == 0 and rows == 0
    assert ref.success and res.success and res.fun == pytest.approx(ref.fun, rel=1e-8)


def test_an_infeasible_problem_ends_in_the_restoration_phase():
    """The double integrator cannot reach the origin from x = 1 in less than 2 s with |u| <= 1:
    with t_f <= 1 the restoration phase converges to a point of least violation, not zero
    (Status.INFEASIBLE), and says so."""
    from sqpglide.problems.min_time import GUESS, min_time_ocp
    col = solve_collocation(min_time_ocp(t_bounds=(0.1, 1.0)),
                            {"max_refinements": 0, "feasibility_refinements": 0},
                            solve=lambda tr, z: _Stub(z), **{**GUESS, "t_guess": 0.9})
    res = ipm(col.transcription, col.z)
    assert res.status == Status.INFEASIBLE and not res.success
    assert "infeasible" in res.message and res.maxcv > 0.1


def _landing(path_lower: float = 0.0):
    """x'' = u from (x, v) = (1, 0) to x(1) = 0 (v free), minimize 1/2 int u^2, x >= path_lower:
    u = 3 t - 3, x = 1 - 3 t^2 / 2 + t^3 / 2 > 0 before t = 1, J = 3 / 2."""
    from sqpglide.ocp.problem import OCP, BoundaryConstraint, PathConstraint
    return OCP(dynamics=lambda x, u, t: np.stack([x[..., 1], u[..., 0], 0.5 * u[..., 0] ** 2], axis=-1),
               x0=[1.0, 0.0, 0.0], final_time=1.0, u_lower=[-10.0], u_upper=[10.0],
               objective=lambda xf, tf: xf[2], quadrature=(2,),
               path=[PathConstraint("x", lambda x, u, t: x[..., 0], lower=path_lower)],
               boundary=[BoundaryConstraint("land", lambda x0, xf, tf: xf[:1])], name="landing")


def test_a_path_row_at_t_f_that_repeats_a_terminal_equality_is_left_out():
    """x >= 0 on the flight and x(1) = 0: a check row of x >= 0 at t_f would be active with the
    terminal row, their gradients parallel.  It is left out (the other check points stay), the
    interior point certifies the optimum J = 3/2, and its multipliers stay bounded.  With the
    row (the transcription told that nothing repeats), the multipliers of the pair grow without
    bound as mu falls (to 1e14 here, where the certificate's scaling by 1 + |y| then passes a
    point 2e-5 from the optimum).  A path bound at another value (x >= -1) repeats nothing, and neither does
    the SUGV's first-crossing problem; its closure does."""
    import sqpglide.collocation.transcription as T
    from sqpglide.collocation.transcription import LGTranscription
    from sqpglide.ocp.verify import repeated_at_final_time
    from sqpglide.sugv.range_problem import range_ocp
    from sqpglide.sugv.vehicle import get_airframe, get_scenario
    ocp = _landing()
    assert repeated_at_final_time(ocp) == {"x"} and not repeated_at_final_time(_landing(-1.0))
    af, sc = get_airframe("reference"), get_scenario("thesis")
    assert repeated_at_final_time(range_ocp(af, sc, formulation="ground_arc")) == {"h"}
    assert not repeated_at_final_time(range_ocp(af, sc, formulation="first_crossing"))
    mesh = np.linspace(0.0, 1.0, 5)
    tr = LGTranscription(ocp, mesh, 4, path_checks=True)
    other = LGTranscription(_landing(-1.0), mesh, 4, path_checks=True)
    assert tr.checks[-1]["tau"].size == other.checks[-1]["tau"].size - 1 and tr.checks[-1]["tau"][-1] < 1.0
    assert all(a["tau"].size == b["tau"].size for a, b in zip(tr.checks[:-1], other.checks[:-1]))
    z0 = np.zeros(tr.n_var)
    res = ipm(tr, z0)
    assert res.success and res.fun == pytest.approx(1.5, rel=1e-9)
    assert np.max(np.abs(res.multipliers["eq"])) < 10.0       # the terminal row's: |v(1)| * 2 = 3
    original = T.repeated_at_final_time
    try:
        T.repeated_at_final_time = lambda ocp: frozenset()
        kept = LGTranscription(ocp, mesh, 4, path_checks=True)
    finally:
        T.repeated_at_final_time = original
    assert kept.checks[-1]["tau"][-1] == 1.0
    worst = ipm(kept, z0)
    assert np.max(np.abs(worst.multipliers["eq"])) > 1e6 and np.max(np.abs(worst.multipliers["ineq"])) > 1e6


def test_the_dense_check_judges_the_final_state_of_a_repeated_path_constraint_by_the_equality():
    """On the landing problem the final state's x is the terminal equality's: a flight that ends
    2 mm below x = 0 violates the path constraint x >= 0 nowhere before t_f and the terminal
    row by 2 mm (judged by its own tolerance), while the same 2 mm one sample earlier is a path
    violation; a path bound at another value (x >= -1) is judged at every sample."""
    from sqpglide.ocp.verify import trajectory_report
    t = np.linspace(0.0, 1.0, 11)
    X = np.zeros((t.size, 3))
    X[:, 0] = 1.0 - t - 0.002 * t ** 8
    us = np.zeros((t.size, 1))
    rep = trajectory_report(_landing(), t, X, us, X[0])
    assert rep["violations"]["x"]["max_violation"] == 0.0
    assert rep["violations"]["boundary:land"]["max_violation"] == pytest.approx(0.002)
    early = X.copy()
    early[-2, 0] = -0.002
    worst = trajectory_report(_landing(), t, early, us, X[0])["violations"]["x"]["max_violation"]
    assert worst == pytest.approx(0.002)
    X[-1, 0] = -1.002
    assert trajectory_report(_landing(-1.0), t, X, us, X[0])["violations"]["x"]["max_violation"] == \
        pytest.approx(0.002)


def test_the_cvp_samples_no_path_row_at_t_f_that_repeats_a_terminal_equality():
    """The landing problem by CVP: every shooting interval samples its end, except the last where
    x >= 0 repeats x(1) = 0 (with x >= -1 it samples it too); the SQP certifies J = 3/2, the
    optimum of the problem."""
    from sqpglide.cvp.solve import solve_cvp
    from sqpglide.cvp.transcription import CVPTranscription
    nodes = np.linspace(0.0, 1.0, 11)
    opts = {"kind": "linear"}
    tr, other = CVPTranscription(_landing(), nodes, opts), CVPTranscription(_landing(-1.0), nodes, opts)
    last, ref = tr.intervals[-1], other.intervals[-1]
    assert not tr.end_sampled and other.end_sampled
    assert ref.samples[-1] == ref.n and ref.n not in last.samples
    assert all(np.array_equal(a.samples, b.samples) for a, b in zip(tr.intervals[:-1], other.intervals[:-1]))
    res = solve_cvp(_landing(), nodes, opts)
    assert res.converged and res.objective == pytest.approx(1.5, rel=1e-6)


def test_on_the_sugvs_first_mesh_the_interior_points_optimum_is_the_one_both_solvers_accept():
    """The range problem's first mesh (the run's settings): the SCP, started at the interior
    point's optimum, accepts it without a step; started at the SCP's own stop, the interior point
    returns to that optimum, which is at least as far as the SCP's (docs/ocp.md: the SCP stops
    within its KKT tolerance on a flat valley whose floor carries the elevator's oscillation)."""
    from sqpglide.collocation.options import CollocationOptions
    from sqpglide.ocp.options import preferred
    from sqpglide.runs.config import RunConfig
    from sqpglide.runs.runners import collocation_guess, collocation_options
    from sqpglide.sugv.range_problem import range_ocp
    from sqpglide.sugv.vehicle import get_airframe, get_scenario
    af, sc = get_airframe("reference"), get_scenario("thesis")
    ocp = range_ocp(af, sc)
    opts = {**collocation_options(RunConfig()), "max_refinements": 0, "feasibility_refinements": 0}
    col = solve_collocation(ocp, opts, solve=lambda tr, z: _Stub(z), **collocation_guess(af, sc))
    tr, z0 = col.transcription, col.z
    scp = preferred(ocp, CollocationOptions, opts).scp          # the SCP settings the run's meshes get
    ours, theirs = ipm(tr, z0), scp_sparse(tr, z0, scp)
    assert ours.success and theirs.success
    assert ours.fun <= theirs.fun + 1e-12 * abs(theirs.fun)
    accepted = scp_sparse(tr, ours.x, scp)
    assert accepted.success and accepted.nit == 0 and accepted.fun == ours.fun
    back = ipm(tr, theirs.x)
    assert back.success and abs(back.fun - ours.fun) <= 1e-9 * abs(ours.fun)
