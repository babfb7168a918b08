"""Sample refinement of sampled path constraints, the QP on a working set of rows, the graze
watch, and the ground-arc formulation of the range problem."""
import numpy as np
import pytest

from sqpglide.cvp import CVPTranscription, make_grid
from sqpglide.cvp.graze import GrazeWatch, interior_minimum
from sqpglide.cvp.solve import solve_cvp
from sqpglide.ocp.lowering import lower
from sqpglide.ocp.problem import OCP, PathConstraint
from sqpglide.ocp.verify import DENSE_TOL, dense_verify, violation_peaks
from sqpglide.qp import QPProblem, solve_on_working_set, solve_qp
from sqpglide.sugv.model import params as P
from sqpglide.sugv.range_problem import range_ocp

DEG = np.pi / 180


def bulge_ocp() -> OCP:
    """max x(3) for x'' = u, |u| <= 1, v = x' <= 1: sampled at the nodes only, the optimal
    speed bulges above its bound between them."""
    def dyn(x, u, t):
        return np.stack([x[..., 1], u[..., 0]], axis=-1)
    return OCP(dynamics=dyn, x0=[0.0, 0.0], t_max=3.0, u_lower=[-1.0], u_upper=[1.0],
               objective=lambda xf, tf: -xf[0],
               path=[PathConstraint("v", lambda x, u, t: x[..., 1], -np.inf, 1.0, scale=1.0)],
               x_scale=[1.0, 1.0], u_scale=[1.0], objective_scale=1.0, name="bulge")


def solve_bulge(rounds):
    return solve_cvp(bulge_ocp(), 4,
                     {"kind": "linear", "samples": "nodes", "sample_rounds": rounds, "dt_max": 0.01,
                      "dense_dt": 0.001}, u_guess=[0.0])


def test_sample_refinement_makes_an_optimum_that_bulges_between_samples_dense_feasible():
    plain, refined = solve_bulge(0), solve_bulge(6)
    assert plain.nlp.success and refined.nlp.success
    assert plain.verification["violations"]["v"]["relative"] > 0.1          # 25 % over between nodes
    assert refined.verification["violations"]["v"]["relative"] <= DENSE_TOL
    rounds = refined.extra["sample_rounds"]
    assert rounds[0]["samples_added"] == 0 and not rounds[0]["dense_feasible"]
    assert rounds[-1]["dense_feasible"] and all(r["samples_added"] > 0 for r in rounds[1:])
    worst = [r["max_violation_relative"] for r in rounds]
    assert all(b < a for a, b in zip(worst, worst[1:]))
    # more rows only constrain: the refined optimum is no better, and the NLP counts every round
    assert refined.objective >= plain.objective - 1e-9
    assert refined.nlp.nit == sum(r["iterations"] for r in rounds)
    assert [r["constraint_rows"] for r in rounds] == sorted(r["constraint_rows"] for r in rounds)


def test_violation_peaks_are_the_local_maxima_above_the_threshold():
    ocp = bulge_ocp()
    t = np.linspace(0.0, 3.0, 301)
    v = 1.0 + 0.2 * np.sin(2 * np.pi * t / 1.5)          # peaks at 0.375 and 1.875
    X = np.stack([np.zeros_like(t), v], axis=1)
    peaks = violation_peaks(ocp, {"t": t, "X": X, "u": np.zeros((t.size, 1))}, 1e-3)
    assert peaks["v"] == pytest.approx([0.375, 1.875], abs=0.01)
    assert violation_peaks(ocp, {"t": t, "X": X, "u": np.zeros((t.size, 1))}, 1e-3, names=())  == {}


