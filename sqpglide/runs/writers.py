"""Views of the run store: the thesis tables (CSV), ``reproduce.json``, figures, printed tables.

Everything here reads records (:class:`RunStore`); nothing runs a computation, so the views can
be regenerated at any time from what finished.
"""
from __future__ import annotations

import json
from pathlib import Path

from .tables import T44_ROWS, T45_ROWS, comparison_table, format_table, thesis_tables, write_csv

#: record fields kept out of ``reproduce.json`` (large per-iteration logs stay in the records)
BULKY = ("sqp_history",)
GPOPS_VS_CVP = ("collocation", "nonuniform_N20", "nonuniform_N20_chi400", "ground_arc")


def run_summaries(records: list[dict]) -> list[dict]:
    """The results of CVP/collocation/uncontrolled records with their ``finished_at``."""
    out = []
    for rec in records:
        if rec["name"] == "guidance" or rec["status"] != "done":
            continue
        res = {k: v for k, v in rec["results"].items() if k not in BULKY}
        res["finished_at"] = rec["finished_at"]
        res["code_version"] = rec["code_version"]
        out.append(res)
    return out


def diagnosis_notes(runs: list[dict], show: bool) -> str:
    """Below a printed table: the diagnosis of every run without a certificate (one line each)."""
    lines = [f"  {r['name']}: {r['diagnosis']}" for r in runs if show and r.get("diagnosis")]
    return ("\nnot certified:\n" + "\n".join(lines)) if lines else ""


def write_tables(records: list[dict], out: Path, meta: dict) -> tuple[list[Path], list[str]]:
    """Tables 4.4-4.7 and 5.3/5.4 (CSV), ``reproduce.json``; returns (paths, printable texts)."""
    thesis = thesis_tables()
    runs = run_summaries(records)
    written, texts = [], []
    airframe = meta.get("airframe", "")
    air = f", wind: {meta['wind']} (maximized: {meta['range_objective']})" if meta.get("wind") else ""
    if runs:
        for fname, key, rows, title in (
                ("table_4_4.csv", "table_4_4_constraint_maxima", T44_ROWS, "Table 4.4 (constraint maxima)"),
                ("table_4_5.csv", "table_4_5_stopping_values", T45_ROWS, "Table 4.5 (stopping values)")):
            write_csv(out / fname, *comparison_table(runs, thesis[key], rows))
            written.append(out / fname)
            texts.append(format_table(f"{title}, airframe '{airframe}'{air}", runs, thesis[key], rows)
                         + diagnosis_notes(runs, key == "table_4_5_stopping_values"))
        by_name = {r["name"]: r for r in runs}
        if "collocation" in by_name:
            # Tables 4.6/4.7: the thesis' GPOPS column against our collocation, its CVP column
            # (non-uniform N = 20) against ours, and our densely constrained CVP beside them
            cmp_runs = [by_name[n] for n in GPOPS_VS_CVP if n in by_name]
            for fname, key, rows, title in (
                    ("table_4_6.csv", "table_4_6_gpops_vs_cvp_constraints", T44_ROWS,
                     "Table 4.6 (GPOPS vs CVP: constraint maxima; thesis GPOPS beside our collocation)"),
                    ("table_4_7.csv", "table_4_7_gpops_vs_cvp_stopping", T45_ROWS,
                     "Table 4.7 (GPOPS vs CVP: stopping values)")):
                th = dict(thesis[key], columns=["collocation", "nonuniform_N20"])
                write_csv(out / fname, *comparison_table(cmp_runs, th, rows))
                written.append(out / fname)
                texts.append(format_table(title + air, cmp_runs, th, rows))
    guidance = next((r for r in records if r["name"] == "guidance" and r["status"] == "done"), None)
    if guidance is not None:
        from .guidance_tables import format_guidance, write_guidance
        written += write_guidance(guidance["results"], out)
        flown_in = f", wind: {meta['wind']}" if meta.get("wind") else ""
        texts.append(format_guidance(guidance["results"], flown_in))
    doc = dict(meta, runs=runs)
    if guidance is not None:
        doc["guidance"] = {"finished_at": guidance["finished_at"],
                           "reachable_band_km": guidance["results"]["bands"]}
    (out / "reproduce.json").write_text(json.dumps(doc, indent=2, default=float))
    written.append(out / "reproduce.json")
    return written, texts


def figure_tasks(records: list[dict]) -> list[tuple]:
    """The figures of the finished ``records`` as independent tasks for :func:`draw`: one
    SQP-history figure per CVP run, the trajectory figures (Figs. 4.26-4.43 like), the
    GPOPS-vs-CVP overlay, the ground approach and the guidance figures."""
    done = [r for r in records if r["status"] == "done"]
    flown = [r["name"] for r in done if r.get("arrays") and r["name"] != "guidance"]
    tasks = [("runs", tuple(n for n in flown if n not in ("collocation", "ground_arc")))]   # longest first
    if "collocation" in flown:
        tasks.append(("gpops_vs_cvp", tuple(n for n in GPOPS_VS_CVP if n in flown)))
    if "ground_arc" in flown:
        tasks.append(("ground", tuple(flown)))
    if any(r["name"] == "guidance" for r in done):
        tasks.append(("guidance", ()))
    return tasks + [("sqp_history", r["name"]) for r in done if r["results"].get("sqp_history")]


def draw(task: tuple, root, af, sc) -> list[Path]:
    """Draw one figure task of :func:`figure_tasks` from the run store under ``root`` into
    ``root``; returns the paths written."""
    from ..plots import plot_sqp_history
    from .figures import plot_ground_approach, plot_runs
    from .runners import trajectory_from
    from .store import RunStore
    store, out = RunStore(root), Path(root)
    kind, what = task
    if kind == "sqp_history":
        hist = store.get(what)["results"]["sqp_history"]
        path = out / f"fig_sqp_{what}.png"
        plot_sqp_history(hist, path, f"SQP on {what}")
        return [path]
    if kind == "guidance":
        from .guidance_tables import plot_guidance
        return plot_guidance(store.arrays("guidance"), out)
    trajs = {n: trajectory_from(store.arrays(n), af, sc) for n in what}
    if kind == "ground":
        return plot_ground_approach(trajs, out)
    return plot_runs(trajs, sc, out, prefix="fig_gpops_vs_cvp" if kind == "gpops_vs_cvp" else "fig")


def write_figures(store, records: list[dict], out: Path, af, sc, pool=None) -> list[Path]:
    """Every figure of :func:`figure_tasks`, from the stored records and arrays; with ``pool``
    (a ``concurrent.futures`` executor) drawn in parallel, the order of the paths unchanged."""
    tasks = figure_tasks(records)
    if pool is None:
        return [p for task in tasks for p in draw(task, out, af, sc)]
    futures = [pool.submit(draw, task, out, af, sc) for task in tasks]
    return [p for fut in futures for p in fut.result()]
