"""The generic optimal control problem: its statement (:class:`OCP`), its lowering to a
transcription's terms (scaling, defaults), dense verification of a solution, and the control
interpolants (PCHIP, Eqs. 4.52-4.57)."""
from .problem import OCP, BoundaryConstraint, InteriorConstraint, PathConstraint, control_at_start
from .tangents import Derivatives

__all__ = ["OCP", "BoundaryConstraint", "InteriorConstraint", "PathConstraint", "Derivatives",
           "control_at_start"]
