"""Exact CVP sensitivities (``CVPOptions.sensitivities="exact"``): the model's Jacobians against
the CasADi twin, the tangent RK4 against the complex step of the RK4 itself, and the NLP's
Jacobian against central differences on every thesis run's grid, the closure and gallery
problems."""
from dataclasses import replace

import numpy as np
import pytest

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.cvp.options import CVPOptions
from sqpglide.cvp.solve import node_grid, on_horizon
from sqpglide.cvp.transcription import CVPTranscription
from sqpglide.ocp.lowering import autoscaled, guess_control, guess_trajectory, lower
from sqpglide.ocp.options import preferred
from sqpglide.ocp.problem import OCP, PathConstraint
from sqpglide.ocp.tangents import Derivatives, Tangents, rk4_tangent
from sqpglide.problems import GALLERY, skim_ocp
from sqpglide.sugv.integrator import integrate_tangent
from sqpglide.sugv.model import params as P
from sqpglide.sugv.model.jacobian import load_factor_squared_jvp, state_derivative_jvp
from sqpglide.sugv.model.longitudinal import derivatives
from sqpglide.sugv.range_problem import range_ocp

DEG = np.pi / 180


@pytest.fixture(scope="module")
def p():
    sc = sg.get_scenario("thesis")
    return sg.get_airframe("reference").parameter_vector(sc.g)


def random_states(rng, n):
    """States across the flight envelope, below ground and above the density's vertex."""
    x = np.empty((n, 7))
    x[:, P.V] = rng.uniform(80, 300, n)
    x[:, P.ALPHA] = rng.uniform(-0.1, 0.1, n)
    x[:, P.QRATE] = rng.uniform(-0.05, 0.05, n)
    x[:, P.THETA] = rng.uniform(-0.4, 0.2, n)
    x[:, P.R] = rng.uniform(0, 1e5, n)
    x[:, P.H] = rng.choice([-30.0, 500.0, 9000.0, 19000.0], n) + rng.uniform(0, 10, n)
    x[:, P.ALEPH] = rng.uniform(0, 1e5, n)
    return x


def test_model_jacobians_match_the_casadi_twin(p):
    ca = pytest.importorskip("casadi")
    from sqpglide.sugv.model import symbolic as S
    xs, us = ca.SX.sym("x", 7), ca.SX.sym("u")
    J = ca.Function("J", [xs, us], [ca.jacobian(S.derivative(xs, us, p), ca.vertcat(xs, us)),
                                    ca.jacobian(S.load_factor_squared(xs, us, p), ca.vertcat(xs, us))])
    rng = np.random.default_rng(0)
    X = random_states(rng, 12)
    for x in X:
        de = rng.uniform(-0.1, 0.1)
        dx, dde = rng.standard_normal(7), rng.standard_normal()
        Jf, Jl = (np.array(v) for v in J(x, de))
        ref_f, ref_l = Jf @ np.r_[dx, dde], float((Jl @ np.r_[dx, dde])[0])
        got_f = state_derivative_jvp(x, de, dx, dde, p)
        got_l = float(load_factor_squared_jvp(x, de, dx, dde, p))
        assert np.max(np.abs(got_f - ref_f)) <= 1e-12 * np.max(np.abs(ref_f))
        assert abs(got_l - ref_l) <= 1e-12 * max(abs(ref_l), 1e-300)


def complex_rk4(x0, dt, n, u):
    """RK4 of the SUGV model in complex arithmetic (the jitted model takes complex scalars)."""
    p = complex_rk4.p
    x = np.array(x0, dtype=complex)
    out = [x.copy()]

    def f(x, de):
        return np.array(derivatives(x[0], x[1], x[2], x[3], x[5], de, p))
    for k in range(n):
        k1 = f(x, u[2 * k])
        k2 = f(x + 0.5 * dt * k1, u[2 * k + 1])
        k3 = f(x + 0.5 * dt * k2, u[2 * k + 1])
        k4 = f(x + dt * k3, u[2 * k + 2])
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x.copy())
    return np.array(out)


