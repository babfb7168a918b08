"""No false optimum: the dense re-simulation's own stop and objective are compared with the NLP's."""
import numpy as np
import pytest

from sqpglide.collocation.solve import solve_collocation
from sqpglide.problems import SKIM_RANGE, skim_ocp
from sqpglide.ocp.verify import VERIFY_TOL


def _solve(**options):
    """The skim problem on the coarse first mesh alone: its NLP skims the manifold between
    collocation points.  (One hp refinement already puts a mesh point at the control's switch,
    where the skim is, and its re-simulation agrees: the machinery under test needs the
    unrefined mesh.)"""
    opts = {"degrees": 4, "max_refinements": 0, "max_points": 200, "dense_dt": 1e-3, **options}
    return solve_collocation(skim_ocp(), opts, mesh=np.linspace(0, 1, 8), u_guess=[-0.2], t_guess=2.5)


def test_a_gap_between_the_nlp_and_its_resimulation_is_not_verified():
    """Without the refinement rounds the NLP converges next to the optimum (5.5), but its
    re-simulated control flies measurably less: reported, not verified, not converged."""
    r = _solve(feasibility_refinements=0)
    v = r.verification
    assert r.nlp.success
    assert -r.objective == pytest.approx(SKIM_RANGE, rel=1e-3)
    assert v["objective_gap"] > 100 * VERIFY_TOL
    assert v["objective_gap"] == pytest.approx(abs(v["objective"] - r.objective) / abs(r.objective))
    assert not v["agrees"] and not r.verified and not r.converged


def test_the_gap_drives_refinement_until_the_resimulation_agrees():
    r = _solve()
    v = r.verification
    assert r.nlp.success and r.verified
    assert v["objective_gap"] <= VERIFY_TOL
    assert -v["objective"] == pytest.approx(SKIM_RANGE, rel=VERIFY_TOL)
    assert len(r.degrees) > 7                                  # intervals were split
    assert any(h.get("split_intervals", 0) > 0 for h in r.history)


def test_cvp_reports_the_same_comparison():
    """Multiple-shooting CVP without a path constraint h >= 0 lets intermediate shooting
    intervals fly below the manifold (faster there): its NLP objective beats the true optimum,
    which only the comparison with the re-simulation (stopping at the first crossing) shows."""
    from sqpglide import solve_cvp
    opts = {"kind": "linear", "sample_dt": 0.05, "dense_window": 3.0, "dt_max": 0.01, "dense_dt": 1e-3,
            "sqp": {"maxiter": 60, "hessian": "block-sr1"}}       # the path that finds the false point
    r = solve_cvp(skim_ocp(), np.linspace(0.0, 3.0, 13), opts, u_guess=np.full((13, 1), -0.2))
    v = r.verification
    assert {"objective", "t_f", "objective_nlp", "t_f_nlp", "objective_gap", "t_f_gap", "agrees"} <= set(v)
    assert v["objective_gap"] == pytest.approx(abs(v["objective"] - r.objective) / abs(r.objective))
    assert -r.objective > SKIM_RANGE * (1 + 1e-3)               # better than possible: not a real flight
    assert v["stopped"] and v["t_f"] < r.t_f
    assert not v["agrees"] and v["objective_gap"] > 0.1


def _bad(**kw):
    from sqpglide.ocp.problem import OCP, PathConstraint
    base = dict(dynamics=lambda x, u, t: np.stack([2.0 - x[..., 1], u[..., 0]], axis=-1), x0=[0.0, 1.0],
                t_max=3.0, u_lower=[-1.0], u_upper=[1.0], objective=lambda xf, tf: -xf[0],
                stop=lambda x: x[..., 1])
    base.update(kw)
    if "path" in kw:
        base["path"] = (PathConstraint("h_rate", kw["path"], upper=1.0),)
    return OCP(**base)


@pytest.mark.parametrize("kw, match", [
    ({"dynamics": lambda x, u, t: x[..., 0]},
     r"OCP.dynamics: expected shape \(2, 2\).*got shape \(2,\).*vectorized"),
    ({"dynamics": lambda x, u, t: np.log(x - 5.0)}, "OCP.dynamics: not finite"),
    ({"path": lambda x, u, t: np.stack([x[..., 0], x[..., 1]], axis=-1)},
     r"PathConstraint 'h_rate'.fun: expected shape \(2,\).*got shape \(2, 2\)"),
    ({"stop": lambda x: x[..., 1:]}, r"OCP.stop: expected shape \(2,\)"),
    ({"objective": lambda xf, tf: np.array([xf[0], 1.0])}, r"OCP.objective: expected a scalar for one point"),
])
def test_a_malformed_problem_is_named_before_any_transcription(kw, match):
    from sqpglide import solve_cvp
    with pytest.raises(ValueError, match=match):
        solve_collocation(_bad(**kw), {"degrees": 3}, mesh=np.linspace(0, 1, 3), u_guess=[-0.2], t_guess=2.5)
    with pytest.raises(ValueError, match=match):
        solve_cvp(_bad(**kw), np.linspace(0.0, 3.0, 4), {"kind": "linear"}, u_guess=np.full((4, 1), -0.2))
