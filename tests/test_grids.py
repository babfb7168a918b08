"""CVP grids (4.46)-(4.51): monotone, exact endpoints, the effect of chi, N and t_m (Figs. 4.21-4.23)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sqpglide.cvp import THESIS_CHI, exponential_grid, make_grid, uniform_grid


def test_uniform_grid():
    t = uniform_grid(0.0, 850.0, 10)
    assert t[0] == 0.0 and t[-1] == 850.0
    assert np.allclose(np.diff(t), 850.0 / 9)


@settings(max_examples=100, deadline=None)
@given(st.integers(3, 40), st.floats(1.5, 1e4), st.floats(1.0, 5000.0))
def test_exponential_grid_properties(N, chi, tm):
    t = exponential_grid(0.0, tm, N, chi)
    assert t.size == N and t[0] == 0.0 and t[-1] == tm
    d = np.diff(t)
    assert np.all(d > 0)
    assert np.all(np.diff(d) > -1e-9 * tm)          # spacing grows along the horizon
    # Fig. 4.21: a larger chi shrinks the first interval
    assert exponential_grid(0.0, tm, N, chi * 2)[1] < t[1]
    # Fig. 4.22: more nodes shrink the first interval
    assert exponential_grid(0.0, tm, N + 1, chi)[1] < t[1]
    # Fig. 4.23: a longer horizon stretches every interval in proportion
    assert np.allclose(exponential_grid(0.0, 2 * tm, N, chi), 2 * t)


def test_exponential_grid_formula_and_thesis_chi():
    N, chi = 10, THESIS_CHI[10]
    ups = np.log10(chi) / (N - 1)
    texp = 10 ** (ups * np.arange(N)) - 1
    assert np.allclose(make_grid("exponential", 0, 850, N), 850 * texp / texp[-1])
    assert THESIS_CHI == {10: 108.0, 15: 56.0, 20: 53.1}
    t = exponential_grid(5.0, 10.0, 4, 10.0)
    assert t[0] == 5.0 and t[-1] == 10.0


@pytest.mark.parametrize("call, msg", [
    (lambda: uniform_grid(0, 10, 1), "N"),
    (lambda: uniform_grid(10, 0, 5), "t_m"),
    (lambda: exponential_grid(0, 10, 5, 1.0), "chi"),
    (lambda: make_grid("exponential", 0, 10, 12), "chi"),
    (lambda: make_grid("log", 0, 10, 12), "unknown kind"),
])
def test_grid_errors(call, msg):
    with pytest.raises(ValueError, match=msg):
        call()
