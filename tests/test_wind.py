"""The glider in a moving air mass: the model's wind terms, their three implementations
(numba kernel, numpy, CasADi twin), profiles as data, and the command line."""
import json
import subprocess
import sys

import numpy as np
import pytest

import sqpglide as sg
from sqpglide.errors import InputError
from sqpglide.sugv.integrator import integrate
from sqpglide.sugv.model import params as P
from sqpglide.sugv.model.longitudinal import state_derivative
from sqpglide.sugv.wind import Wind, constant_wind, dryden_series, parse_wind, wind_from_spec

DEG = np.pi / 180
PROFILE = [{"kind": "shear", "speed": -4.0, "gradient": 1.5e-3},
           {"kind": "log", "speed": 6.0, "reference_height": 10.0, "roughness": 0.1},
           {"kind": "power", "speed": 2.0, "reference_height": 10.0, "exponent": 0.14},
           {"kind": "gust", "amplitude": 8.0, "start": 30.0, "duration": 20.0, "vertical_amplitude": -3.0}]


@pytest.fixture(scope="module")
def p():
    return sg.get_airframe("reference").parameter_vector(9.81)


def test_a_constant_wind_shifts_the_still_air_flight_by_w_t():
    """No shear: the air-relative flight is the still-air one and the ground track moves by W t."""
    sc = sg.get_scenario("thesis")
    still = sg.simulate("reference", 5.0 * DEG, sc)
    for W in (10.0, -10.0, 23.5):
        moved = sg.simulate("reference", 5.0 * DEG, sc.with_(wind=constant_wind(W)))
        assert moved.t_s == still.t_s and moved.R_g == still.R_g
        others = [i for i in range(7) if i != P.R]
        assert np.array_equal(moved.x[:, others], still.x[:, others])
        assert np.allclose(moved.x[:, P.R], still.x[:, P.R] + W * moved.t, rtol=1e-13, atol=1e-9)
        assert abs(moved.R_h - (still.R_h + W * still.t_s)) <= 1e-9 * moved.R_h


def test_still_air_is_the_thesis_model_to_the_bit(p):
    rng = np.random.default_rng(0)
    x0 = np.tile(sg.get_scenario("thesis").x0, (3, 1))
    u = 0.05 + 0.01 * rng.standard_normal((3, 401))
    a = integrate(x0, 0.0, 0.1, 200, u, p, stop=True)
    b = integrate(x0, 0.0, 0.1, 200, u, p, stop=True, wind=Wind())
    assert all(np.array_equal(a[k], b[k]) for k in ("X", "x_end", "t_end", "u_end"))
    x = a["X"][:, 50]
    assert np.array_equal(state_derivative(x, u[:, 100], p), state_derivative(x, u[:, 100], p, 5.0, Wind()))


def rk4_numpy(x0, dt, n, u, p, wind):
    """The model's numpy form (state_derivative, what the collocation evaluates) under RK4."""
    x, t, out = np.array(x0, dtype=float), 0.0, [np.array(x0, dtype=float)]
    for k in range(n):
        f = lambda x, j, tt: state_derivative(x, u[j], p, tt, wind)
        k1 = f(x, 2 * k, t)
        k2 = f(x + 0.5 * dt * k1, 2 * k + 1, t + 0.5 * dt)
        k3 = f(x + 0.5 * dt * k2, 2 * k + 1, t + 0.5 * dt)
        k4 = f(x + dt * k3, 2 * k + 2, t + dt)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        out.append(x)
    return np.array(out)


def test_kernel_and_numpy_agree_in_shear_and_gust(p):
    wind = wind_from_spec(PROFILE)
    x0 = sg.get_scenario("thesis").x0.copy()
    x0[P.H] = 300.0                               # low, where the boundary-layer profiles act
    n, dt = 600, 0.1
    u = np.full(2 * n + 1, 4.0 * DEG)
    X = integrate(x0[None], 0.0, dt, n, u[None], p, stop=False, wind=wind)["X"][0]
    Y = rk4_numpy(x0, dt, n, u, p, wind)
    assert np.max(np.abs(X - Y) / np.maximum(1.0, np.abs(Y))) <= 1e-10
    still = integrate(x0[None], 0.0, dt, n, u[None], p, stop=False)["X"][0]
    assert np.max(np.abs(X[:, P.V] - still[:, P.V])) > 1.0        # the wind acts


