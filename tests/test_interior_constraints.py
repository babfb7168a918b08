"""Constraints at interior times (``OCP.interior``, :class:`sqpglide.InteriorConstraint`): the
minimum-energy double integrator through waypoints against the clamped cubic spline, in both
transcriptions, with their derivatives checked against differences and against IPOPT."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sqpglide as sg
from sqpglide.collocation import LGTranscription
from sqpglide.collocation.derivatives import interior_hessian_block, sparse_jacobian
from sqpglide.cvp.transcription import CVPTranscription
from sqpglide.ocp.lowering import lower
from sqpglide.ocp.verify import dense_verify
from sqpglide.problems.waypoints import TIMES, VALUES, waypoints_ocp, waypoints_optimum


@pytest.mark.parametrize("side, active", [("eq", [0, 1]), ("above", [0]), ("below", [1])])
def test_waypoints_by_both_methods_meet_the_clamped_spline(side, active):
    """Through the waypoints, above them or below them: both methods with default settings
    reach the energy of the clamped cubic spline through the ends and the active waypoints
    (Holladay's theorem, by SciPy), certified and dense-feasible; the flight passes through
    the active waypoints and stays on its side of the others."""
    ref = waypoints_optimum(side)
    assert ref["active"] == active
    col = sg.solve_collocation(waypoints_ocp(side))
    cvp = sg.solve_cvp(waypoints_ocp(side), 21)
    assert col.converged and col.hp_reason == "tolerance" and col.verified
    assert cvp.converged and cvp.nlp.certificate == "kkt" and cvp.verified
    for res in (col, cvp):
        assert res.objective == pytest.approx(ref["objective"], rel=1e-8)
        x = res.state(np.asarray(TIMES))[:, 0]
        np.testing.assert_allclose(x[active], np.asarray(VALUES)[active], atol=1e-7)
        assert res.verification["violations"]["interior:waypoints"]["relative"] <= 1e-7
    y = np.asarray(VALUES)
    if side == "above":
        assert np.all(col.state(np.asarray(TIMES))[:, 0] >= y - 1e-7)
    if side == "below":
        assert np.all(col.state(np.asarray(TIMES))[:, 0] <= y + 1e-7)


def test_the_costate_jumps_at_an_active_waypoint_and_the_control_does_not():
    """Pontryagin at an interior-time condition on x: lambda_v is continuous, so the optimal
    control u = -lambda_v / 2 has no jump at t_j (the spline is C2), while the collocation's
    continuity multipliers of x jump there by the waypoint's multiplier."""
    col = sg.solve_collocation(waypoints_ocp("eq"))
    spline = waypoints_optimum("eq")["spline"]
    for t in TIMES:
        left, right = col.control(np.array([t - 1e-6, t + 1e-6]))[:, 0]
        assert left == pytest.approx(right, abs=1e-4)
        assert left == pytest.approx(spline(t, 2), rel=1e-5)


def _random_point(tr, z, seed=0):
    return z + 0.05 * np.random.default_rng(seed).standard_normal(z.size)


def test_interior_rows_enter_the_collocation_jacobian_and_hessian():
    """At a point away from the optimum the sparse Jacobian's interior-time rows equal the
    dense forward differences of the NLP, and the block of their curvature (here with a
    nonlinear condition, x(t_1) v(t_2)^2) equals second differences of nu' c_eq - lam' c_in."""
    base = waypoints_ocp("eq")
    cond = [sg.InteriorConstraint("mixed", lambda X: np.r_[X[0, 0] * X[1, 1] ** 2, np.sin(X[1, 0])],
                                  lower=[0.0, -0.5], upper=[0.0, np.inf])]
    low = lower(dataclasses.replace(base, interior=cond), normalize_time=False).ocp
    tr = LGTranscription(low, np.array([0.0, 0.35, 0.7, 1.0]), 4)
    lay = tr.layout
    assert lay.interior_eq_rows.size == 1 and lay.interior_ineq_rows.size == 1
    z = _random_point(tr, tr.initial_guess(u_const=[0.3]))
    g, Je, Ji = tr.jacobian(z)
    g2, Je2, Ji2, _ = sparse_jacobian(tr, z)
    np.testing.assert_allclose(Je2.toarray()[lay.interior_eq_rows], Je[lay.interior_eq_rows], atol=1e-6)
    np.testing.assert_allclose(Ji2.toarray()[lay.interior_ineq_rows], Ji[lay.interior_ineq_rows], atol=1e-6)
    rng = np.random.default_rng(1)
    nu, lam = rng.normal(size=lay.m_eq), rng.uniform(size=lay.m_ineq)
    cols, H = interior_hessian_block(tr, z, nu, lam, cost=False)

    def lagrangian(v):
        e = tr.evaluate(v)
        return float(nu[lay.interior_eq_rows] @ e["ceq"][lay.interior_eq_rows]
                     - lam[lay.interior_ineq_rows] @ e["cin"][lay.interior_ineq_rows])
    h = 1e-4
    for a, b in [(0, 0), (0, 3), (1, 3), (2, 2)]:
        ea, eb = np.zeros(z.size), np.zeros(z.size)
        ea[cols[a]], eb[cols[b]] = h, h
        second = (lagrangian(z + ea + eb) - lagrangian(z + ea - eb) - lagrangian(z - ea + eb)
                  + lagrangian(z - ea - eb)) / (4 * h * h)
        assert H[a, b] == pytest.approx(second, rel=1e-4, abs=1e-6)


@pytest.mark.parametrize("sensitivities", ["fd", "exact"])
def test_interior_rows_enter_the_cvp_jacobian(sensitivities):
    """The CVP's interior-time rows, read from the shooting states at the interior times: their
    Jacobian equals central differences of the NLP with either sensitivities."""
    low = lower(waypoints_ocp("above"), normalize_time=False).ocp
    nodes = np.union1d(np.linspace(0.0, 2.0, 6), TIMES)
    tr = CVPTranscription(low, nodes, {"kind": "linear", "sensitivities": sensitivities})
    z = _random_point(tr, tr.initial_guess(np.full(nodes.size, 0.5)), seed=2)
    _, Je, Ji = tr.jacobian(z)
    ref = tr.central_jacobian(z)
    lay = tr.layout
    assert lay.interior_ineq_rows.size == 2 and lay.interior_eq_rows.size == 0
    np.testing.assert_allclose(Ji[lay.interior_ineq_rows], ref[1 + tr.m_eq + lay.interior_ineq_rows],
                               atol=1e-7)
    np.testing.assert_allclose(Je, ref[1:1 + tr.m_eq], atol=1e-5)
    Jse, Jsi = tr.sparse_jacobian(z)                       # assembled from the elements
    np.testing.assert_allclose(Jsi.toarray(), Ji, atol=1e-12)
    np.testing.assert_allclose(Jse.toarray(), Je, atol=1e-12)


def test_ipopt_solves_the_identical_nlp_with_interior_rows():
    """The CasADi twin's interior-time rows: IPOPT on the collocation's final NLP reaches the
    same objective."""
    pytest.importorskip("casadi")
    from sqpglide.collocation.ipopt import solve_ipopt
    col = sg.solve_collocation(waypoints_ocp("eq"))
    ip = solve_ipopt(col.transcription, col.z)
    assert ip.success and ip.fun == pytest.approx(col.nlp.fun, rel=1e-9)


def test_a_parameter_reaches_an_interior_constraint():
    """With static parameters the condition takes p last, fun(X, p): a waypoint height that is a
    parameter fixed by its bounds gives the fixed waypoint's optimum."""
    y = np.asarray(VALUES)
    ocp = sg.OCP(dynamics=lambda x, u, t, p: np.stack([x[..., 1], u[..., 0]], axis=-1), x0=[0.0, 0.0],
                 final_time=2.0, u_lower=[-100.0], u_upper=[100.0], objective=lambda xf, tf, p: 0.0,
                 running_cost=lambda x, u, t, p: u[..., 0] ** 2,
                 boundary=[sg.BoundaryConstraint("end", lambda x0, xf, tf, p: xf - np.array([0.2, 0.0]))],
                 interior_times=TIMES,
                 interior=[sg.InteriorConstraint("waypoints", lambda X, p: X[:, 0] - p)],
                 p0=y, p_lower=y, p_upper=y)
    col = sg.solve_collocation(ocp)
    assert col.converged and col.objective == pytest.approx(waypoints_optimum("eq")["objective"], rel=1e-8)


def test_the_dense_check_reads_the_interior_conditions():
    """A control that misses a waypoint is reported by the dense check, by name, with the
    relative violation at its scale."""
    ocp = lower(waypoints_ocp("eq"), normalize_time=False).ocp
    rep = dense_verify(ocp, lambda t: np.zeros((np.size(t), 1)))       # stays at x = 0
    v = rep["violations"]["interior:waypoints"]
    assert v["max_violation"] == pytest.approx(max(abs(y) for y in VALUES))


@pytest.mark.parametrize("change, match", [
    ({"interior_times": ()}, r"^OCP.interior_times: interior_cost or interior constraints need the times"),
    ({"interior": ["x(1) = 1"]}, r"^OCP.interior: expected InteriorConstraint entries, got str"),
    ({"interior": [sg.BoundaryConstraint("w", lambda x0, xf, tf: xf)]},
     r"^OCP.interior: expected InteriorConstraint entries, got BoundaryConstraint"),
    ({"boundary": [sg.InteriorConstraint("w", lambda X: X[:, 0])]},
     r"^OCP.boundary: expected BoundaryConstraint entries, got InteriorConstraint"),
    ({"interior": [sg.InteriorConstraint("w", lambda X: X[:, 0], lower=[0.0, 1.0, 2.0])]},
     r"^InteriorConstraint 'w'.lower: 3 values for 2 conditions"),
    ({"interior": [sg.InteriorConstraint("w", lambda X: X[5, 0])]},
     r"^InteriorConstraint 'w'.fun: raised IndexError on the states at the interior times \(X \(2, 2\)\)"),
    ({"interior": [sg.InteriorConstraint("w", lambda X: X[:, 0] / 0.0)]},
     r"^InteriorConstraint 'w'.fun: not finite"),
])
def test_malformed_interior_constraints_are_named(change, match):
    with np.errstate(all="ignore"):
        with pytest.raises(ValueError, match=match) as err:
            ocp = dataclasses.replace(waypoints_ocp("eq"), **change)
            ocp.check_functions()
    assert "\n" not in str(err.value)
