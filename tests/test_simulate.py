"""Simulator: stopping event, batching, trajectory summaries."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import sqpglide as sg
from sqpglide.cvp.interpolation import NodalControl
from sqpglide.sugv.model import state_derivative
from sqpglide.sugv.model import params as P

DEG = np.pi / 180.0


def test_stop_event_matches_solve_ivp(ref_airframe, scenario):
    p = ref_airframe.parameter_vector(scenario.g)
    ev = lambda t, x: x[P.H]
    ev.terminal, ev.direction = True, -1
    sol = solve_ivp(lambda t, x: state_derivative(x, 6 * DEG, p), (0, 850), scenario.x0,
                    method="DOP853", rtol=1e-12, atol=1e-9, events=ev)
    ts, xs = sol.t_events[0][0], sol.y_events[0][0]
    tr = sg.simulate(ref_airframe, 6 * DEG, scenario)          # default dt = 0.1 s
    assert tr.stop_reason == "ground"
    assert abs(tr.t_s - ts) < 1e-3
    assert abs(tr.R_h - xs[P.R]) < 0.1                          # well under 1 m
    assert abs(tr.R_g - xs[P.ALEPH]) < 0.1
    assert abs(tr.x[-1, P.H]) < 1e-6


def test_stop_time_is_smooth_in_the_control(ref_airframe, scenario):
    # t_s(de) is differentiable: central differences at two step sizes agree
    f = lambda d: sg.simulate(ref_airframe, d, scenario).t_s
    d0 = 4 * DEG
    g1 = (f(d0 + 1e-4) - f(d0 - 1e-4)) / 2e-4
    g2 = (f(d0 + 1e-5) - f(d0 - 1e-5)) / 2e-5
    assert g1 == pytest.approx(g2, rel=1e-3)


def test_t_max_stop(ref_airframe, scenario):
    tr = sg.simulate(ref_airframe, 6 * DEG, scenario, t_max=100.0)
    assert tr.stop_reason == "t_max"
    assert tr.t_s == pytest.approx(100.0)
    assert tr.x[-1, P.H] > 0


def test_batched_equals_one_by_one(ref_airframe, scenario):
    nodes = np.linspace(0, 850, 10)
    rng = np.random.default_rng(1)
    controls = [NodalControl(nodes, rng.uniform(0, 6, 10) * DEG) for _ in range(5)] + [5 * DEG]
    batch = sg.simulate_batch(ref_airframe, controls, scenario)
    for c, tb in zip(controls, batch):
        t1 = sg.simulate(ref_airframe, c, scenario)
        assert t1.t.shape == tb.t.shape
        np.testing.assert_array_equal(t1.x, tb.x)
        assert t1.t_s == tb.t_s


def test_summary_keys_and_refined_maxima(ref_airframe, scenario):
    s_coarse = sg.simulate(ref_airframe, 6 * DEG, scenario, dt=0.1).summary()
    s_fine = sg.simulate(ref_airframe, 6 * DEG, scenario, dt=0.005).summary()
    for key in ("t_s", "R_g_km", "R_h_km", "alpha_max_deg", "Q_min_deg_s", "Q_max_deg_s",
                "LF_max", "de_max_deg", "stop_reason"):
        assert key in s_coarse
    for key in ("alpha_max_deg", "Q_min_deg_s", "Q_max_deg_s", "LF_max"):
        assert s_coarse[key] == pytest.approx(s_fine[key], rel=2e-4)


def test_dense_output_interpolates_between_steps(ref_airframe, scenario):
    fine = sg.simulate(ref_airframe, 6 * DEG, scenario, t_max=20.0, dt=0.01, stop_on_ground=False)
    # the fine flight seen every 0.1 s: isolates the interpolation error
    coarse = sg.Trajectory(t=fine.t[::10], x=fine.x[::10], de=fine.de[::10],
                           stop_reason="t_max", p=fine.p)
    tq = fine.t[5:-5:7]
    xq, _ = coarse.dense(tq)
    linear = np.stack([np.interp(tq, coarse.t, coarse.x[:, i]) for i in range(7)], axis=1)
    herm_err = np.abs(xq - fine.x[5:-5:7]).max(axis=0)
    lin_err = np.abs(linear - fine.x[5:-5:7]).max(axis=0)
    assert np.all(herm_err[:4] < 0.01 * lin_err[:4])        # V, alpha, Q, theta


def test_bad_inputs(ref_airframe, scenario):
    with pytest.raises(sg.InputError, match="dt"):
        sg.simulate(ref_airframe, 0.1, scenario, dt=-1)
    with pytest.raises(sg.InputError, match="x0"):
        sg.simulate(ref_airframe, 0.1, scenario, x0=np.zeros(3))
    with pytest.raises(sg.InputError, match="controls"):
        sg.simulate(ref_airframe, lambda t: np.full_like(t, np.nan), scenario)
