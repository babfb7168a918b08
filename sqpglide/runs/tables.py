"""Tables: thesis values beside ours, written as CSV/JSON and printed."""
from __future__ import annotations

import csv
import json
from importlib import resources
from pathlib import Path

#: (our run key, thesis table key, label, format)
T44_ROWS = [("alpha_max_deg", "alpha_max", "alpha_max (deg)", "{:.4f}"),
            ("Q_min_deg_s", "Q_min", "Q_min (deg/s)", "{:.4f}"),
            ("Q_max_deg_s", "Q_max", "Q_max (deg/s)", "{:.4f}"),
            ("LF_max", "LF_max", "LF_max", "{:.4f}"),
            ("de_max_deg", "de_max", "de_max (deg)", "{:.4f}")]
T45_ROWS = [("t_s", "t_s", "t_s (s)", "{:.3f}"),
            ("R_g_km", "R_g", "R_g (km)", "{:.3f}"),
            ("R_h_km", "R_h", "R_h (km)", "{:.3f}")]


def thesis_tables() -> dict:
    return json.loads((resources.files("sqpglide") / "data" / "thesis_tables.json").read_text())


def comparison_table(runs: list[dict], thesis: dict, rows) -> tuple[list[str], list[list]]:
    """Rows of (quantity, then for each run: thesis value, ours)."""
    cols = thesis["columns"]
    header = ["quantity"]
    for r in runs:
        header += [f"{r['name']}_thesis", f"{r['name']}_ours"]
    body = []
    for ours_key, th_key, label, _ in rows:
        line = [label]
        for r in runs:
            th = thesis[th_key][cols.index(r["name"])] if r["name"] in cols else None
            val = r.get(ours_key)
            line += [th, val]
        body.append(line)
    return header, body


def write_csv(path: Path, header, body):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for line in body:
            w.writerow(["" if v is None else v for v in line])


def format_table(title: str, runs: list[dict], thesis: dict, rows) -> str:
    """A readable table: one 'thesis' and one 'ours' line per quantity, a column per run."""
    cols = thesis["columns"]
    names = [r["name"] for r in runs]
    width = max(12, *(len(n) + 2 for n in names))
    out = [title, f"{'quantity':18s}{'':8s}" + "".join(f"{n:>{width}s}" for n in names)]
    for ours_key, th_key, label, fmt in rows:
        th_line = f"{label:18s}{'thesis':8s}"
        our_line = f"{'':18s}{'ours':8s}"
        for r in runs:
            th = thesis[th_key][cols.index(r["name"])] if r["name"] in cols else None
            v = r.get(ours_key)
            th_line += f"{(fmt.format(th) if th is not None else '-'):>{width}s}"
            our_line += f"{(fmt.format(v) if v is not None else '-'):>{width}s}"
        out += [th_line, our_line]
    return "\n".join(out)
