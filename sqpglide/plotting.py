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


def plot_sqp_history(history: list[dict], path, title: str = "SQP iterations") -> Path:
    """The iterations of one SQP run (``OptimizeResult.history``, possibly over several pieces):
    KKT residuals, step length and QP step norm, merit and penalty, QP time per iteration coloured
    by backend.  Vertical lines mark where the run moved between PCHIP pieces (``piece``) and the
    events written in ``kink_event``.  Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    k = list(range(len(history)))
    col = lambda key, default=float("nan"): [h.get(key, default) for h in history]
    fig, ax = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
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
    for a in ax.flat:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    for a in ax[1]:
        a.set_xlabel("iteration (over all pieces)")
    hess = sorted({h.get("hessian", "?") for h in history})
    fig.suptitle(f"{title} (Hessian: {', '.join(hess)}; red lines: a new PCHIP piece)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