def test_tangent_kernel_is_the_complex_step_of_the_rk4(p):
    """The compiled tangent RK4 (the model's Jacobians in every stage) is the derivative of the
    discrete flight: it equals the complex step of the RK4 recursion, step size included."""
    complex_rk4.p = p
    rng = np.random.default_rng(1)
    x0 = np.tile(sg.get_scenario("thesis").x0, (2, 1))
    n, dt = np.array([40, 25]), np.array([0.1, 0.16])
    u = 0.03 + 0.01 * rng.standard_normal((2, 81))
    D = 3
    dx0 = rng.standard_normal((2, D, 7)) * [10, 0.01, 0.01, 0.01, 1, 1, 1]
    du = 0.01 * rng.standard_normal((2, D, 81))
    dh = 1e-3 * rng.standard_normal((2, D))
    dX = integrate_tangent(x0, dt, n, u, dx0, du, dh, p)
    hcs = 1e-30
    for b in range(2):
        for d in range(D):
            Xc = complex_rk4(x0[b] + 1j * hcs * dx0[b, d], dt[b] + 1j * hcs * dh[b, d], n[b],
                             u[b] + 1j * hcs * du[b, d])
            ref = Xc.imag / hcs
            assert np.max(np.abs(dX[b, d, :n[b] + 1] - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_generic_tangent_rk4_is_the_complex_step_of_the_rk4():
    ocp = GALLERY["brachistochrone"].make()
    rng = np.random.default_rng(2)
    B, D, n = 2, 3, 30
    x0 = np.tile(ocp.x0, (B, 1)) + 0.1 * rng.standard_normal((B, ocp.n_x))
    u = 0.5 + 0.1 * rng.standard_normal((B, 2 * n + 1, 1))
    dx0, du = rng.standard_normal((B, D, ocp.n_x)), rng.standard_normal((B, D, 2 * n + 1, 1))
    tg = Tangents(ocp)
    assert tg.methods["dynamics"] == "complex_step"
    dX = rk4_tangent(ocp.dynamics, tg.dynamics, x0, 0.0, 0.01, n, u, dx0, du)
    for d in range(D):
        Xc = complex_rk4_generic(ocp.dynamics, x0 + 1e-30j * dx0[:, d], 0.01, n, u + 1e-30j * du[:, d])
        ref = Xc.imag / 1e-30
        assert np.max(np.abs(dX[:, d] - ref)) <= 1e-12 * np.max(np.abs(ref))


def complex_rk4_generic(f, x0, dt, n, u):
    x = np.array(x0, dtype=complex)
    out = [x]
    t = 0.0
    for k in range(n):
        k1 = f(x, u[:, 2 * k], t)
        k2 = f(x + 0.5 * dt * k1, u[:, 2 * k + 1], t + 0.5 * dt)
        k3 = f(x + 0.5 * dt * k2, u[:, 2 * k + 1], t + 0.5 * dt)
        k4 = f(x + dt * k3, u[:, 2 * k + 2], t + dt)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        out.append(x)
    return np.stack(out, axis=1)


def transcriptions(ocp, nodes, options, u_guess=None):
    """The exact and the finite-difference transcription of ``ocp`` as solve_cvp builds it."""
    low = lower(ocp, normalize_time=True)
    o = low.ocp
    nodes = node_grid(nodes, o.t_max)
    U = np.tile(o.default_control() if u_guess is None else np.asarray(u_guess, float), (nodes.size, 1))
    if o.unset_scales:
        low = replace(low, ocp=autoscaled(o, *guess_trajectory(o, guess_control(o, U, nodes))))
    opts = on_horizon(preferred(low.ocp, CVPOptions, {**options, "sensitivities": "exact"}), low)
    return (CVPTranscription(low.ocp, nodes, opts),
            CVPTranscription(low.ocp, nodes, replace(opts, sensitivities="fd")), U)


def stacked_jacobian(tr, z):
    g, Je, Ji = tr.jacobian(z)
    return np.vstack([g, Je, Ji])


def central(tr, z, h):
    return tr.central_jacobian(z, h)


def relative_gap(A, R, floor=1e-3):
    """max |A - R| per row over the row's largest entry (at least ``floor`` of the matrix's)."""
    scale = np.maximum(np.abs(R).max(axis=1), floor * np.abs(R).max())
    return float(np.max(np.abs(A - R).max(axis=1) / scale))


THESIS_GRIDS = [("uniform", 10, None), ("uniform", 15, None), ("uniform", 20, None),
                ("exponential", 10, None), ("exponential", 15, None), ("exponential", 20, None),
                ("exponential", 20, 400.0)]


@pytest.mark.parametrize("grid,N,chi", THESIS_GRIDS)
def test_exact_jacobian_matches_central_differences_on_the_thesis_runs(grid, N, chi):
    sc = sg.get_scenario("thesis")
    nodes = make_grid(grid, 0.0, sc.t_max, N, chi)
    samples = "dense" if chi else "nodes"
    ex, fd, _ = transcriptions(range_ocp(), nodes, {"samples": samples})
    rng = np.random.default_rng(N)
    U = (4.0 + rng.uniform(-1, 1, (N, 1))) * DEG
    z = ex.initial_guess(U) + 1e-3 * rng.standard_normal(ex.n_var)
    R = central(fd, z, 1e-5)
    before = ex.n_integrations
    assert relative_gap(stacked_jacobian(ex, z), R) <= 1e-6
    assert ex.tangents.methods["flight"] == "analytic"
    assert ex.n_tangent_integrations == ex.M and ex.n_integrations == before + ex.M    # the base flight only


def test_exact_jacobian_on_the_closure():
    """The time-scaled closure: t_f a state, the tangent kernel told the step's derivative."""
    nodes = make_grid("exponential", 0.0, 1.0, 10, 100.0)
    ex, fd, _ = transcriptions(range_ocp(formulation="ground_arc"), nodes, {}, u_guess=[4.0 * DEG])
    rng = np.random.default_rng(5)
    z = ex.initial_guess(np.full((10, 1), 4.0 * DEG)) + 1e-3 * rng.standard_normal(ex.n_var)
    assert relative_gap(stacked_jacobian(ex, z), central(fd, z, 1e-6)) <= 1e-6


@pytest.mark.parametrize("name", ["brachistochrone", "goddard", "skim"])
def test_exact_jacobian_on_gallery_problems(name):
    """Complex-step directional derivatives of the user's numpy functions in the tangent RK4:
    agreement with extrapolated central differences far below what forward differences reach."""
    ocp = skim_ocp() if name == "skim" else GALLERY[name].make()
    guess = {} if name == "skim" else GALLERY[name].guess
    ex, fd, U = transcriptions(ocp, 11, {}, guess.get("u_guess"))
    assert set(ex.tangents.methods.values()) <= {"complex_step", "rk4_tangent"}
    rng = np.random.default_rng(7)
    z = ex.initial_guess(U + 0.05 * rng.standard_normal(U.shape)) + 1e-3 * rng.standard_normal(ex.n_var)
    R = (4 * central(fd, z, 5e-7) - central(fd, z, 1e-6)) / 3
    gap_exact = relative_gap(stacked_jacobian(ex, z), R)
    gap_fd = relative_gap(stacked_jacobian(fd, z), R)
    assert gap_exact <= 1e-7 and gap_exact < 0.5 * gap_fd


def test_a_function_that_is_not_complex_safe_falls_back_to_differences():
    """abs() and float() drop the imaginary part: the check sees it and takes central differences,
    which still give the derivative."""
    base = GALLERY["brachistochrone"].make()
    def speed(x, u, t):
        return np.array([float(v) for v in x[..., 2].ravel()]).reshape(x.shape[:-1])
    ocp = replace(base, dynamics=lambda x, u, t: np.abs(base.dynamics(x, u, t)),
                  path=[PathConstraint("speed", speed, -10.0, 10.0, scale=1.0)])
    tg = Tangents(lower(ocp, normalize_time=True).ocp)
    assert tg.methods["dynamics"] == "central_differences"
    assert tg.methods["path:speed"] == "central_differences"
    ex, fd, U = transcriptions(ocp, 6, {}, [0.5])
    z = ex.initial_guess(U)
    assert relative_gap(stacked_jacobian(ex, z), central(fd, z, 1e-6)) <= 1e-5


def test_derivatives_are_checked_when_the_problem_is_made():
    base = GALLERY["bryson_denham"].make()
    with pytest.raises(ValueError, match="OCP.derivatives: expected a Derivatives"):
        replace(base, derivatives={"dynamics": None})
    with pytest.raises(ValueError, match="no path constraint named 'speed'"):
        replace(base, derivatives=Derivatives(path={"speed": lambda *a: 0.0}))
    with pytest.raises(ValueError, match="tangent_integrator given without OCP.integrator"):
        replace(base, derivatives=Derivatives(tangent_integrator=lambda *a: 0.0))
    with pytest.raises(ValueError, match="sensitivities must be one of"):
        CVPOptions.of({"sensitivities": "adjoint"})


def double_integrator(derivatives=None) -> OCP:
    """Minimum energy: x'' = u, from rest at 0 to rest at 1 in t_f = 1 (optimum 6: u = 6 - 12 t)."""
    from sqpglide.ocp.problem import BoundaryConstraint
    return OCP(dynamics=lambda x, u, t: np.stack([x[..., 1], u[..., 0], 0.5 * u[..., 0] ** 2], axis=-1),
               x0=[0.0, 0.0, 0.0], final_time=1.0, u_lower=[-20.0], u_upper=[20.0],
               objective=lambda xf, tf: xf[2],
               boundary=[BoundaryConstraint("rest at 1", lambda x0, xf, tf: xf[:2] - np.array([1.0, 0.0]))],
               quadrature=(2,), derivatives=derivatives, name="double_integrator")


def test_user_supplied_derivatives_are_used():
    """A problem's own directional derivatives are taken as given, and give the Jacobian."""
    def dyn_jvp(x, u, t, dx, du, dt):
        return np.stack([dx[..., 1], du[..., 0], u[..., 0] * du[..., 0]], axis=-1)
    calls = []

    def counted(*args):
        calls.append(1)
        return dyn_jvp(*args)
    ex, fd, U = transcriptions(double_integrator(Derivatives(dynamics=counted)), 9, {}, [1.0])
    assert ex.tangents.methods["dynamics"] == "analytic"
    rng = np.random.default_rng(4)
    z = ex.initial_guess(U + rng.standard_normal(U.shape))
    assert relative_gap(stacked_jacobian(ex, z), central(fd, z, 1e-6)) <= 1e-8 and calls
    res = sg.solve_cvp(double_integrator(Derivatives(dynamics=dyn_jvp)), 21, {"sensitivities": "exact"})
    assert res.converged and res.verified and abs(res.objective - 6.0) < 1e-8


def test_solve_cvp_with_exact_sensitivities_reports_them():
    g = GALLERY["brachistochrone"]
    res = sg.solve_cvp(g.make(), 11, {"sensitivities": "exact"}, **g.guess)
    ref = sg.solve_cvp(g.make(), 11, {}, **g.guess)
    assert res.converged and res.verified
    assert abs(res.objective - ref.objective) <= 1e-9 * abs(ref.objective)
    assert res.extra["sensitivities"] == {"kind": "exact", "methods": {
        "dynamics": "complex_step", "flight": "rk4_tangent", "ends": "complex_step"}}
    assert ref.extra["sensitivities"] == {"kind": "fd", "methods": None}


def test_reproduce_takes_the_sensitivities_and_records_them_only_when_exact():
    from sqpglide.errors import InputError
    from sqpglide.runs.config import RunConfig
    assert "sensitivities" not in RunConfig().solver_inputs("uniform_N10")
    assert RunConfig(sensitivities="exact").solver_inputs("uniform_N10")["sensitivities"] == "exact"
    assert "sensitivities" not in RunConfig(sensitivities="exact").solver_inputs("collocation")
    with pytest.raises(InputError, match="--sensitivities"):
        RunConfig(sensitivities="adjoint").validate()


def test_exact_sensitivities_make_the_differenced_hessian_a_newton_method():
    """With exact first derivatives, the Hessian of the Lagrangian by coloured differences of
    the element gradients, its QPs on the working set's KKT system, takes Newton steps: the
    same optimum as the quasi-Newton run at the same tolerance, in fewer iterations, the
    stationarity falling by at least tenfold at every step of the working-set route (the
    quasi-Newton run's falls linearly, by about a quarter per step)."""
    g = GALLERY["brachistochrone"]
    base = {"sensitivities": "exact", "kind": "linear"}
    ref = sg.solve_cvp(g.make(), 11, {**base, "sqp": {"tol": 1e-10}}, **g.guess)
    newton_sqp = {"hessian": "fd", "convexify": "inertia", "tol": 1e-10}
    newton = sg.solve_cvp(g.make(), 11, {**base, "sqp": newton_sqp}, **g.guess)
    assert ref.converged and newton.converged and newton.verified
    assert abs(newton.objective - ref.objective) <= 1e-9 * abs(ref.objective)
    assert newton.kkt["stationarity"] <= 1e-10 and newton.nit < ref.nit
    hist = newton.nlp.history
    assert {h["hessian"] for h in hist} == {"fd"}
    first = next(k for k, h in enumerate(hist) if h["convexification"] == "inertia")
    tail = [h["stationarity"] for h in hist[first:]]
    assert len(tail) >= 3 and all(b <= 0.1 * a for a, b in zip(tail, tail[1:])), tail
