"""LG collocation of an OCP: spectral convergence, h-refinement, solver agreement."""
import numpy as np
import pytest
from scipy.optimize import minimize as scipy_minimize

import sqpglide as sg
from sqpglide.collocation import LGTranscription
from sqpglide.ocp.problem import OCP

EXACT = 0.5 * np.tanh(1.0)     # min 1/2 int (x^2 + u^2), dx/dt = u, x(0) = 1, t in [0, 1] (Riccati)


def lq_ocp():
    def dyn(x, u, t):
        return np.stack([u[..., 0], 0.5 * (x[..., 0] ** 2 + u[..., 0] ** 2)], axis=-1)
    return OCP(dynamics=dyn, x0=[1.0, 0.0], t_max=1.0, u_lower=[-10.0], u_upper=[10.0],
               objective=lambda xf, tf: xf[1], quadrature=(1,))


def solve(tr):
    return sg.minimize(**tr.nlp(), x0=tr.initial_guess(u_const=[0.0]))


def test_spectral_convergence_in_p():
    errs = []
    for N in (2, 3, 4, 6):
        r = solve(LGTranscription(lq_ocp(), [0, 1], N))
        assert r.success
        errs.append(abs(r.fun - EXACT))
    assert errs[-1] < 1e-10
    assert all(b < 0.02 * a for a, b in zip(errs, errs[1:]))


def test_h_refinement_converges_too():
    coarse = solve(LGTranscription(lq_ocp(), [0, 1], 2))
    fine = solve(LGTranscription(lq_ocp(), np.linspace(0, 1, 5), 2))
    assert abs(fine.fun - EXACT) < 0.1 * abs(coarse.fun - EXACT)


def test_our_sqp_and_slsqp_agree_on_the_collocation_nlp():
    tr = LGTranscription(lq_ocp(), [0, 0.4, 1], [3, 4])
    nlp = tr.nlp()
    z0 = tr.initial_guess(u_const=[0.0])
    ours = sg.minimize(**nlp, x0=z0)
    theirs = scipy_minimize(
        nlp["fun"],
        z0,
        jac=nlp["jac"],
        bounds=nlp["bounds"],
        constraints=nlp["constraints"],
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 200},
    )
    assert ours.success and theirs.success
    assert ours.fun == pytest.approx(theirs.fun, rel=1e-8)


def test_mesh_validation():
    with pytest.raises(ValueError, match="mesh_fractions"):
        LGTranscription(lq_ocp(), [0, 0.5], 3)
    with pytest.raises(ValueError, match="degrees"):
        LGTranscription(lq_ocp(), [0, 1], 0)


def test_scp_reaches_the_sqp_optimum():
    from sqpglide.collocation.cvxpy_scp import scp
    tr = LGTranscription(lq_ocp(), [0, 0.5, 1], [4, 4])
    z0 = tr.initial_guess(u_const=[0.0])
    r = scp(tr, z0)
    q = sg.minimize(**tr.nlp(), x0=z0)
    assert r.success and q.success
    assert r.fun == pytest.approx(q.fun, rel=1e-6)
    assert r.fun == pytest.approx(EXACT, rel=1e-6)
    h = r.history
    assert {"f", "cv", "pred", "ratio", "accepted", "trust", "qp_time", "qp_status"} <= set(h[0])
    assert any(not rec["accepted"] for rec in h) or all(rec["accepted"] for rec in h[:-1])


def test_hp_refinement_drives_the_error_estimate_below_tolerance():
    from sqpglide.collocation import solve_hp
    out = solve_hp(lq_ocp(), {"degrees": 2, "tol": 1e-8, "nlp": "scp_sparse", "max_refinements": 8,
                              "max_points": 400}, mesh=[0.0, 1.0])
    errs = [h["max_error"] for h in out.history]
    assert out.converged and errs[-1] <= 1e-8 < errs[0]
    assert out.result.fun == pytest.approx(EXACT, rel=1e-8)


def test_hp_collocation_and_pontryagin_agree_on_the_cstr():
    from sqpglide.collocation import solve_hp
    from sqpglide.problems.pontryagin import control_vector_iteration
    from sqpglide.problems import cstr_ocp
    ocp = cstr_ocp()
    out = solve_hp(ocp, {"degrees": 3, "tol": 1e-6, "max_refinements": 5, "nlp": "scp_sparse",
                         "max_points": 400}, mesh=[0.0, 1.0])
    errs = [h["max_error"] for h in out.history]
    assert errs[-1] < 1e-2 * errs[0]                      # refinement reduces the estimated error
    cvi = control_vector_iteration(ocp, n_grid=121, tol=1e-6)
    J = out.result.fun * ocp.objective_scale
    assert J == pytest.approx(cvi.cost, rel=2e-4)