def test_the_casadi_twin_has_the_same_wind_terms(p):
    ca = pytest.importorskip("casadi")
    from sqpglide.sugv.model import symbolic as S
    wind = wind_from_spec(PROFILE)
    xs, ts = ca.SX.sym("x", 7), ca.SX.sym("t")
    F = ca.Function("f", [xs, ts], [S.derivative(xs, 0.03, p, ts, wind)])
    rng = np.random.default_rng(1)
    for _ in range(10):
        x = np.array([rng.uniform(120, 250), rng.uniform(-0.05, 0.05), rng.uniform(-0.02, 0.02),
                      rng.uniform(-0.3, 0.1), 1e4, rng.uniform(0.5, 2000.0), 1e4])
        t = rng.uniform(0.0, 60.0)
        ref = state_derivative(x, 0.03, p, t, wind)
        assert np.allclose(np.array(F(x, t)).ravel(), ref, rtol=1e-12, atol=1e-12)


def test_wind_rate_along_the_flight_matches_a_difference_quotient(p):
    """The gradient terms: dV/dt + (dW_x/dt along the flight) cos(gamma) is the still-air value
    (Miele's form), with dW_x/dt from the profile's change between two points of the flight."""
    wind = wind_from_spec([PROFILE[0]])
    x = np.array([200.0, 0.02, 0.0, -0.08, 0.0, 800.0, 0.0])
    f, f0 = state_derivative(x, 0.03, p, 0.0, wind), state_derivative(x, 0.03, p)
    gamma = x[P.THETA] - x[P.ALPHA]
    h = 1e-3
    wdot = (wind.horizontal(x[P.H] + h * f[P.H]) - wind.horizontal(x[P.H] - h * f[P.H])) / (2 * h)
    assert np.isclose(f[P.V] - f0[P.V], -wdot * np.cos(gamma), rtol=1e-8)
    assert np.isclose(f[P.ALPHA] - f0[P.ALPHA], -wdot * np.sin(gamma) / x[P.V], rtol=1e-8)
    assert np.isclose(f[P.R] - f0[P.R], wind.horizontal(x[P.H]), rtol=1e-12)


def test_dryden_turbulence_is_seeded_and_has_its_intensity():
    a = dryden_series(1.5, 533.0, 200.0, 0.1, 4000.0, seed=3)
    assert np.array_equal(a, dryden_series(1.5, 533.0, 200.0, 0.1, 4000.0, seed=3))
    assert not np.array_equal(a, dryden_series(1.5, 533.0, 200.0, 0.1, 4000.0, seed=4))
    assert 1.2 < np.std(a) < 1.8                              # sigma = 1.5, 150 correlation times
    lag = int(round(533.0 / 200.0 / 0.1))                      # one correlation time
    r = np.corrcoef(a[:-lag], a[lag:])[0, 1]
    assert abs(r - np.exp(-1.0)) < 0.1
    w = wind_from_spec([{"kind": "dryden", "sigma": 1.5, "seed": 3, "vertical_sigma": 0.5}])
    assert w.components.shape[0] == 2 and w.table.size == 1 + 2 * 9001          # 900 s every 0.1 s, both axes


def test_profiles_are_checked_and_read_from_files(tmp_path):
    with pytest.raises(InputError, match=r"wind\[0\]: kind must be one of"):
        wind_from_spec([{"kind": "storm"}])
    with pytest.raises(InputError, match="missing field 'gradient'"):
        wind_from_spec([{"kind": "shear", "speed": 1.0}])
    with pytest.raises(InputError, match="unknown field 'speeed'"):
        wind_from_spec([{"kind": "constant", "speeed": 1.0}])
    with pytest.raises(InputError, match="'reference_height' must exceed 'roughness'"):
        wind_from_spec([{"kind": "log", "speed": 5.0, "reference_height": 0.1, "roughness": 1.0}])
    with pytest.raises(InputError, match="--wind: .east. is neither a number"):
        parse_wind("east")
    f = tmp_path / "w.toml"
    f.write_text('[[wind]]\nkind = "shear"\nspeed = -5.0\ngradient = 0.001\n')
    w = parse_wind(str(f))
    assert np.isclose(w.horizontal(1000.0), -4.0)
    assert parse_wind("0").still and parse_wind(None).still and not parse_wind("-3.5").still
    sc = tmp_path / "sc.toml"
    base = (sg.sugv.vehicle.data_dir("scenarios") / "thesis.toml").read_text()
    sc.write_text(base.split("[release]")[0] + '[[wind]]\nkind = "constant"\nspeed = 7.0\n\n[release]'
                  + base.split("[release]")[1])
    assert np.isclose(sg.get_scenario(str(sc)).wind.horizontal(5000.0), 7.0)


