"""A stopping-manifold problem whose optimum rides the manifold before the stop.

States x = (range r, height h), control u in [-1, 1]:

    r' = 2 - h,   h' = u,   r(0) = 0,  h(0) = 1,   stop at the first h = 0,  t <= 3,

maximize r(t_s).  Flying low is fast, so the optimum dives at u = -1 to h = 0 at t = 1 and
then skims the manifold, h = 0, until t_s = t_max = 3: r = int_0^1 (1 + t) dt + 2 * 2 = 5.5.
Between collocation points the collocated height can dip below the manifold and the
re-simulated control can leave the NLP's trajectory, so the NLP's objective and the dense
re-simulation's must be compared (:func:`sqpglide.ocp.verify.compare_with_nlp`): the regression
problem for a false optimum that is reported as a success.
"""
from __future__ import annotations

import numpy as np

from ..ocp.problem import OCP

#: the optimum: r(t_s) and t_s
SKIM_RANGE = 5.5
SKIM_T_S = 3.0


def skim_ocp() -> OCP:
    """The skimming problem of the module docstring (objective -r(t_s), for minimization)."""
    return OCP(dynamics=lambda x, u, t: np.stack([2.0 - x[..., 1], u[..., 0]], axis=-1),
               x0=[0.0, 1.0], t_max=SKIM_T_S, u_lower=[-1.0], u_upper=[1.0],
               objective=lambda xf, tf: -xf[0], stop=lambda x: x[..., 1], state_names=("r", "h"),
               name="skim")
