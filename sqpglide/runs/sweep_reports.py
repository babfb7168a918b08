"""What a sweep's table says, as a figure and a table beside ``sweep.csv``.

A spec names its figure (``[sweep] figure``):

* ``family_map``: over the (k, CD0) family, the CVP optimum (R_h, t_s) and the upper end of the
  PID-SMC reachable band, the thesis' values marked on the colour bars (``fig_family_map.png``);
* ``multistart``: the distinct certified optima of each CVP run over the starts
  (``optima.csv``, ``optima.json``, ``fig_multistart.png``: range against the start, and how many
  starts reached each optimum);
* ``solver_matrix``: a heat table of the iterations of one CVP run over QP backend x Hessian,
  each cell with its optimum and certificate (``fig_solver_matrix.png``);
* ``wind_range``: over constant winds (the grid's ``wind``, m/s), each run's ground range R_h and
  air-path length R_g, the certified optima marked (``fig_wind_range.png``);
* ``guidance_wind``: the guidance run's terminal errors and control effort (ISV) over the tasks'
  air masses, grouped as still air, turbulence (``dryden:...``) and gusts (``gust:...``):
  ``guidance_wind.csv``/``.json`` (median, 90th percentile and largest error per controller and
  case) and ``fig_guidance_wind.png`` (their distributions, still air marked).

The figures are drawn on :class:`matplotlib.figure.Figure` objects (no pyplot state).
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .tables import thesis_tables

#: two certified optima of a run are the same when their ranges R_g differ by less than this (km)
SAME_OPTIMUM_KM = 1e-3


def _number(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def cvp_runs(rows: list[dict], runs) -> list[str]:
    """The spec's CVP runs (those with an ``R_g_km`` column)."""
    return [r for r in runs if r not in ("max_de", "guidance", "collocation", "ground_arc")
            and any(f"{r}_R_g_km" in row for row in rows)]


def distinct_optima(rows: list[dict], run: str, tol_km: float = SAME_OPTIMUM_KM) -> list[dict]:
    """The distinct certified optima of ``run`` over the tasks (ranges within ``tol_km`` are one
    optimum), best first: range, t_s, certificates, how many starts reached it, which, and their
    iterations."""
    found = sorted((row for row in rows if row.get(f"{run}_certificate") not in (None, "", "None")
                    and math.isfinite(_number(row.get(f"{run}_R_g_km")))),
                   key=lambda row: -_number(row[f"{run}_R_g_km"]))
    groups: list[list[dict]] = []
    for row in found:
        if groups and abs(_number(groups[-1][0][f"{run}_R_g_km"]) - _number(row[f"{run}_R_g_km"])) < tol_km:
            groups[-1].append(row)
        else:
            groups.append([row])
    out = []
    for g in groups:
        its = [int(_number(r[f"{run}_iterations"])) for r in g]
        out.append({"run": run, "R_g_km": float(np.mean([_number(r[f"{run}_R_g_km"]) for r in g])),
                    "R_h_km": float(np.mean([_number(r[f"{run}_R_h_km"]) for r in g])),
                    "t_s": float(np.mean([_number(r[f"{run}_t_s"]) for r in g])),
                    "certificates": sorted({str(r[f"{run}_certificate"]) for r in g}),
                    "starts": len(g), "start_ids": [start_label(r) for r in g],
                    "iterations_min": min(its), "iterations_median": float(np.median(its)),
                    "iterations_max": max(its)})
    return out


def start_label(row: dict) -> str:
    """How a task started: ``seed N``, or its named start."""
    if row.get("seed") not in (None, ""):
        return f"seed {int(_number(row['seed']))}"
    return str(row.get("start") or "default")


