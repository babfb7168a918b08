"""The reproduction report: ``OUT/index.html``, one self-contained page regenerated from the run
store like every other view (so ``--resume`` refreshes it).

It shows every table beside the thesis' values (Tables 4.4-4.7, 5.3, 5.4), each run's
certificate, iterations, dense-check verdict and SQP-history figure, the trajectory figures, the
airframe used, the code version and the date.  Figures are linked relative to the page (they lie
beside it); a figure that was not written (``--no-figures``) is left out.
"""
from __future__ import annotations

import html
from pathlib import Path

from .store import now_utc
from .tables import T44_ROWS, T45_ROWS, comparison_table, thesis_tables
from .writers import GPOPS_VS_CVP

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.45; }
table { border-collapse: collapse; margin: 0.8em 0 1.6em; font-size: 0.85em; display: block;
        overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.55em; text-align: right; }
th { background: #f2f4f7; } td.label, th.label { text-align: left; }
tr.thesis td { color: #666; } .bad { color: #b00020; font-weight: 600; } .good { color: #116611; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.4em 0 1.2em; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""

TABLES = (("Table 4.4: constraint maxima", "table_4_4_constraint_maxima", T44_ROWS),
          ("Table 4.5: stopping values", "table_4_5_stopping_values", T45_ROWS))
GPOPS_TABLES = (("Table 4.6: GPOPS vs CVP, constraint maxima", "table_4_6_gpops_vs_cvp_constraints",
                 T44_ROWS),
                ("Table 4.7: GPOPS vs CVP, stopping values", "table_4_7_gpops_vs_cvp_stopping", T45_ROWS))
TRAJECTORY_FIGURES = ("trajectory", "range", "alpha", "Q", "LF", "elevator")


def _esc(v) -> str:
    return html.escape("" if v is None else str(v))


def _cell(v, fmt: str = "{}") -> str:
    if v is None or v == "":
        return "<td>-</td>"
    try:
        return f"<td>{_esc(fmt.format(v))}</td>"
    except (ValueError, TypeError):
        return f"<td>{_esc(v)}</td>"


def comparison_html(title: str, runs: list[dict], thesis: dict, rows) -> str:
    """A table with a 'thesis' and an 'ours' line per quantity, a column per run."""
    header, body = comparison_table(runs, thesis, rows)
    names = [r["name"] for r in runs]
    out = [f"<h3>{_esc(title)}</h3><table><tr><th class='label'>quantity</th><th class='label'></th>"
           + "".join(f"<th>{_esc(n)}</th>" for n in names) + "</tr>"]
    for (_, _, label, fmt), line in zip(rows, body):
        th, ours = line[1::2], line[2::2]
        out.append(f"<tr class='thesis'><td class='label'>{_esc(label)}</td><td class='label'>thesis</td>"
                   + "".join(_cell(v, fmt) for v in th) + "</tr>")
        out.append("<tr><td class='label'></td><td class='label'>ours</td>"
                   + "".join(_cell(v, fmt) for v in ours) + "</tr>")
    return "\n".join(out) + "</table>"


def _verdict(r: dict) -> str:
    if r.get("name") == "max_de":
        return "uncontrolled flight (no optimization)"
    dense = ("<span class='good'>feasible</span>" if r.get("feasible_dense")
             else "<span class='bad'>infeasible</span>")
    return f"{dense} on the dense re-simulation"


def runs_html(runs: list[dict], figures: set) -> str:
    """Per run: certificate, iterations, the dense check, the solver's message, its SQP history."""
    out = ["<h2>The runs</h2><table><tr><th class='label'>run</th><th>certificate</th><th>converged</th>"
           "<th>iterations</th><th>R_g (km)</th><th>t_s (s)</th><th class='label'>dense check</th>"
           "<th class='label'>message</th></tr>"]
    for r in runs:
        cert = r.get("certificate")
        shown = "-" if r["name"] == "max_de" else (cert or "none")
        kind = "good" if cert else "" if r["name"] == "max_de" else "bad"
        out.append(f"<tr><td class='label'>{_esc(r['name'])}</td><td class='{kind}'>{_esc(shown)}</td>"
                   f"{_cell(r.get('converged'))}{_cell(r.get('iterations'))}"
                   f"{_cell(r.get('R_g_km'), '{:.3f}')}"
                   f"{_cell(r.get('t_s'), '{:.2f}')}<td class='label'>{_verdict(r)}</td>"
                   f"<td class='label'>{_esc(r.get('message', ''))}</td></tr>")
    out.append("</table>")
    for r in runs:
        name = f"fig_sqp_{r['name']}.png"
        if name in figures:
            out.append(f"<h3>SQP iterations: {_esc(r['name'])}</h3><img src='{name}' alt='SQP history of "
                       f"{_esc(r['name'])}'>")
    return "\n".join(out)


def table_html(title: str, table) -> str:
    """A stored (header, body) table; columns ending in ``_thesis`` are shown in grey."""
    header, body = table
    thesis = [h.endswith("_thesis") for h in header]
    out = [f"<h3>{_esc(title)}</h3><table><tr>" + "".join(
        f"<th class='{'label' if i == 0 else ''}'>{_esc(h)}</th>" for i, h in enumerate(header)) + "</tr>"]
    for line in body:
        cells = [f"<td class='label'>{_esc(line[0])}</td>"]
        cells += [f"<td style='color:#666'>{_esc(_fmt(v))}</td>" if th else f"<td>{_esc(_fmt(v))}</td>"
                  for v, th in zip(line[1:], thesis[1:])]
        out.append("<tr>" + "".join(cells) + "</tr>")
    return "\n".join(out) + "</table>"


def _fmt(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else ("-" if v is None else str(v))


def guidance_html(guidance: dict | None) -> str:
    """Tables 5.3/5.4 (thesis beside ours) and the reachable bands."""
    if guidance is None:
        return ""
    out = ["<h2>Range guidance</h2>",
           table_html("Table 5.3: terminal error (m)", guidance["table_5_3"]),
           table_html("Table 5.4: ISV (deg^2 s) and RMSE (deg)", guidance["table_5_4"])]
    bands = guidance.get("bands", {})
    out.append("<p>Reachable intended ranges (terminal error at most 100 m): "
               + "; ".join(f"{_esc(k)} {_esc(v.get('band_km'))} km" for k, v in bands.items()) + ".</p>")
    return "\n".join(out)


def figures_html(figures: set) -> str:
    out = []
    for prefix, title in (("fig", "Trajectories of the runs"), ("fig_gpops_vs_cvp", "GPOPS stand-in vs CVP")):
        imgs = [f"{prefix}_{k}.png" for k in TRAJECTORY_FIGURES if f"{prefix}_{k}.png" in figures]
        if imgs:
            out.append(f"<h2>{title}</h2>" + "".join(f"<img src='{i}' alt='{i}'>" for i in imgs))
    guid = sorted(f for f in figures if f.startswith("fig_guidance_"))
    if guid:
        out.append("<h2>Guidance flights</h2>" + "".join(f"<img src='{i}' alt='{i}'>" for i in guid))
    return "\n".join(out)


def write_report(records: list[dict], out: Path, meta: dict, runs: list[dict]) -> Path:
    """``out/index.html`` from the records (``runs``: their summaries, as in ``reproduce.json``)."""
    out = Path(out)
    thesis = thesis_tables()
    figures = {p.name for p in out.glob("fig_*.png")}
    versions = sorted({str(r.get("code_version")) for r in records})
    parts = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><link rel='icon' href='data:,'>"
             f"<title>sqpglide reproduction</title><style>{STYLE}</style></head><body>",
             "<h1>sqpglide: the thesis' tables reproduced</h1>",
             f"<p>Airframe <code>{_esc(meta.get('airframe'))}</code> (reconstructed: the thesis does not "
             f"publish its airframe), scenario <code>{_esc(meta.get('scenario'))}</code>; code version "
             f"{_esc(', '.join(versions))}; written {now_utc()} from the run store "
             f"<code>{_esc(meta.get('store'))}</code>.</p>"]
    if runs:
        parts += [comparison_html(title, runs, thesis[key], rows) for title, key, rows in TABLES]
        by_name = {r["name"]: r for r in runs}
        if "collocation" in by_name:
            cmp_runs = [by_name[n] for n in GPOPS_VS_CVP if n in by_name]
            columns = ["collocation", "nonuniform_N20"]
            parts += [comparison_html(title, cmp_runs, dict(thesis[key], columns=columns), rows)
                      for title, key, rows in GPOPS_TABLES]
        parts.append(runs_html(runs, figures))
    guidance = next((r for r in records if r["name"] == "guidance" and r["status"] == "done"), None)
    parts.append(guidance_html(guidance["results"] if guidance else None))
    parts.append(figures_html(figures))
    params = meta.get("airframe_parameters") or {}
    if params:
        rows = "".join(f"<tr><td class='label'>{_esc(k)}</td>{_cell(v, '{:.8g}')}</tr>"
                       for k, v in params.items())
        parts.append(f"<h2>The airframe</h2><table>{rows}</table>")
    parts.append("</body></html>")
    path = out / "index.html"
    tmp = out / ".index.html.tmp"
    tmp.write_text("\n".join(parts))
    tmp.replace(path)
    return path
