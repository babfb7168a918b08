"""Range guidance: command, sliding surfaces, saturation, equivalent control, metrics."""
import math

import numpy as np
from sqpglide.sugv.model.longitudinal import NO_TABLE, STILL_AIR
import pytest

from sqpglide.guidance import ControllerConfig, glide_path_angle, simulate_guidance
from sqpglide.guidance.closed_loop import sliding_law, closed_loop_rhs
from sqpglide.sugv.vehicle import get_airframe, get_scenario

DEG = math.pi / 180


def test_guidance_command():
    # (5.8)-(5.9): 10 km down over 120 km
    assert glide_path_angle(120e3, 10e3) == pytest.approx(math.atan(-10 / 120))
    with pytest.raises(ValueError, match="range"):
        glide_path_angle(0.0, 10e3)


@pytest.mark.parametrize("controller", ["ia-smc", "pid-smc"])
def test_closed_loop_reaches_a_reachable_range_and_respects_saturation(controller):
    r = simulate_guidance(105e3, controller)
    sc = get_scenario()
    assert r.stopped
    assert r.terminal_error_m < 100.0
    assert r.de.min() >= sc.de_bounds[0] - 1e-15 and r.de.max() <= sc.de_bounds[1] + 1e-15
    # the sliding surface converges toward zero: late |S| far below its early peak
    late = np.abs(r.surface[r.t > 100.0])
    assert late.max() < 0.05 * np.abs(r.surface).max()
    assert np.median(late) < 1e-2


def test_unreachable_range_is_saturated_and_short():
    r = simulate_guidance(125e3, "ia-smc")
    assert r.R_h < 125e3 - 1e3 and r.saturated_fraction > 0.1


def test_equivalent_control_cancels_the_surface_derivative():
    af, sc = get_airframe("reference"), get_scenario()
    p = af.parameter_vector(sc.g)
    # U = U_eq alone; a filter gain for which the held-elevator fixed point below converges
    cfg = ControllerConfig(b00=0.0, b11=0.0, b22=0.0, Xi=1.0)
    gains = cfg.vector()
    gamma_c = glide_path_angle(110e3, 10e3)
    x = np.array([190.0, 0.03, 0.004, -0.05, 5e3, 8e3, 5e3])
    vth, omega = -0.06, 0.001
    de = 0.05
    for _ in range(50):                                     # consistent held elevator
        de, raw, S0, e0, _ = sliding_law(0, x, vth, omega, de, gamma_c, p, gains, -1.0, 1.0)
    z = np.r_[x, vth, omega]
    f = np.empty(9)
    closed_loop_rhs(z, 0.0, vth, omega, de, gamma_c, 0, p, gains, STILL_AIR, NO_TABLE, f)
    h = 1e-6
    zp = z + h * f
    _, _, Sp, _, _ = sliding_law(0, zp[:7], zp[7], zp[8], de, gamma_c, p, gains, -1.0, 1.0)
    zm = z - h * f
    _, _, Sm, _, _ = sliding_law(0, zm[:7], zm[7], zm[8], de, gamma_c, p, gains, -1.0, 1.0)
    S_dot = (Sp - Sm) / (2 * h)
    # the same derivative with the elevator off its equivalent value is clearly nonzero
    f2 = np.empty(9)
    closed_loop_rhs(z, 0.0, vth, omega, de + 0.01, gamma_c, 0, p, gains, STILL_AIR, NO_TABLE, f2)
    zp2, zm2 = z + h * f2, z - h * f2
    S_dot_off = (sliding_law(0, zp2[:7], zp2[7], zp2[8], de + 0.01, gamma_c, p, gains, -1, 1)[2]
                 - sliding_law(0, zm2[:7], zm2[7], zm2[8], de + 0.01, gamma_c, p, gains, -1, 1)[2]) / (2 * h)
    assert abs(S_dot) < 1e-4 * abs(S_dot_off)


def test_deterministic_and_metrics_units():
    a = simulate_guidance(110e3, "pid-smc")
    b = simulate_guidance(110e3, "pid-smc")
    np.testing.assert_array_equal(a.x, b.x)
    s = a.summary()
    assert s["ISV_unit"] == "deg^2 s" and s["RMSE_unit"] == "deg"
    # ISV (5.35) is the integral of the squared elevator in degrees
    assert s["ISV"] == pytest.approx(np.trapezoid((a.de / DEG) ** 2, a.t), rel=1e-12)
    assert s["RMSE"] == pytest.approx(np.sqrt(np.mean((a.error / DEG) ** 2)))


def test_guidance_input_errors():
    with pytest.raises(ValueError, match="controller"):
        simulate_guidance(110e3, "lqr")
    with pytest.raises(ValueError, match="dt"):
        simulate_guidance(110e3, dt=1.0)


def test_design_of_the_filter_gain_by_sqp_on_a_cheap_configuration():
    """One case, coarse step: the error falls as Xi grows, so the optimum sits on the margin
    constraint Xi = Xi_edge / GAIN_MARGIN, with the SQP's KKT test met and a smaller error
    than the start."""
    from dataclasses import replace
    from sqpglide.guidance.design import GAIN_MARGIN, Member, design, edge_fit
    af = get_airframe("thesis_polar_k0089")
    members = [Member(af)]
    edges = {1.0: 18.0, 10.0: 17.0}          # a stated edge (the study finds it by bisection)
    start = ControllerConfig(Xi=2.0, beta=3.0)
    d = design("ia-smc", ("Xi", "beta"), members, {"Xi": (0.1, 64.0), "beta": (0.5, 20.0)}, start=start,
               cases=(120e3,), dt=0.05, xi_edges=edges, maxiter=40)
    assert d.success and d.kkt["stationarity"] < 1e-3
    limit = np.exp(edge_fit(edges)(np.log(d.values["beta"]))) / GAIN_MARGIN
    assert d.values["Xi"] == pytest.approx(limit, rel=1e-4)
    e0 = simulate_guidance(120e3, "ia-smc", af, config=start, dt=0.05).terminal_error_m
    assert abs(d.errors_m[0]) < 0.5 * e0
    assert abs(d.errors_m[0]) == pytest.approx(
        simulate_guidance(120e3, "ia-smc", af, config=replace(start, **d.values), dt=0.05).terminal_error_m)


def test_retargeting_and_actuator_options():
    base = simulate_guidance(120e3, "pid-smc", "thesis_polar_k0089")
    again = simulate_guidance(120e3, "pid-smc", "thesis_polar_k0089", actuator_tau=0.0)
    np.testing.assert_array_equal(base.x, again.x)           # defaults are the thesis' loop
    re = simulate_guidance(120e3, "pid-smc", "thesis_polar_k0089", retarget=True)
    assert re.terminal_error_m < base.terminal_error_m
    slow = simulate_guidance(120e3, "pid-smc", "thesis_polar_k0089", rate_limit=np.radians(2.0))
    assert np.max(np.abs(np.diff(slow.de))) <= np.radians(2.0) * 0.01 + 1e-12
    with pytest.raises(ValueError, match="actuator_tau"):
        simulate_guidance(120e3, actuator_tau=-1.0)
    with pytest.raises(ValueError, match="rate_limit"):
        simulate_guidance(120e3, rate_limit=0.0)
