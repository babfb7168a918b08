"""Legendre-Gauss collocation (Appendix A.2): nodes, weights, matrices.  The cvxpy-stated SCP is
:func:`sqpglide.collocation.cvxpy_scp.scp` (imported on its own: it loads cvxpy)."""
from .mesh import interval_errors, refine, solve_hp
from .transcription import LGTranscription
from .legendre_gauss import (barycentric_weights, lagrange_diff_matrix, lagrange_interp_matrix,
                             lg_collocation, lg_nodes_weights)

__all__ = [
    "solve_hp",
    "refine",
    "interval_errors",
    "LGTranscription",
    "lg_nodes_weights",
    "lg_collocation",
    "barycentric_weights",
    "lagrange_diff_matrix",
    "lagrange_interp_matrix",
]
