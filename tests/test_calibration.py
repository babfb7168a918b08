"""The airframe reconstruction: shipped members fit the published column; the fit recovers."""
import numpy as np
import pytest

import sqpglide as sg
from sqpglide.sugv.calibration import fit_airframe, relative_residuals


@pytest.mark.parametrize("name", ["reference", "thesis_polar_k0089", "thesis_polar_k0006"])
def test_shipped_members_fit_the_published_flight(name):
    r = relative_residuals(sg.get_airframe(name), dt=0.05)
    assert np.abs(r).max() < 1e-4


def test_members_differ_only_in_the_held_polar():
    ref, alt = sg.get_airframe("reference"), sg.get_airframe("thesis_polar_k0089")
    assert (ref.k, ref.CD0) == (0.165, 0.014)
    assert (alt.k, alt.CD0) == (0.089, 0.0)
    for held in ("mass", "Iy", "S", "cbar", "CL_Q"):
        assert getattr(ref, held) == getattr(alt, held)


def test_fit_recovers_perturbed_derivatives():
    ref = sg.get_airframe("reference")
    start = ref.with_(CM_alpha=ref.CM_alpha * 1.03, CM_Q=ref.CM_Q * 0.9)
    assert np.abs(relative_residuals(start, dt=0.1)).max() > 1e-2
    fit = fit_airframe(start, free=("CM_alpha", "CM_Q"), dt=0.1)
    assert fit.airframe.CM_alpha == pytest.approx(ref.CM_alpha, rel=1e-3)
    assert fit.airframe.CM_Q == pytest.approx(ref.CM_Q, rel=2e-2)
    assert np.abs(fit.residuals).max() < 1e-3