def run_cli(*args):
    out = subprocess.run([sys.executable, "-c", "import sys; from sqpglide.cli import main; sys.exit(main())",
                          *args], capture_output=True, text=True)
    return out.returncode, out.stdout, out.stderr


def test_simulate_in_wind_from_the_command_line():
    runs = {w: run_cli("simulate", "--elevator-deg", "6", "--json", *(["--wind", w] if w else []))
            for w in (None, "10", "-10", "0")}
    assert all(rc == 0 for rc, _, _ in runs.values())
    base = json.loads(runs[None][1])
    assert runs["0"][1] == runs[None][1]
    for w in ("10", "-10"):
        d = json.loads(runs[w][1])
        assert d["t_s"] == base["t_s"] and d["R_g_km"] == base["R_g_km"]
        assert abs(d["R_h_km"] - (base["R_h_km"] + float(w) * base["t_s"] / 1000)) < 1e-9
    rc, out, err = run_cli("simulate", "--wind", "gale")
    assert rc == 2 and out == "" and err.count("\n") == 1 and "--wind" in err


def test_the_speed_to_fly_is_the_tangent_from_minus_w(p):
    """In still air the speed to fly is the best glide ratio's airspeed; a headwind raises it, a
    tailwind lowers it, and at the optimum the ground glide ratio is stationary in V."""
    from sqpglide.sugv.speed_to_fly import speed_to_fly, steady_glide
    h = 4000.0
    still, head, tail = (speed_to_fly(p, h, W) for W in (0.0, -20.0, 20.0))
    assert head.V > still.V > tail.V
    for s in (still, head, tail):
        lo, hi = steady_glide(p, h, s.V - 0.5, s.W).ratio, steady_glide(p, h, s.V + 0.5, s.W).ratio
        assert s.ratio >= max(lo, hi) and abs(lo - hi) < 1e-4 * s.ratio
    # trimmed: C_M = 0 and the lift carries the weight's normal component
    P_ = P
    rho = float(sg.sugv.model.density(h))
    CL = 2 * p[P_.MASS] * p[P_.G] * np.cos(still.gamma) / (rho * still.V ** 2 * p[P_.S])
    assert np.isclose(p[P_.CL_ALPHA] * still.alpha + p[P_.CL_DE] * still.de, CL)
    assert np.isclose(p[P_.CM_ALPHA] * still.alpha + p[P_.CM_DE] * still.de, 0.0, atol=1e-12)


def test_the_optimal_glide_in_a_headwind_flies_the_speed_to_fly(p):
    """The collocation optimum of R_h in a 20 m/s headwind: at mid-glide its airspeed is the
    quasi-steady speed to fly at that altitude (within 2 %), and faster than in still air."""
    from sqpglide.runs.config import RunConfig
    from sqpglide.runs.runners import run
    from sqpglide.sugv.speed_to_fly import speed_to_fly
    af = sg.get_airframe("reference")
    cfg = RunConfig(names=("collocation",), figures=False, quiet=True, objective="R_h", wind="-20")
    sc = cfg.scenario_of()
    out = run("collocation", af, sc, cfg)
    t, x = out.arrays["t"], out.arrays["x"]
    i = int(np.argmin(np.abs(t - 0.5 * t[-1])))
    stf = speed_to_fly(p, x[i, P.H], -20.0, sc.alpha_bounds, sc.de_bounds)
    assert out.results["certificate"] == "kkt" and out.results["range_objective"] == "R_h"
    assert abs(x[i, P.V] / stf.V - 1.0) < 0.02
    assert stf.V > speed_to_fly(p, x[i, P.H], 0.0, sc.alpha_bounds, sc.de_bounds).V


