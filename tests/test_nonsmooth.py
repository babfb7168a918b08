"""Certificates on kinks: the one-sided test and CVP with PCHIP solved piece by piece."""
import numpy as np
import pytest

from sqpglide.cvp import uniform_grid
from sqpglide.cvp import make_grid
from sqpglide.cvp.pieces import (EXPLORE, EXPLORE_STALL_ITERATIONS, EXPLORE_STALL_STEP, piece_constraints,
                                 solve_on_pieces)
from sqpglide.cvp.solve import solve_cvp
from sqpglide.cvp.transcription import CVPTranscription
from sqpglide.ocp.problem import OCP
from sqpglide.problems import cstr_ocp
from sqpglide.sugv.range_problem import range_ocp
from sqpglide.ocp.lowering import lower
from sqpglide.sqp import minimize
from sqpglide.sqp.nonsmooth import certify_off_pieces


def test_the_one_sided_test_holds_at_a_kink_minimum_and_fails_off_it():
    # f = |x1 - x2| + (x1 + x2 - 1)^2: minimum on the kink x1 = x2 = 1/2
    f = lambda x: abs(x[0] - x[1]) + (x[0] + x[1] - 1.0) ** 2
    a = np.array([[-1.0, 1.0]]) / np.sqrt(2.0)
    ok = certify_off_pieces(f, np.array([0.5, 0.5]), np.zeros(2), a, None)
    assert ok["holds"] and ok["worst"] > 0.5
    # tilted by -3 (x1 - x2): the kink point is no longer stationary, descent along +(x1 - x2)
    g = lambda x: f(x) - 3.0 * (x[0] - x[1])
    bad = certify_off_pieces(g, np.array([0.5, 0.5]), np.zeros(2), a, None)
    assert not bad["holds"]
    d = bad["rows"][0]["direction"]
    assert d[0] - d[1] > 0 and bad["worst"] < -1.0
    # a bound that forbids the descent direction restores the certificate
    held = certify_off_pieces(g, np.array([0.5, 0.5]), np.zeros(2), a, [(None, 0.5), (0.5, None)])
    assert held["holds"]


def _tracking_ocp():
    """min int_0^1 (u - 1)^2 dt with u in [0, 2]: the optimum u = 1 has every secant zero,
    so it lies on a kink of PCHIP in every pair of nodal values; J* = 0."""
    return OCP(dynamics=lambda x, u, t: (u[..., :1] - 1.0) ** 2, x0=np.zeros(1), t_max=1.0,
               u_lower=[0.0], u_upper=[2.0], objective=lambda xf, tf: xf[0], quadrature=(0,),
               name="tracking")


def test_pchip_pieces_certify_an_optimum_that_lies_on_kinks():
    ocp = _tracking_ocp()
    grid = uniform_grid(0, 1, 6)
    u0 = np.array([0.3, 1.7, 0.6, 1.4, 0.2, 1.9])
    r = solve_cvp(ocp, grid,
                  {"kind": "pchip", "qp_solver": "clarabel", "dt_max": 0.01, "sample_dt": 0.01,
                   "sqp": {"maxiter": 200}}, u_guess=u0)
    assert r.nlp.certificate in ("kkt", "nonsmooth") and r.nlp.success
    assert r.nlp.fun == pytest.approx(0.0, abs=1e-8)
    np.testing.assert_allclose(r.U[:, 0], 1.0, atol=1e-4)


