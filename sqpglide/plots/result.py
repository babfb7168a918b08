"""A picture of an OCP solve: :func:`plot_result` draws a result's states, controls and path
constraints (any result of the contract :class:`sqpglide.ocp.result.Result`)."""
from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure


class Plottable(Protocol):
    """What :func:`plot_result` reads of a result (every :class:`sqpglide.Result` has it)."""
    transcription: object
    lowering: object
    t_f: float
    objective: float
    parameters: np.ndarray

    def state(self, t): ...

    def control(self, t): ...


def plot_result(result: Plottable, t: "np.ndarray | None" = None, fig: "Figure | None" = None) -> "Figure":
    """The states, the controls and the path constraints of ``result`` over ``t``.

    Parameters
    ----------
    result : Result
        A CVP or collocation result (``state(t)``, ``control(t)``, ``t_f``, ``transcription.ocp``).
    t : array_like, optional
        Times of the problem's time (default: 400 points on [0, t_f]).
    fig : matplotlib.figure.Figure, optional
        The figure to draw on (default: a new one).

    Returns
    -------
    matplotlib.figure.Figure
        One panel per state, per control and per path constraint (its bounds dashed), in the
        problem's units; a path constraint's ``report`` converts the value it shows.
    """
    from matplotlib.figure import Figure
    ocp = result.lowering.user if result.lowering is not None else result.transcription.ocp
    t = np.linspace(0.0, result.t_f, 400) if t is None else np.asarray(t, dtype=float)
    X, U = result.state(t), result.control(t)
    n_x, n_u = X.shape[1], U.shape[1]
    names = list(ocp.state_names)[:n_x] or [f"x[{i}]" for i in range(n_x)]
    panels = [(names[i], X[:, i], ()) for i in range(n_x)] + [(f"u[{j}]", U[:, j], ()) for j in range(n_u)]
    for pc in ocp.path:
        v = _path_values(result, pc, t)
        bounds = [pc.report(np.asarray(b)) for b in (pc.lower, pc.upper) if np.isfinite(b)]
        panels.append((f"{pc.name}" + (f" ({pc.unit})" if pc.unit else ""), pc.report(v), bounds))
    fig = Figure(figsize=(10, 2.0 * ((len(panels) + 1) // 2) + 1)) if fig is None else fig
    cols = 2 if len(panels) > 1 else 1
    axes = np.atleast_1d(fig.subplots((len(panels) + cols - 1) // cols, cols, sharex=True)).ravel()
    for ax, (label, values, bounds) in zip(axes, panels):
        ax.plot(t, values, lw=1.2)
        for b in bounds:
            ax.axhline(float(b), color="tab:red", ls="--", lw=0.8)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    for ax in axes[-cols:]:
        ax.set_xlabel("t")
    fig.suptitle(f"{ocp.name}: objective {result.objective:.6g}, t_f {result.t_f:.6g}", fontsize=10)
    fig.tight_layout()
    return fig


def _path_values(result, pc, t):
    """The path constraint along the result's state and control (with the static parameters
    last when the problem has them)."""
    p = result.parameters
    args = (result.state(t), result.control(t), t)
    if p.size:
        args += (np.broadcast_to(p, (t.size, p.size)),)
    return np.asarray(pc.fun(*args), dtype=float).reshape(t.size)
