"""A picture of an SQP run: :func:`plot_sqp_history` draws ``OptimizeResult.history``.

Drawn on a :class:`matplotlib.figure.Figure` (no pyplot state, no backend chosen); matplotlib is
imported when a figure is drawn."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_sqp_history(history: list[dict], path: "str | Path | None" = None,
                     title: str = "SQP iterations") -> "Figure":
    """The iterations of one SQP run (``OptimizeResult.history``, possibly over several pieces).

    Parameters
    ----------
    history : list of dict
        The run's iteration records.
    path : str or Path, optional
        Where to save the figure (PNG); its folder is made.  Not saved without it.
    title : str
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        Four panels: KKT residuals, step length and QP step norm, merit and penalty, QP time per
        iteration coloured by backend.  Vertical lines mark where the run moved between PCHIP
        pieces (``piece``) and the events written in ``kink_event``.
    """
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullLocator
    k = list(range(len(history)))
    col = lambda key, default=float("nan"): [h.get(key, default) for h in history]
    fig = Figure(figsize=(12, 7))
    ax = fig.subplots(2, 2, sharex=True)
    for key, style in (("stationarity", "-"), ("feasibility", "--"), ("complementarity", ":")):
        ax[0, 0].semilogy(k, [max(v, 1e-17) for v in col(key)], style, label=key, lw=1.1)
    ax[0, 0].set_title("KKT residuals at x_k (scaled stationarity)", fontsize=10)
    ax[0, 1].semilogy(k, [max(v, 1e-17) for v in col("step")], ".", ms=3, label="step length alpha")
    ax[0, 1].semilogy(
        k, [max(v, 1e-17) for v in col("d_norm")], "-", lw=0.8, label="||d||_inf of the QP step"
    )
    ax[0, 1].set_title("line search", fontsize=10)
    f = col("merit")
    f0 = min(f)
    ax[1, 0].semilogy(k, [v - f0 + 1e-16 for v in f], "-", lw=1.1, label="merit - min merit")
    ax2 = ax[1, 0].twinx()
    ax2.semilogy(k, [max(v, 1e-17) for v in col("penalty")], "--", color="gray", lw=0.8, label="penalty mu")
    ax2.set_ylabel("penalty", fontsize=8)
    ax[1, 0].set_title("L1 merit and penalty", fontsize=10)
    backends = sorted({h.get("qp_backend", "?") for h in history})
    for b in backends:
        idx = [i for i in k if history[i].get("qp_backend") == b]
        ax[1, 1].semilogy(idx, [max(history[i]["qp_time"], 1e-6) for i in idx], ".", ms=4, label=b)
    ax[1, 1].set_title("QP time per iteration (s), by backend", fontsize=10)
    pieces = col("piece", None)
    for i in range(1, len(history)):
        if pieces[i] != pieces[i - 1]:
            for a in ax.flat:
                a.axvline(i, color="tab:red", lw=0.7, alpha=0.6)
    for i, h in enumerate(history):
        if h.get("kink_event"):
            ax[0, 0].annotate(h["kink_event"], (i, ax[0, 0].get_ylim()[1]), fontsize=6, rotation=90,
                              va="top", color="tab:red")
    for a in [*ax.flat, ax2]:
        a.yaxis.set_minor_locator(NullLocator())     # log axes over many decades: minor ticks cost
    for a in ax.flat:                                # most of the drawing, and say little here
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
    for a in ax[1]:
        a.set_xlabel("iteration (over all pieces)")
    hess = sorted({h.get("hessian", "?") for h in history})
    fig.suptitle(f"{title} (Hessian: {', '.join(hess)}; red lines: a new PCHIP piece)", fontsize=11)
    fig.subplots_adjust(left=0.06, right=0.94, bottom=0.08, top=0.91, hspace=0.22, wspace=0.22)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=100)
    return fig
