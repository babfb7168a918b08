"""Figures like Figs. 4.26-4.43: trajectory, range, alpha, Q, LF and elevator vs time.

Drawn on :class:`matplotlib.figure.Figure` objects (no pyplot state, no backend chosen), so the
module works the same in a headless run and inside Jupyter."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..sugv.model import params as P
from ..sugv.units import DEG



#: a whole-flight panel draws every point of the first seconds (the release transient) and one
#: point per DRAW_STEP_S after (a line at the figure's resolution; the arrays stay dense)
TRANSIENT_S = 30.0
DRAW_STEP_S = 0.5
#: a panel of a closed-loop flight (tens of thousands of points) draws each run of points as its
#: lowest and highest (:func:`envelope_points`), in this many runs
ENVELOPE_BINS = 1000


def envelope_points(y, bins: int = ENVELOPE_BINS) -> np.ndarray:
    """The indices of a dense series a panel draws: in each of ``bins`` equal runs of points the
    lowest and the highest, and the first and last point, in order.  At the figure's
    resolution the line looks the same (a chattering control fills the same band between its
    extremes), with 4 * bins points instead of tens of thousands."""
    y = np.asarray(y, dtype=float)
    n = y.size
    if n <= 4 * bins:
        return np.arange(n)
    edges = np.linspace(0, n, bins + 1).astype(int)
    idx = [0, n - 1]
    for a, b in zip(edges[:-1], edges[1:]):
        seg = y[a:b]
        idx += [a + int(np.argmin(seg)), a + int(np.argmax(seg))]
    return np.unique(idx)


def drawn_points(t):
    """The points of a dense flight a whole-flight panel draws (bool mask): all in the first
    TRANSIENT_S seconds, then about one per DRAW_STEP_S, and the last."""
    t = np.asarray(t, dtype=float)
    step = max(1, int(round(DRAW_STEP_S / max(float(np.median(np.diff(t))) if t.size > 1 else 1.0, 1e-12))))
    keep = t <= TRANSIENT_S
    keep[::step] = True
    keep[-1] = True
    return keep


def plot_runs(trajs: dict, scenario, out: Path, prefix: str = "fig") -> list[Path]:
    """One PNG per quantity with every run overlaid; bounds dashed.  Returns the paths (none,
    and nothing written, without runs)."""
    if not trajs:
        return []
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    panels = [
        ("trajectory", "R (km)", "h (km)", lambda tr: (tr.x[:, P.R] / 1e3, tr.x[:, P.H] / 1e3), None),
        ("range", "t (s)", "aleph = glide range (km)", lambda tr: (tr.t, tr.x[:, P.ALEPH] / 1e3), None),
        ("alpha", "t (s)", "alpha (deg)", lambda tr: (tr.t, tr.x[:, P.ALPHA] / DEG),
         [b / DEG for b in scenario.alpha_bounds]),
        ("Q", "t (s)", "Q (deg/s)", lambda tr: (tr.t, tr.x[:, P.QRATE] / DEG),
         [b / DEG for b in scenario.Q_bounds]),
        ("LF", "t (s)", "load factor", lambda tr: (tr.t, tr.LF), [scenario.LF_max]),
        ("elevator", "t (s)", "delta_e (deg)", lambda tr: (tr.t, tr.de / DEG),
         [b / DEG for b in scenario.de_bounds]),
    ]
    paths = []
    for key, xl, yl, get, bounds in panels:
        zoom = key not in ("trajectory", "range")
        fig = Figure(figsize=(12 if zoom else 7, 4))
        axes = fig.subplots(1, 2 if zoom else 1, squeeze=False,
                            gridspec_kw={"width_ratios": [1, 2]} if zoom else None)
        for ax, window in zip(axes[0], ((0.0, 30.0), None) if zoom else (None,)):
            for name, tr in trajs.items():
                x, y = get(tr)
                m = tr.t <= window[1] if window is not None else drawn_points(tr.t)
                ax.plot(x[m], y[m], label=name, lw=1.2)
            for b in bounds or []:
                ax.axhline(b, color="k", ls="--", lw=0.8)
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            ax.grid(alpha=0.3)
            if window is not None:
                ax.set_title("release transient (first 30 s)", fontsize=9)
        axes[0, -1].legend(fontsize=8)
        fig.tight_layout()
        path = out / f"{prefix}_{key}.png"
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths


#: the runs of the ground-approach figure, and the seconds before the latest end it shows
GROUND_RUNS = ("ground_arc", "collocation", "uniform_N20")
GROUND_WINDOW_S = 80.0


def plot_ground_approach(trajs: dict, out: Path) -> list[Path]:
    """``fig_ground_arc.png``: the altitude and the load factor of the ground-arc optimum, the
    first-crossing collocation and uniform N = 20 (whose flight ends where it touches the ground)
    over the last GROUND_WINDOW_S seconds.  Returns the path (none without the ground-arc run)."""
    if "ground_arc" not in trajs:
        return []
    runs = {n: trajs[n] for n in GROUND_RUNS if n in trajs}
    end = max(float(tr.t[-1]) for tr in runs.values())
    fig = Figure(figsize=(12, 4))
    ax_h, ax_lf = fig.subplots(1, 2)
    for name, tr in runs.items():
        keep = tr.t >= end - GROUND_WINDOW_S
        ax_h.plot(tr.t[keep], tr.x[keep, P.H], label=name)
        ax_lf.plot(tr.t[keep], tr.LF[keep], label=name)
    ax_h.axhline(0.0, color="k", lw=0.8)
    ax_h.set(xlabel="t (s)", ylabel="h (m)", title="altitude before the end")
    ax_lf.set(xlabel="t (s)", ylabel="load factor", title="load factor before the end")
    ax_h.legend()
    fig.tight_layout()
    path = Path(out) / "fig_ground_arc.png"
    fig.savefig(path, dpi=110)
    return [path]