def test_reproduce_refuses_a_bad_wind_in_one_line(tmp_path):
    out_dir = str(tmp_path / "r")
    rc, out, err = run_cli("reproduce", "--only", "max_de", "--wind", "storm:speed=3", "--out", out_dir)
    assert rc == 2 and err.count("\n") == 1 and "kind must be one of" in err
    assert not (tmp_path / "r").exists() or not any((tmp_path / "r").rglob("*.json"))
    rc, out, err = run_cli("reproduce", "--only", "max_de", "--objective", "R_x", "--out", out_dir)
    assert rc == 2 and "--objective" in err


def test_inline_specs_and_the_wind_records(tmp_path):
    from sqpglide.runs.config import RunConfig
    from sqpglide.sugv.wind import inline_spec
    assert inline_spec("dryden:sigma=1.5,seed=3+gust:amplitude=-8,start=300,duration=20") == [
        {"kind": "dryden", "sigma": 1.5, "seed": 3.0},
        {"kind": "gust", "amplitude": -8.0, "start": 300.0, "duration": 20.0}]
    with pytest.raises(InputError, match="is not field=number"):
        parse_wind("gust:amplitude")
    cfg = RunConfig(wind="-15")
    cfg.validate()
    assert np.isclose(cfg.scenario_of().wind.horizontal(100.0), -15.0)
    assert RunConfig().scenario_of().wind.still


def test_the_sweep_reports_of_wind(tmp_path):
    from sqpglide.runs.sweep_reports import air_mass_group, guidance_wind_table, write_report
    lines = [(c, k) for c in ("ia-smc", "pid-smc") for k in ("case_A_120km", "case_B_125km")]
    winds = (("0", 2.0), ("-10", 3.0), ("dryden:sigma=1,seed=1", 500.0), ("dryden:sigma=1,seed=2", 700.0),
             ("gust:amplitude=5,start=9,duration=2", 90.0))
    rows = [{"wind": w, "status": "done",
             "collocation_R_h_km": 119.1 + 0.8 * float(w) if ":" not in w else None,
             "collocation_R_g_km": 119.5, "collocation_certificate": "kkt",
             **{f"{c}_{k}_error_m": e for c, k in lines}, **{f"{c}_{k}_ISV": 5000.0 + e for c, k in lines}}
            for w, e in winds]
    groups = [air_mass_group(r["wind"]) for r in rows]
    assert groups == ["still air", "other", "turbulence", "turbulence", "gusts"]
    table = {(t["air_mass"], t["controller"], t["case"]): t for t in guidance_wind_table(rows)}
    t = table[("turbulence", "ia-smc", "case_A_120km")]
    assert t["tasks"] == 2 and t["median_error_m"] == 600.0 and t["max_error_m"] == 700.0
    paths = write_report("guidance_wind", rows, ["guidance"], tmp_path)
    assert all(p.is_file() for p in paths) and len(paths) == 3
    assert write_report("wind_range", rows, ["collocation"], tmp_path)[0].is_file()


def test_exact_sensitivities_in_a_shear():
    """In wind the model's written-out derivatives (still air) do not apply: the tangent RK4 runs
    on the dynamics in wind, each function differentiated as its check allows, and agrees with
    central differences closer than forward differences do."""
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from test_cvp_sensitivities import central, relative_gap, stacked_jacobian, transcriptions
    from sqpglide.cvp import make_grid
    from sqpglide.sugv.range_problem import range_ocp
    sc = sg.get_scenario("thesis").with_(wind=wind_from_spec([PROFILE[0]]))
    ex, fd, _ = transcriptions(range_ocp("reference", sc), make_grid("uniform", 0.0, sc.t_max, 10),
                               {"samples": "nodes"}, [4.0 * DEG])
    rng = np.random.default_rng(0)
    z = ex.initial_guess((4.0 + rng.uniform(-1, 1, (10, 1))) * DEG)
    R = central(fd, z, 1e-5)
    assert ex.tangents.methods["flight"] == "rk4_tangent"
    gap, gap_fd = relative_gap(stacked_jacobian(ex, z), R), relative_gap(stacked_jacobian(fd, z), R)
    assert gap <= 1e-6 and gap < 0.5 * gap_fd
