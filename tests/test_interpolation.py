"""PCHIP (4.52)-(4.57) and the other control interpolants."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import PchipInterpolator

from sqpglide.cvp.interpolation import NodalControl, interpolate, pchip_slopes


@pytest.mark.parametrize("seed", range(5))
def test_pchip_matches_scipy(seed):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 10, 8))
    t = np.unique(t)
    u = rng.normal(size=t.size)
    tq = np.linspace(t[0], t[-1], 301)
    assert np.allclose(interpolate(t, u, tq), PchipInterpolator(t, u)(tq), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 6.0), min_size=3, max_size=12),
       st.floats(1.0, 200.0))
def test_pchip_preserves_box(values, chi):
    t = np.geomspace(1.0, chi + 1.0, len(values)) - 1.0
    u = np.array(values)
    tq = np.linspace(t[0], t[-1], 500)
    v = interpolate(t, u, tq)
    assert v.min() >= u.min() - 1e-12 and v.max() <= u.max() + 1e-12


def test_batched_interpolation_and_kinds():
    t = np.array([0.0, 1.0, 3.0, 4.0])
    U = np.array([[0.0, 1.0, 1.0, 0.0], [2.0, 0.0, 1.0, 3.0]])
    tq = np.array([0.0, 0.5, 2.0, 4.0])
    out = interpolate(t, U, tq)
    assert out.shape == (2, 4)
    assert np.allclose(out[1], interpolate(t, U[1], tq))
    assert np.allclose(interpolate(t, U[0], tq, "linear"), [0, 0.5, 1, 0])
    assert np.allclose(interpolate(t, U[0], tq, "constant"), [0, 0, 1, 0])
    assert np.allclose(pchip_slopes(t, U[0])[0, 1:3], 0.0)     # flat at plateau nodes


def test_nodal_control_validation():
    with pytest.raises(ValueError, match="t_nodes"):
        NodalControl([0.0, 0.0, 1.0], [1, 2, 3])
    with pytest.raises(ValueError, match="values"):
        NodalControl([0.0, 1.0], [1, 2, 3])
    with pytest.raises(ValueError, match="kind"):
        NodalControl([0.0, 1.0], [1, 2], kind="spline")


def test_smooth_pchip_is_pchip_away_from_flat_data_and_smooth_everywhere():
    from sqpglide.cvp.interpolation import smooth_pchip_slopes
    t = np.array([0.0, 1.0, 2.5, 4.0, 6.0])
    u = np.array([0.0, 1.0, 3.0, 3.5, 6.0])            # strictly monotone data
    D = pchip_slopes(t, u)[0]
    Ds = smooth_pchip_slopes(t, u, 1e-6)[0]
    assert np.allclose(Ds[1:-1], D[1:-1], rtol=1e-6)   # interior slopes agree
    # through a flat spot, exact PCHIP's slope has a kink in the data, the smooth one does not
    def slope(v, f):
        return f(t, np.array([0.0, 1.0, 1.0 + v, 3.0, 6.0]))[0, 1]
    h = 1e-4
    for f, smooth in ((pchip_slopes, False), (lambda a, b: smooth_pchip_slopes(a, b, 0.05), True)):
        left = (slope(0.0, f) - slope(-h, f)) / h
        right = (slope(h, f) - slope(0.0, f)) / h
        assert (abs(left - right) < 0.05 * (abs(left) + abs(right) + 1e-12)) == smooth


def test_smooth_pchip_nearly_preserves_the_box():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 850, 12))
    t[0], t[-1] = 0, 850
    u = rng.uniform(0, 6, 12)
    tq = np.linspace(0, 850, 4001)
    v = interpolate(t, u, tq, "pchip_smooth")
    eps = 1e-3 * 6 / 850
    assert v.min() >= -1e-3 and v.max() <= 6 + 1e-3
    assert np.allclose(interpolate(t, u, t, "pchip_smooth"), u)      # interpolates the nodes
    assert eps > 0


def test_pchip_has_a_kink_where_neighbouring_nodes_are_equal():
    """At U_1 = U_2 the interpolant's one-sided derivatives in U_1 differ (the slope branch
    switches), and min_node_step reports the distance to that kink."""
    from sqpglide.cvp.interpolation import min_node_step
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    U = np.array([0.0, 1.0, 1.0, 2.0, 1.5])
    x = np.linspace(0.0, 4.0, 81)
    h = 1e-6

    def f(u1):
        V = U.copy()
        V[1] = u1
        return interpolate(t, V, x)
    right = (f(1.0 + h) - f(1.0)) / h
    left = (f(1.0) - f(1.0 - h)) / h
    assert np.max(np.abs(right - left)) > 0.1
    assert min_node_step(U)[0] == 0.0
    assert min_node_step(U + np.array([0, 0, 0.01, 0, 0]))[0] == pytest.approx(0.01)
    # away from the kink the derivative is continuous
    V = U + np.array([0, 0, 0.3, 0, 0])
    r = (interpolate(t, V + h * np.eye(5)[1], x) - interpolate(t, V, x)) / h
    l = (interpolate(t, V, x) - interpolate(t, V - h * np.eye(5)[1], x)) / h
    assert np.max(np.abs(r - l)) < 1e-4


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(-3, 3), min_size=3, max_size=9), st.integers(0, 10 ** 6))
def test_on_its_piece_the_branch_formula_is_pchip_and_smooth_beyond(levels, seed):
    """Nodal values with ties (zero secants, the kinks of PCHIP): the branch PCHIP takes holds
    its piece rows, equals PCHIP there and at nearby points inside the piece."""
    from sqpglide.cvp.interpolation import branch_rows, pchip_branch, pchip_slopes_branch
    rng = np.random.default_rng(seed)
    u = np.array(levels, dtype=float) * 0.5
    t = np.cumsum(rng.uniform(0.5, 2.0, u.size)) - 0.5
    b = pchip_branch(t, u)
    G = branch_rows(t, b)
    assert np.all(G @ u >= -1e-12)
    np.testing.assert_allclose(pchip_slopes_branch(t, u, b), pchip_slopes(t, u), atol=1e-12)
    for _ in range(5):
        v = u + 0.05 * rng.normal(size=u.size)
        if np.all(G @ v >= 0):
            np.testing.assert_allclose(pchip_slopes_branch(t, v, b), pchip_slopes(t, v), atol=1e-12)


def test_flipping_a_secant_row_gives_the_neighbouring_piece():
    from sqpglide.cvp.interpolation import branch_rows, pchip_branch
    t = np.arange(5.0)
    u = np.array([0.0, 1.0, 1.0, 2.0, 1.5])         # secant 1 is zero: on two pieces at once
    b = pchip_branch(t, u)
    other = b.flipped(1)
    assert other.sigma[1] == -b.sigma[1]
    for piece in (b, other):
        assert np.all(branch_rows(t, piece) @ u >= -1e-12)
    held = b.with_secant(1, 0)
    rows = branch_rows(t, held)
    v = u.copy()
    v[2] += 0.1
    assert np.any(rows @ v < 0)                      # held at zero: both signs are constrained


def test_interpolation_matrices_reproduce_interpolate_for_every_kind():
    from sqpglide.cvp.interpolation import KINDS, interpolation_matrices, nodal_slopes
    t_nodes = np.array([0.0, 1.0, 2.5, 4.0, 7.0])
    U = np.array([[0.1, 0.3, 0.2, 0.2, 0.5], [0.0, -0.4, 0.1, 0.3, 0.2]])
    t = np.linspace(-0.5, 7.5, 57)
    for kind in KINDS:
        Wu, Wd = interpolation_matrices(t_nodes, t, kind)
        D = nodal_slopes(t_nodes, U, kind, 0.05)
        u = U @ Wu.T + (0.0 if D is None else D @ Wd.T)
        np.testing.assert_allclose(u, interpolate(t_nodes, U, t, kind, 0.05), atol=1e-15)


@pytest.mark.parametrize("gap", [1e-3, 1e-7])
def test_slope_jacobian_is_exact_next_to_a_kink(gap):
    """Two nodal values ``gap`` apart: the harmonic mean's curvature there is of order 1/gap,
    so a forward difference with step h errs by about h/gap; the complex step does not."""
    from sqpglide.cvp.interpolation import pchip_branch, pchip_slopes_branch, slope_jacobian
    t_nodes = np.array([0.0, 1.0, 2.5, 4.0, 7.0, 9.0])
    u = np.array([0.1, 0.3, 0.3 + gap, 0.2, 0.25, 0.1])
    br = pchip_branch(t_nodes, u)
    J = slope_jacobian(t_nodes, u)
    eye = np.eye(u.size)

    def slopes(v):
        return pchip_slopes_branch(t_nodes, v, br)[0]

    def central(h):
        return np.array([(slopes(u + h * e) - slopes(u - h * e)) / (2 * h) for e in eye]).T
    h = 1e-3 * gap
    richardson = (4.0 * central(h / 2) - central(h)) / 3.0      # error O(h^4 / gap^4)
    np.testing.assert_allclose(J, richardson, atol=1e-6 * np.max(np.abs(J)))
    # on its piece it is PCHIP's own derivative (the natural branch at u)
    h = 1e-4 * gap
    forward = np.array([(pchip_slopes(t_nodes, u + h * e) - pchip_slopes(t_nodes, u))[0] / h for e in eye]).T
    np.testing.assert_allclose(J, forward, atol=1e-3 * np.max(np.abs(J)))
