"""Air density, Eq. (3.33), with documented continuations outside 0-11 km."""
import numpy as np
from numba import njit

RHO_A = 1.222
RHO_B = -1.15e-4
RHO_C = 3.18e-9
#: altitude of the polynomial's minimum (m); the density is held constant above it
H_VERTEX = -RHO_B / (2.0 * RHO_C)


@njit(cache=True)
def density(h):
    """Air density (kg/m^3) at altitude ``h`` (m), Eq. (3.33).

    rho = 1.222 - 1.15e-4 h + 3.18e-9 h^2 is stated valid for 0-11 km.  Outside:

    * 11 km to ``H_VERTEX`` (18.08 km): the same polynomial (still positive and
      decreasing);
    * above ``H_VERTEX``: held at its minimum (continuous with zero slope);
    * below ground (h < 0): the tangent line at h = 0, rho = 1.222 - 1.15e-4 h.

    All three pieces join with a continuous first derivative, so trajectories
    can be integrated through h = 0 smoothly; this is what the stopping-event
    locator and the shooting intervals after impact rely on.  Works on scalars
    and arrays.
    """
    hc = np.minimum(np.maximum(h, 0.0), H_VERTEX)
    return RHO_A + RHO_B * hc + RHO_C * hc * hc + RHO_B * np.minimum(h, 0.0)
