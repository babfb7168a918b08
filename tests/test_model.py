"""Flight model: density (3.33), conservation laws, steady glide, RK4 accuracy."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

import sqpglide as sg
from sqpglide.sugv.integrator import integrate
from sqpglide.sugv.model import density, forces, state_derivative
from sqpglide.sugv.model import params as P
from sqpglide.sugv.model.atmosphere import H_VERTEX

DEG = np.pi / 180.0


def test_density_polynomial_values():
    for h in (0.0, 2500.0, 5000.0, 11000.0):
        assert density(h) == pytest.approx(1.222 - 1.15e-4 * h + 3.18e-9 * h * h, rel=1e-14)
    assert density(10000.0) == pytest.approx(0.39, abs=1e-12)


@pytest.mark.parametrize("h0", [0.0, H_VERTEX])
def test_density_continuations_are_c1(h0):
    e = 1e-3
    assert density(h0 - e) == pytest.approx(density(h0 + e), abs=1e-6)
    slope_lo = (density(h0 - e) - density(h0 - 2 * e)) / e
    slope_hi = (density(h0 + 2 * e) - density(h0 + e)) / e
    assert slope_lo == pytest.approx(slope_hi, abs=1e-9)


def test_density_outside_validity():
    assert density(-500.0) == pytest.approx(1.222 + 1.15e-4 * 500.0)   # tangent line below ground
    assert density(30000.0) == pytest.approx(density(H_VERTEX))        # held above the vertex
    assert density(30000.0) > 0
    hs = np.linspace(-2000, 25000, 500)
    assert np.all(np.diff(density(hs)) <= 1e-15)                        # never increases with h


def test_density_array_and_scalar_agree():
    hs = np.array([-100.0, 0.0, 5000.0, 20000.0])
    assert np.allclose(density(hs), [density(float(h)) for h in hs])


def test_energy_conserved_without_aerodynamics(ref_airframe, scenario):
    p = ref_airframe.parameter_vector(scenario.g)
    p[P.S] = 0.0                                    # no lift, drag or moment
    x0 = scenario.x0.copy()
    x0[P.THETA] = 0.3                               # climb out, then ballistic arc
    n, dt = 2000, 0.01
    out = integrate(x0[None], 0.0, dt, n, np.zeros((1, 2 * n + 1)), p, stop=False)
    X = out["X"][0]
    E = 0.5 * X[:, P.V] ** 2 + scenario.g * X[:, P.H]
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-10
    assert np.allclose(X[:, P.QRATE], 0.0)          # no moment: pitch rate stays zero


def _glide_equilibrium(airframe, de, h, g):
    p = airframe.parameter_vector(g)

    def eqs(z):
        V, alpha, gamma = z
        d = state_derivative(np.array([V, alpha, 0.0, gamma + alpha, 0.0, h, 0.0]), de, p)
        return [d[P.V] / 10, d[P.ALPHA], d[P.QRATE]]

    V, alpha, gamma = fsolve(eqs, [150.0, 0.03, -0.08], xtol=1e-13)
    return p, V, alpha, gamma


def test_steady_glide_equilibrium(ref_airframe, scenario):
    de, h = 3.0 * DEG, 5000.0
    p, V, alpha, gamma = _glide_equilibrium(ref_airframe, de, h, scenario.g)
    L, D, M = forces(V, alpha, 0.0, h, de, p)
    W = p[P.MASS] * p[P.G]
    # glide polar: tan(gamma) = -D/L, L^2 + D^2 = W^2, zero moment
    assert np.tan(gamma) == pytest.approx(-D / L, rel=1e-9)
    assert np.hypot(L, D) == pytest.approx(W, rel=1e-9)
    assert M == pytest.approx(0.0, abs=1e-9 * W)
    # the trimmed state stays trimmed (density changes slowly with the descent)
    x0 = np.array([V, alpha, 0.0, gamma + alpha, 0.0, h, 0.0])
    tr = sg.simulate(ref_airframe, de, scenario, x0=x0, t_max=5.0, dt=0.01)
    assert np.ptp(tr.x[:, P.V]) < 0.1
    assert np.ptp(tr.x[:, P.ALPHA]) < 5e-5     # slow drift with density only
    # ... while a start 1 deg off trim oscillates
    x0[P.ALPHA] += DEG
    off = sg.simulate(ref_airframe, de, scenario, x0=x0, t_max=5.0, dt=0.01)
    assert np.ptp(off.x[:, P.ALPHA]) > 1e-2


def _rhs(p, control):
    return lambda t, x: state_derivative(x, control(t), p)


def test_rk4_agrees_with_solve_ivp_under_varying_control(ref_airframe, scenario):
    from sqpglide.cvp.interpolation import NodalControl
    ctrl = NodalControl(np.linspace(0, 300, 7), np.deg2rad([6, 2, 4, 1, 5, 3, 2]))
    tr = sg.simulate(ref_airframe, ctrl, scenario, t_max=300.0, dt=0.02, stop_on_ground=False)
    p = ref_airframe.parameter_vector(scenario.g)
    sol = solve_ivp(_rhs(p, ctrl), (0, 300), scenario.x0, method="DOP853", rtol=1e-12,
                    atol=1e-10, t_eval=tr.t[::500], max_step=0.5)
    err = np.abs(sol.y.T - tr.x[::500])
    scale = np.array([1, 1e-2, 1e-2, 1e-2, 1e3, 1e3, 1e3])
    assert np.max(err / scale) < 1e-4


def test_rk4_fourth_order(ref_airframe, scenario):
    scale = np.array([1, 1e-2, 1e-2, 1e-2, 1e3, 1e3, 1e3])

    def end(dt):
        return sg.simulate(ref_airframe, 6 * DEG, scenario, t_max=20.0, dt=dt,
                           stop_on_ground=False).x[-1] / scale
    ref = end(0.003125)
    e = [np.abs(end(dt) - ref).max() for dt in (0.1, 0.05, 0.025)]
    for coarse, fine in zip(e, e[1:]):
        assert 12 < coarse / fine < 20       # 2^4 = 16


def test_batched_integrator_holds_a_shorter_trajectory_like_the_generic_rk4(ref_airframe, scenario):
    """Items with fewer steps than the longest are held at their last state (the contract of
    sqpglide.ocp.problem.rk4_batch), whatever the number of threads; the stepped rows agree with
    the generic RK4 on the same dynamics."""
    import numba
    from sqpglide.ocp.problem import rk4_batch
    p = ref_airframe.parameter_vector(scenario.g)
    rng = np.random.default_rng(3)
    B, n = 40, rng.integers(3, 60, 40)
    x0 = np.tile(scenario.x0, (B, 1))
    u = 0.07 + 0.01 * rng.standard_normal((B, 2 * n.max() + 1))
    threads = numba.get_num_threads()
    try:
        outs = []
        for k in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
            numba.set_num_threads(k)
            outs.append(integrate(x0, 0.0, 0.1, n, u, p, stop=False)["X"])
    finally:
        numba.set_num_threads(threads)
    generic = rk4_batch(lambda x, uu, t: state_derivative(x, uu[..., 0], p), x0, np.zeros(B),
                        np.full(B, 0.1), n, u[..., None])
    for X in outs:
        np.testing.assert_array_equal(X, outs[0])
        for b in range(B):
            np.testing.assert_array_equal(X[b, n[b]:], np.repeat(X[b, n[b]][None], X.shape[1] - n[b], 0))
        np.testing.assert_allclose(X, generic, rtol=1e-9, atol=1e-9)
