"""Legendre-Gauss collocation (Appendix A.2): nodes, weights, matrices."""
from .mesh import interval_errors, refine, solve_hp
from .scp import scp
from .transcription import LGTranscription
from .legendre_gauss import (barycentric_weights, lagrange_diff_matrix, lagrange_interp_matrix,
                             lg_collocation, lg_nodes_weights)

__all__ = [
    "solve_hp",
    "refine",
    "interval_errors",
    "scp",
    "LGTranscription",
    "lg_nodes_weights",
    "lg_collocation",
    "barycentric_weights",
    "lagrange_diff_matrix",
    "lagrange_interp_matrix",
]
