"""The QP stated in cvxpy (from scipy.sparse constants) agrees with the qpsolvers path."""
import numpy as np
import pytest
import scipy.sparse as sp

from sqpglide.collocation import LGTranscription
from sqpglide.collocation.scp_sparse import scp_sparse
from sqpglide.problems import cstr_ocp
from sqpglide.qp import QPProblem, solve_qp


def _random_qp(seed=0, n=30, me=8, mi=12):
    rng = np.random.default_rng(seed)
    L = sp.random(n, n, density=0.2, random_state=seed) + sp.identity(n)
    P = (L @ L.T).tocsc()
    x0 = rng.standard_normal(n)
    A = sp.random(me, n, density=0.3, random_state=seed + 1).tocsc()
    G = sp.random(mi, n, density=0.3, random_state=seed + 2).tocsc()
    return QPProblem(P=P, q=rng.standard_normal(n), G=G, h=G @ x0 + rng.random(mi) - 0.3, A=A, b=A @ x0,
                     lb=x0 - 0.5, ub=x0 + 0.5)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cvxpy_backend_matches_clarabel_through_qpsolvers_and_passes_our_check(seed):
    qp = _random_qp(seed)
    a, b = solve_qp(qp, "clarabel", fallback=False), solve_qp(qp, "cvxpy", fallback=False)
    assert a.ok and b.ok and b.backend == "cvxpy"
    assert np.allclose(b.x, a.x, atol=1e-7)
    assert np.allclose(b.y, a.y, atol=1e-6) and np.allclose(b.z, a.z, atol=1e-6)
    assert np.allclose(b.z_box, a.z_box, atol=1e-6)             # same sign convention for the box


def test_the_collocation_scp_reaches_the_same_optimum_with_cvxpy_subproblems():
    tr = LGTranscription(cstr_ocp(), np.linspace(0, 1, 6), 4)
    z0 = tr.initial_guess()
    a = scp_sparse(tr, z0)
    b = scp_sparse(tr, z0, qp_solver="cvxpy")
    assert a.success and b.success
    assert b.fun == pytest.approx(a.fun, rel=1e-8)
    assert b.kkt["stationarity"] < 1e-5


def test_the_collocation_qp_option_is_validated_by_name():
    from sqpglide.errors import InputError
    from sqpglide.runs.config import RunConfig
    with pytest.raises(InputError, match="--colloc-qp"):
        RunConfig(colloc_qp="cvxopt").validate()
    assert RunConfig(colloc_qp="cvxpy").solver_inputs("collocation")["colloc_qp"] == "cvxpy"
    # the collocation run's backend is its own option: --qp-solver (the CVP runs') does not decide it
    inputs = RunConfig(colloc_qp="osqp", qp_solver="daqp").solver_inputs("collocation")
    assert inputs["colloc_qp"] == "osqp" and "qp_solver" not in inputs
