"""Figures of the package's results, drawn on :class:`matplotlib.figure.Figure` (no pyplot state,
no backend chosen); matplotlib is imported only when a figure is drawn."""
from .history import plot_sqp_history
from .result import plot_result

__all__ = ["plot_sqp_history", "plot_result"]