def test_a_held_secant_enters_the_piece_as_one_equality_with_its_true_multiplier():
    """The tracking problem (optimum u = 1, inside every piece that holds secants at zero) on
    the piece with secants 1 and 2 held: each held secant is one equality row, whose
    multiplier is the true one (zero here), and the merit's weights stay small.  As the
    opposite pair a'z >= 0, -a'z >= 0 the rows are active with any equal multipliers, and an
    interior-point QP returned 3.3 for each (3.9e5 on the SUGV's chi = 400)."""
    ocp = lower(_tracking_ocp(), normalize_time=True).ocp
    tr = CVPTranscription(ocp, uniform_grid(0, 1, 6), {"kind": "pchip", "dt_max": 0.01, "sample_dt": 0.01})
    branch = tr.natural_branch(tr.initial_guess(np.linspace(0.5, 1.5, 6)))[0]
    branch = branch.with_secant(1, 0).with_secant(2, 0)
    tr.set_branch([branch])
    G, owner = tr.piece_rows([branch])
    cons, m_held, m_sign = piece_constraints(G, owner, [branch])
    assert (m_held, m_sign) == (2, G.shape[0] - 4)         # one row per held secant, not two
    nlp = tr.nlp()
    r = minimize(nlp["fun"], tr.initial_guess(np.array([0.5, 0.8, 0.8, 0.8, 1.2, 1.5])), jac=nlp["jac"],
                 bounds=nlp["bounds"], constraints=list(nlp["constraints"]) + cons, qp_solver="clarabel",
                 options={"maxiter": 100})
    assert r.success and r.fun == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(r.x[:6] * ocp.u_scale[0], 1.0, atol=1e-4)
    assert np.max(np.abs(r.multipliers["eq"][-m_held:])) <= 1e-4
    assert max(h["penalty"] for h in r.history) <= 0.5


def test_cstr_single_shooting_with_pchip_reaches_the_multiple_shooting_optimum_with_a_certificate():
    """The case the docs describe: plain SQP with single shooting stalled on the kink u0 = u1 = 1.2."""
    ocp = cstr_ocp()
    grid = uniform_grid(0, 0.8, 11)
    kw = dict(kind="pchip", qp_solver="osqp", dt_max=0.01, sample_dt=0.01)   # the options both share
    single = solve_cvp(ocp, grid, {"shooting": "single", "sqp": {"maxiter": 300}, **kw})
    multiple = solve_cvp(ocp, grid, {"shooting": "multiple", "sqp": {"maxiter": 300}, **kw})
    assert single.nlp.certificate is not None and multiple.nlp.certificate is not None
    assert single.nlp.fun == pytest.approx(multiple.nlp.fun, rel=1e-6)
    assert single.nlp.fun * ocp.objective_scale == pytest.approx(0.0272084, abs=2e-7)


def test_the_exploration_hands_over_to_the_pieces_once_a_kink_holds_the_line_search_up():
    """Uniform N = 10 on the SUGV: the SQP on PCHIP itself stalls on a kink (line-search steps
    of 1e-4 and below); the exploration ends after EXPLORE_STALL_ITERATIONS such steps instead of
    running to EXPLORE, and the piece-by-piece solve certifies the optimum."""
    ocp = range_ocp("reference")
    r = solve_cvp(ocp, make_grid("uniform", 0.0, ocp.t_max, 10, None),
                  {"samples": "nodes", "sqp": {"maxiter": 600}}, u_guess=np.full(10, 4.0 * np.pi / 180))
    explore = [h for h in r.nlp.history if h["piece"] == -1]
    assert len(explore) < EXPLORE
    assert all(h["step"] < EXPLORE_STALL_STEP for h in explore[-EXPLORE_STALL_ITERATIONS:])
    assert r.nlp.certificate is not None and r.nlp.success
    assert r.verification["agrees"]


def test_a_callback_raising_stopiteration_on_a_piece_stops_the_search_without_a_certificate():
    """scipy's convention holds on the pieces too: the user's StopIteration is a stop, not a stall
    of the piece (which would hold secants at zero and go on)."""
    ocp = _tracking_ocp()
    u0 = np.array([0.3, 1.7, 0.6, 1.4, 0.2, 1.9])
    r0 = solve_cvp(ocp, uniform_grid(0, 1, 6),
                   {"kind": "pchip", "dt_max": 0.01, "sample_dt": 0.01, "sqp": {"maxiter": 5}}, u_guess=u0)
    tr, calls = r0.transcription, []

    def stop_at_four(x):
        calls.append(1)
        if len(calls) == 4:
            raise StopIteration
    r = solve_on_pieces(tr, tr.initial_guess(u0), qp_solver="clarabel", options={"maxiter": 200},
                        callback=stop_at_four, explore=2)
    assert len(calls) == 4 and r.status == 7
    assert r.nit == 4 and len(r.history) >= 4          # the stopped piece's iterations are counted
    assert r.certificate is None and not r.success
    assert r.piece_events == []