def write_multistart(rows: list[dict], runs, out: Path) -> list[Path]:
    """``optima.csv``/``optima.json`` (the distinct optima of each CVP run, and per run how many
    starts ended without a certificate) and ``fig_multistart.png``."""
    runs = cvp_runs(rows, runs)
    optima = [o for run in runs for o in distinct_optima(rows, run)]
    summary = {run: {"starts": sum(1 for r in rows if f"{run}_R_g_km" in r),
                     "certified": sum(o["starts"] for o in optima if o["run"] == run),
                     "distinct_optima": sum(1 for o in optima if o["run"] == run)} for run in runs}
    (out / "optima.json").write_text(json.dumps({"same_optimum_km": SAME_OPTIMUM_KM, "runs": summary,
                                                 "optima": optima}, indent=2))
    keys = ["run", "R_g_km", "R_h_km", "t_s", "certificates", "starts", "iterations_min", "iterations_median",
            "iterations_max"]
    with open(out / "optima.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows({**o, "certificates": "+".join(o["certificates"])} for o in optima)
    figure = plot_multistart(rows, runs, optima, out / "fig_multistart.png")
    return [out / "optima.csv", out / "optima.json", figure]


def plot_multistart(rows, runs, optima, path: Path) -> Path:
    from matplotlib.figure import Figure
    fig = Figure(figsize=(13, 4.6))
    ax = fig.subplots(1, 2)
    for run in runs:
        pts = [(i, _number(r.get(f"{run}_R_g_km")), r.get(f"{run}_certificate") not in (None, "", "None"))
               for i, r in enumerate(rows) if f"{run}_R_g_km" in r]
        i, R, cert = (np.array(v) for v in zip(*pts)) if pts else (np.zeros(0),) * 3
        line = ax[0].plot(i[cert.astype(bool)], R[cert.astype(bool)], "o", ms=4, label=f"{run} (certified)")
        ax[0].plot(i[~cert.astype(bool)], R[~cert.astype(bool)], "x", ms=5, color=line[0].get_color(),
                   label=f"{run} (no certificate)")
        mine = [o for o in optima if o["run"] == run]
        ax[1].barh([f"{run}\n{o['R_g_km']:.3f} km" for o in mine], [o["starts"] for o in mine])
    ax[0].set_xlabel("start (task)")
    ax[0].set_ylabel("R_g (km) of the end point")
    ax[0].set_title("where each start ended", fontsize=10)
    ax[1].set_xlabel("starts that reached it")
    ax[1].set_title(f"distinct certified optima (R_g within {SAME_OPTIMUM_KM * 1e3:g} m are one)",
                    fontsize=10)
    ax[1].tick_params(axis="y", labelsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def plot_solver_matrix(rows: list[dict], runs, path: Path) -> Path:
    """A heat table of one CVP run's iterations over (QP backend, Hessian)."""
    from matplotlib.figure import Figure
    run = cvp_runs(rows, runs)[0]
    qps = sorted({str(r.get("qp_solver")) for r in rows})
    hess = sorted({str(r.get("hessian")) for r in rows})
    its = np.full((len(qps), len(hess)), np.nan)
    text = [["no result"] * len(hess) for _ in qps]
    for r in rows:
        i, j = qps.index(str(r.get("qp_solver"))), hess.index(str(r.get("hessian")))
        if f"{run}_iterations" in r:
            its[i, j] = _number(r[f"{run}_iterations"])
            cert = r.get(f"{run}_certificate") or "none"
            text[i][j] = f"{int(its[i, j])} it\n{_number(r.get(f'{run}_R_g_km')):.3f} km\n{cert}"
    fig = Figure(figsize=(1.9 * len(hess) + 2.5, 0.9 * len(qps) + 1.6))
    ax = fig.subplots()
    im = ax.imshow(np.log10(its), cmap="viridis_r", aspect="auto")
    fig.colorbar(im, ax=ax, label="log10 iterations")
    for i in range(len(qps)):
        for j in range(len(hess)):
            ax.text(j, i, text[i][j], ha="center", va="center", fontsize=7,
                    color="w" if np.isfinite(its[i, j]) else "k")
    ax.set_xticks(range(len(hess)), hess, rotation=20, fontsize=8)
    ax.set_yticks(range(len(qps)), qps, fontsize=8)
    ax.set_xlabel("Hessian")
    ax.set_ylabel("QP backend")
    ax.set_title(f"{run}: SQP iterations, optimum R_g and certificate per (QP backend, Hessian)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def plot_family_map(rows: list[dict], runs, path: Path) -> Path:
    """The CVP optimum and the PID-SMC reachable band over (k, CD0); the thesis on the colour bars."""
    from matplotlib.figure import Figure
    run = cvp_runs(rows, runs)[0]
    t45 = thesis_tables()["table_4_5_stopping_values"]
    col = t45["columns"].index(run) if run in t45["columns"] else None
    done = [r for r in rows if math.isfinite(_number(r.get(f"{run}_R_h_km")))]
    fig = Figure(figsize=(16, 4.6))
    ax = fig.subplots(1, 3)
    k, c = np.array([_number(r["k"]) for r in done]), np.array([_number(r["CD0"]) for r in done])
    for a, key, label in ((ax[0], "R_h_km", "R_h of the CVP optimum (km)"),
                          (ax[1], "t_s", "t_s of the CVP optimum (s)")):
        ref = None if col is None else t45[key.replace("_km", "")][col]
        v = np.array([_number(r[f"{run}_{key}"]) for r in done])
        sc = a.scatter(k, c, c=v, s=160, cmap="viridis")
        cb = fig.colorbar(sc, ax=a, label=label)
        if ref is not None:
            cb.ax.axhline(ref, color="r", lw=2)
        uncert = [r for r in done if r.get(f"{run}_certificate") in (None, "", "None")]
        a.scatter([_number(r["k"]) for r in uncert], [_number(r["CD0"]) for r in uncert], s=260,
                  facecolors="none", edgecolors="r", label="optimum not certified")
        for r, val in zip(done, v):
            a.annotate(f"{val:.1f}", (_number(r["k"]), _number(r["CD0"])), textcoords="offset points",
                       xytext=(0, 9), ha="center", fontsize=7)
        a.set_title(f"{run}: {label}" + ("" if ref is None else f"; thesis {ref}"), fontsize=9)
    hi = np.array([_number(r.get("PID_SMC_band_hi_km")) for r in done])
    sc = ax[2].scatter(k, c, c=hi, s=160, cmap="plasma")
    cb = fig.colorbar(sc, ax=ax[2], label="upper end of the PID-SMC reachable band (km)")
    cb.ax.axhline(125.0, color="r", lw=2)
    ax[2].set_title("guidance reachability (PID-SMC); the thesis flies 120 and 125 km", fontsize=9)
    for r in rows:
        if r not in done:
            for a in ax:
                a.plot(_number(r["k"]), _number(r["CD0"]), "rx", ms=9)
    for a in ax:
        a.set_xlabel("k (induced-drag factor)")
        a.set_ylabel("CD0")
        a.grid(alpha=0.3)
    fig.suptitle("the airframe family (each member refitted to the thesis' uncontrolled flight; x: no "
                 "result; red line on a colour bar: the thesis' value)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def plot_wind_range(rows: list[dict], runs, path: Path) -> Path:
    """R_h and R_g of each run against the constant wind of each task (positive: a tailwind)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(7.5, 4.5))
    ax = fig.subplots()
    for run in runs:
        pts = sorted((_number(r.get("wind")), _number(r.get(f"{run}_R_h_km")),
                      _number(r.get(f"{run}_R_g_km")), r.get(f"{run}_certificate") not in (None, "", "None"))
                     for r in rows if f"{run}_R_h_km" in r and math.isfinite(_number(r.get("wind"))))
        if not pts:
            continue
        W, Rh, Rg, cert = (np.array(v) for v in zip(*pts))
        line = ax.plot(W, Rh, "-", label=f"{run}: R_h")
        ax.plot(W, Rg, "--", color=line[0].get_color(), label=f"{run}: R_g (air path)")
        ax.plot(W[cert.astype(bool)], Rh[cert.astype(bool)], "o", color=line[0].get_color(), ms=4)
    ax.set_xlabel("constant horizontal wind W (m/s, positive: tailwind)")
    ax.set_ylabel("range (km)")
    ax.set_title("range maximized in a moving air mass (dots: certified)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


#: the controllers and cases of the guidance run's rows (:mod:`sqpglide.runs.guidance_tables`)
GUIDANCE_LINES = [(c, k) for c in ("ia-smc", "pid-smc") for k in ("case_A_120km", "case_B_125km")]


def air_mass_group(wind) -> str:
    """The group of a task's ``wind`` setting: still air, turbulence, gusts or other."""
    w = str(wind if wind is not None else "0").strip()
    if _number(w) == 0.0:
        return "still air"
    return {"dryden": "turbulence", "gust": "gusts"}.get(w.split(":")[0], "other")


def guidance_wind_table(rows: list[dict]) -> list[dict]:
    """Per group, controller and case: the tasks, the median, 90th percentile and largest
    terminal error (m) and the median ISV (deg^2 s)."""
    out = []
    for group in ("still air", "turbulence", "gusts", "other"):
        mine = [r for r in rows if air_mass_group(r.get("wind")) == group and r.get("status") == "done"]
        for c, k in GUIDANCE_LINES:
            err = np.array([_number(r.get(f"{c}_{k}_error_m")) for r in mine])
            isv = np.array([_number(r.get(f"{c}_{k}_ISV")) for r in mine])
            err, isv = err[np.isfinite(err)], isv[np.isfinite(isv)]
            if err.size:
                out.append({"air_mass": group, "controller": c, "case": k, "tasks": int(err.size),
                            "median_error_m": float(np.median(err)),
                            "p90_error_m": float(np.percentile(err, 90)),
                            "max_error_m": float(err.max()),
                            "median_ISV": float(np.median(isv)) if isv.size else math.nan})
    return out


def write_guidance_wind(rows: list[dict], out: Path) -> list[Path]:
    table = guidance_wind_table(rows)
    keys = list(table[0]) if table else ["air_mass"]
    with open(out / "guidance_wind.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(table)
    (out / "guidance_wind.json").write_text(json.dumps(table, indent=1))
    from matplotlib.figure import Figure
    fig = Figure(figsize=(12, 4.5))
    ax = fig.subplots(1, 2)
    labels = [f"{c}\n{k[:6]}" for c, k in GUIDANCE_LINES]
    for a, (col, unit) in zip(ax, (("error_m", "terminal error (m)"), ("ISV", "ISV (deg^2 s)"))):
        for g, (group, marker) in enumerate((("turbulence", "o"), ("gusts", "s"))):
            data = [[_number(r.get(f"{c}_{k}_{col}")) for r in rows if air_mass_group(r.get("wind")) == group]
                    for c, k in GUIDANCE_LINES]
            for i, d in enumerate(data):
                d = [v for v in d if math.isfinite(v)]
                a.plot(np.full(len(d), i + 0.15 * (2 * g - 1)), d, marker, alpha=0.5, ms=4, color=f"C{g}",
                       label=group if i == 0 else None)
        still = [r for r in rows if air_mass_group(r.get("wind")) == "still air"]
        if still:
            nominal = [_number(still[0].get(f"{c}_{k}_{col}")) for c, k in GUIDANCE_LINES]
            a.plot(range(len(GUIDANCE_LINES)), nominal, "k_", ms=20, mew=2, label="still air")
        a.set_xticks(range(len(GUIDANCE_LINES)), labels, fontsize=8)
        a.set_ylabel(unit)
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    if any(v > 0 for line in ax[0].get_lines() for v in np.asarray(line.get_ydata(), dtype=float)):
        ax[0].set_yscale("log")
    fig.suptitle("range guidance in a moving air mass: every task's flight", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "fig_guidance_wind.png", dpi=110)
    return [out / "guidance_wind.csv", out / "guidance_wind.json", out / "fig_guidance_wind.png"]


def write_report(figure: str | None, rows: list[dict], runs, out: Path) -> list[Path]:
    """The spec's figure (and table) from the sweep's rows; nothing without one or without rows
    to draw."""
    if figure is None or not rows:
        return []
    if figure == "wind_range":
        return [plot_wind_range(rows, runs, out / "fig_wind_range.png")]
    if figure == "guidance_wind":
        return write_guidance_wind(rows, out)
    if not cvp_runs(rows, runs):
        return []
    if figure == "multistart":
        return write_multistart(rows, runs, out)
    if figure == "solver_matrix":
        return [plot_solver_matrix(rows, runs, out / "fig_solver_matrix.png")]
    return [plot_family_map(rows, runs, out / "fig_family_map.png")]
