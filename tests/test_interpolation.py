"""PCHIP (4.52)-(4.57) and the other control interpolants."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import PchipInterpolator

from sqpglide.interpolation import NodalControl, interpolate, pchip_slopes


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
