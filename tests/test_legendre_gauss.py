"""Legendre-Gauss nodes, weights and differentiation matrix (Appendix A.2)."""
import numpy as np
import pytest

from sqpglide.collocation import lagrange_interp_matrix, lg_collocation, lg_nodes_weights


@pytest.mark.parametrize("N", [1, 2, 5, 10, 20])
def test_gauss_quadrature_exact_to_degree_2N_minus_1(N):
    tau, w = lg_nodes_weights(N)
    for deg in range(2 * N):
        exact = (1 - (-1) ** (deg + 1)) / (deg + 1)
        assert np.dot(w, tau ** deg) == pytest.approx(exact, abs=1e-12)
    # and not beyond: P_N^2 (degree 2N) integrates to 2/(2N+1) but vanishes at every LG point
    PN = np.polynomial.legendre.Legendre.basis(N)
    assert np.dot(w, PN(tau) ** 2) == pytest.approx(0.0, abs=1e-20)
    assert 2 / (2 * N + 1) > 1e-3


@pytest.mark.parametrize("N", [2, 4, 8, 15])
def test_differentiation_matrix_exact_on_polynomials_of_degree_N(N):
    c = lg_collocation(N)
    s, tau, D = c["support"], c["tau"], c["D"]
    rng = np.random.default_rng(N)
    coef = rng.normal(size=N + 1)                  # degree N polynomial
    p = np.polynomial.Polynomial(coef)
    np.testing.assert_allclose(D @ p(s), p.deriv()(tau), atol=1e-9 * np.abs(coef).sum() * N ** 2)
    # rows sum to zero (derivative of a constant)
    np.testing.assert_allclose(D.sum(axis=1), 0.0, atol=1e-10)


def test_interpolation_matrix_reproduces_polynomials():
    c = lg_collocation(6)
    pts = np.linspace(-1, 1, 31)
    L = lagrange_interp_matrix(c["support"], pts)
    p = np.polynomial.Polynomial([0.3, -1.0, 2.0, 0.5, -0.7, 0.1, 0.05])
    np.testing.assert_allclose(L @ p(c["support"]), p(pts), atol=1e-10)


def test_spectral_convergence_on_a_smooth_ode():
    # y' = cos(3t) y on t in [0, 2], y(0) = 1: collocate the linear ODE exactly and compare
    t0, tf = 0.0, 2.0
    exact = np.exp(np.sin(3 * tf) / 3)
    errs = []
    for N in (4, 8, 12, 16):
        c = lg_collocation(N)
        tau, w, D = c["tau"], c["w"], c["D"]
        t = t0 + (tau + 1) * (tf - t0) / 2
        a = np.cos(3 * t)
        # D[:, 0] y0 + D[:, 1:] Y = (tf - t0)/2 a Y
        A = D[:, 1:] - np.diag((tf - t0) / 2 * a)
        Y = np.linalg.solve(A, -D[:, 0] * 1.0)
        yf = 1.0 + (tf - t0) / 2 * np.dot(w, a * Y)          # Gauss quadrature for the final state
        errs.append(abs(yf - exact))
    errs = np.array(errs)
    assert errs[-1] < 1e-9
    assert np.all(errs[1:] < errs[:-1] * 0.05)               # exponential (spectral) decay in N


def test_bad_N():
    with pytest.raises(ValueError, match="N"):
        lg_nodes_weights(0)


def test_an_interval_gets_its_own_copy_of_the_shared_lg_matrices():
    from sqpglide.collocation.legendre_gauss import lagrange_diff_matrix
    a = lg_collocation(5)
    a["D"][:] = 0.0
    a["w"][:] = 0.0
    b = lg_collocation(np.int64(5))
    np.testing.assert_array_equal(b["D"], lagrange_diff_matrix(b["support"], b["tau"]))
    assert np.sum(b["w"]) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="N: need a positive integer"):
        lg_collocation(2.5)
