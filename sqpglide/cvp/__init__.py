"""Control vector parameterization: grids (4.46-4.51), PCHIP controls (4.52-4.57),
multiple shooting with the stopping constraint (4.29-4.34)."""
from .grids import THESIS_CHI, exponential_grid, make_grid, uniform_grid
from .transcription import CVPTranscription

__all__ = ["uniform_grid", "exponential_grid", "make_grid", "THESIS_CHI", "CVPTranscription"]
