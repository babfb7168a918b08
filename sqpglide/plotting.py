"""Figures like Figs. 4.26-4.43: trajectory, range, alpha, Q, LF and elevator vs time."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .model import params as P  # noqa: E402

DEG = math.pi / 180.0


def plot_runs(trajs: dict, scenario, out: Path, prefix: str = "fig") -> list[Path]:
    """One PNG per quantity with every run overlaid; bounds dashed.  Returns the paths."""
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
        fig, axes = plt.subplots(1, 2 if zoom else 1, figsize=(12 if zoom else 7, 4), squeeze=False,
                                 gridspec_kw={"width_ratios": [1, 2]} if zoom else None)
        for ax, window in zip(axes[0], ((0.0, 30.0), None) if zoom else (None,)):
            for name, tr in trajs.items():
                x, y = get(tr)
                if window is not None:
                    m = tr.t <= window[1]
                    x, y = x[m], y[m]
                ax.plot(x, y, label=name, lw=1.2)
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
        plt.close(fig)
        paths.append(path)
    return paths