def test_extra_samples_between_steps_follow_the_hermite_interpolant_and_refuse_unknown_names():
    ocp = bulge_ocp()
    tr = CVPTranscription(ocp, np.linspace(0, 3, 4), {"kind": "linear", "samples": "nodes", "dt_max": 0.1},
                          extra_samples={"v": [0.55, 2.0]})
    base = CVPTranscription(ocp, np.linspace(0, 3, 4), {"kind": "linear", "samples": "nodes", "dt_max": 0.1})
    assert tr.m_ineq == base.m_ineq + 1              # 2.0 s is a step point: a sample there already
    U = np.array([[1.0], [-0.5], [0.3], [0.0]])
    z = tr.initial_guess(U)
    ver = dense_verify(ocp, tr.control(z), 1e-4)
    v_at = np.interp(0.55, ver["t"], ver["X"][:, 1])
    rows = tr.evaluate(z)["cin"]
    assert 1.0 - v_at == pytest.approx(rows[:tr.m_ineq][np.argmin(np.abs(rows - (1.0 - v_at)))], abs=1e-6)
    with pytest.raises(ValueError, match="no path constraint named 'w'"):
        CVPTranscription(ocp, np.linspace(0, 3, 4), extra_samples={"w": [1.0]})


def random_qp(seed: int, m: int = 400, n: int = 12) -> QPProblem:
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    G = rng.normal(size=(m, n))
    h = np.r_[rng.uniform(0.0, 0.05, 20), rng.uniform(0.5, 5.0, m - 20)]
    return QPProblem(P=M @ M.T + np.eye(n), q=rng.normal(size=n) * 5, G=G, h=h,
                     lb=-np.ones(n), ub=np.ones(n))


@pytest.mark.parametrize("seed", range(4))
def test_the_working_set_gives_the_whole_qps_answer_checked_on_every_row(seed):
    qp = random_qp(seed)
    whole = solve_qp(qp, "clarabel")
    ws = solve_on_working_set(qp, lambda p: solve_qp(p, "clarabel"))
    assert whole.ok and ws.ok
    assert ws.working_set["rows"] < qp.G.shape[0]
    assert ws.x == pytest.approx(whole.x, abs=1e-6)
    assert ws.z.size == qp.G.shape[0] and np.all(ws.z[~(qp.h <= 0.1)] >= -1e-9)
    assert ws.residuals["primal_scaled"] <= 1e-7


def test_interior_minimum_ignores_the_ends():
    t = np.arange(6.0)
    assert interior_minimum(t, np.array([5.0, 4.0, 3.0, 2.0, 1.0, 0.0])) is None
    assert interior_minimum(t, np.array([5.0, 1.0, 3.0, 0.5, 2.0, 0.0])) == (3.0, 0.5)


@pytest.fixture(scope="module")
def uniform_n20():
    ocp = range_ocp("reference", "thesis")
    return solve_cvp(ocp, make_grid("uniform", 0.0, ocp.t_max, 20),
                     {"samples": "nodes", "sqp": {"maxiter": 600}}, u_guess=np.full(20, 4 * DEG))


def test_uniform_n20_is_stopped_at_the_touch_of_the_ground_with_its_diagnosis(uniform_n20):
    res = uniform_n20
    graze = res.extra["graze"]
    assert not res.nlp.success and res.nlp.certificate is None
    assert res.nlp.message.startswith("no maximizer")
    assert 0.0 <= graze["depth"] <= 1e-5 * 1e4 and 760.0 < graze["t_touch"] < res.t_s - 10.0
    assert res.nlp.nit < 100                       # without the watch: 177 iterations to the limit
    # the dense flight ends at the touch, well before the NLP's stop, or (a hair above the
    # ground there, which way depends on the last digits of the iterate) passes it within the
    # depth the watch saw and flies on: the graze either way
    ver = res.verification
    assert graze["t_touch"] + 1.0 < res.t_s
    if ver["t_s"] >= graze["t_touch"] + 1.0:
        near = np.abs(ver["t"] - graze["t_touch"]) < 10.0
        assert 0.0 < ver["X"][near, P.H].min() <= graze["depth"]


def test_the_watch_leaves_a_run_without_a_touch_alone():
    ocp = range_ocp("reference", "thesis")
    tr = CVPTranscription(ocp, make_grid("exponential", 0.0, ocp.t_max, 10), {"samples": "nodes"})
    watch = GrazeWatch(tr)
    z = tr.initial_guess(np.full((10, 1), 4 * DEG))
    for _ in range(5):
        assert watch(z) is False
    assert watch.found is None


