"""Indirect vs direct: control vector iteration (4.26) against CVP + SQP on the CSTR."""
import numpy as np
import pytest

from sqpglide.cvp import uniform_grid
from sqpglide.cvp.solve import solve_cvp
from sqpglide.problems.pontryagin import control_vector_iteration
from sqpglide.problems import cstr_ocp


@pytest.fixture(scope="module")
def cvi():
    return control_vector_iteration(cstr_ocp(), n_grid=81, W=0.5, tol=1e-6, maxiter=400)


def test_cvi_converges_and_the_hamiltonian_is_constant(cvi):
    assert cvi.converged
    # autonomous problem, free final state: H is constant along the optimum; the discrete H
    # carries an error at the switch off the control bound that shrinks as the grid is refined
    assert np.ptp(cvi.hamiltonian) < 3e-2 * np.max(np.abs(cvi.hamiltonian))
    fine = control_vector_iteration(cstr_ocp(), n_grid=161, W=0.5, tol=1e-6, maxiter=400)
    assert np.ptp(fine.hamiltonian) < 0.6 * np.ptp(cvi.hamiltonian)
    # co-state boundary condition (4.19): lambda(t_f) = dphi/dx = (0, 0, 1)
    np.testing.assert_allclose(cvi.costate[-1], [0, 0, 1], atol=1e-6)
    # dH/du = 0 wherever the control is strictly inside its box (4.18)
    inside = (cvi.u[:, 0] > 1e-6) & (cvi.u[:, 0] < 1.2 - 1e-6)
    assert np.max(np.abs(cvi.dH_du[inside])) < 1e-4


def test_indirect_and_direct_costs_agree(cvi):
    ocp = cstr_ocp()
    direct = solve_cvp(ocp, uniform_grid(0, 0.8, 41),
                       {"kind": "linear", "qp_solver": "osqp", "dt_max": 0.01, "sample_dt": 0.01})
    J = direct.nlp.fun * ocp.objective_scale
    assert direct.nlp.success
    assert abs(J - cvi.cost) / cvi.cost < 2e-3
