"""Central differences of a function of a transcription's variables in a few columns: the
interior-time cost's gradient (``OCP.interior_cost``) and the interior-time constraints'
Jacobian (``OCP.interior``) in both transcriptions, where they read only the states at the
interior times and need no integration."""
from __future__ import annotations

import numpy as np


def central_differences(fun, z, cols, steps) -> np.ndarray:
    """(fun(z + s e_j) - fun(z - s e_j)) / (2 s) for each column j of ``cols`` (flat) with its
    step s of ``steps``: (len(cols),) for a scalar ``fun``, (m, len(cols)) for one of m values."""
    z = np.asarray(z, dtype=float)
    out = []
    for j, s in zip(cols, steps):
        zp, zm = z.copy(), z.copy()
        zp[j] += s
        zm[j] -= s
        out.append((np.asarray(fun(zp), dtype=float) - np.asarray(fun(zm), dtype=float)) / (2.0 * s))
    if not out:
        return np.zeros(0)
    return np.stack(out, axis=-1)