class _Profile:
    """A transcription stand-in for the watch: a stop scale and one Delta profile."""
    def __init__(self, dip):
        self.ocp = type("O", (), {"stop_scale": 1e4})()
        self.t = np.linspace(0.0, 100.0, 11)
        self.D = np.r_[5e4, 3e4, 1e4, dip, 1e4, 2e4, 1e4, 5e3, 2e3, 1e3, 500.0]

    def stop_profile(self, x):
        return self.t, self.D


@pytest.mark.parametrize("dip, fires", [(0.05, True), (-0.05, True), (-3.3e7, False), (50.0, False)])
def test_the_watch_counts_a_dip_near_zero_from_either_side_and_no_other(dip, fires):
    """A touch is an interior minimum within GRAZE_DEPTH of the stop's scale of zero, on three
    iterations in a row; a dip far below the manifold (an infeasible iterate) is none."""
    watch = GrazeWatch(_Profile(dip))
    stopped = False
    for _ in range(3):
        try:
            watch(np.zeros(1))
        except StopIteration:
            stopped = True
    assert stopped is fires and (watch.found is not None) is fires
    if fires:
        assert watch.found["t_touch"] == 30.0 and watch.found["depth"] == dip


def test_the_range_problem_refuses_an_unknown_formulation():
    with pytest.raises(ValueError, match="formulation: 'closed' is not one of"):
        range_ocp("reference", "thesis", formulation="closed")


def test_the_time_scaled_problem_keeps_the_compiled_integrator_and_matches_generic_rk4():
    ocp = range_ocp("reference", "thesis", formulation="ground_arc")
    low = lower(ocp, normalize_time=True, t_guess=100.0).ocp
    assert low.integrator is not None
    n = 1000
    x0 = low.x0[None]
    u = np.full((1, 2 * n + 1, 1), 4 * DEG)
    from sqpglide.ocp.problem import rk4_batch
    fast = low.integrate(x0, np.zeros(1), np.array([1.0 / n]), np.array([n]), u)
    generic = rk4_batch(low.dynamics, x0, np.zeros(1), np.array([1.0 / n]), np.array([n]), u)
    assert fast[0, -1, :P.ALEPH + 1] == pytest.approx(generic[0, -1, :P.ALEPH + 1], rel=1e-9, abs=1e-6)
    assert np.all(fast[0, :, -1] == 100.0)


def test_the_ground_arc_closure_by_collocation_has_the_first_crossing_optimum():
    """The continuous problem has a maximizer: with the path constraints imposed everywhere the
    closure's optimum is the first-crossing one and does not touch the ground (its KKT point on
    the same mesh, from the same guess)."""
    from sqpglide.collocation.solve import solve_collocation
    from sqpglide.runs.runners import closest_approach
    settings = dict(n_intervals=40, degrees=4, max_refinements=0, feasibility_refinements=0)
    out = {}
    for formulation in ("first_crossing", "ground_arc"):
        ocp = range_ocp("reference", "thesis", formulation=formulation)
        res = solve_collocation(ocp, settings, u_guess=[5 * DEG], t_guess=766.0)
        assert res.nlp.success and res.nlp.kkt["stationarity"] <= 1e-5
        out[formulation] = res
    xf = {k: r.transcription.evaluate(r.z)["x_f"] for k, r in out.items()}
    assert xf["ground_arc"][P.ALEPH] == pytest.approx(xf["first_crossing"][P.ALEPH], abs=1.0)
    assert out["ground_arc"].t_f == pytest.approx(out["first_crossing"].t_f, abs=0.5)
    ver = out["ground_arc"].verification
    approach = closest_approach({"t": ver["t"], "x": ver["X"]})
    assert approach["h_min_before_descent_m"] > 50.0
    assert ver["violations"]["boundary:ground"]["max_violation"] < 5.0      # metres, on the first mesh
