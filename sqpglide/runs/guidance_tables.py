"""Tables 5.3-5.4 and Figs. 5.9-5.24 like figures for ``sqpglide reproduce``."""
from __future__ import annotations

import json
from pathlib import Path

from .tables import thesis_tables, write_csv
from ..guidance.closed_loop import simulate_guidance
from ..guidance.reachable import reachable_band
from ..sugv.units import DEG

CASES = {"case_A_120km": 120e3, "case_B_125km": 125e3}
CONTROLLERS = {"IA_SMC": "ia-smc", "PID_SMC": "pid-smc"}


def guidance_tables(airframe, scenario) -> tuple[dict, dict]:
    """Fly cases A and B with both controllers, scan the reachable bands: (data, flights).

    ``data`` holds the rows, bands and Tables 5.3/5.4 (thesis beside ours); ``flights`` the
    :class:`GuidanceResult` of every (case, controller)."""
    results, rows = {}, []
    for case, R in CASES.items():
        for label, ctrl in CONTROLLERS.items():
            r = simulate_guidance(R, ctrl, airframe, scenario)
            results[(case, label)] = r
            rows.append({"case": case, "controller": label, **r.summary()})
    bands = {label: reachable_band(ctrl, airframe, scenario) for label, ctrl in CONTROLLERS.items()}
    th = thesis_tables()
    t53, t54 = th["table_5_3_terminal_error_m"], th["table_5_4_quantitative"]
    h53 = ["controller"] + [f"{c}_{s}" for c in t53["columns"] for s in ("thesis", "ours")]
    b53 = [
        [label]
        + [
            v
            for i, c in enumerate(t53["columns"])
            for v in (t53[label][i], results[(c, label)].terminal_error_m)
        ]
        for label in CONTROLLERS
    ]
    h54 = ["controller"] + [f"{c}_{s}" for c in t54["columns"] for s in ("thesis", "ours")]
    b54 = []
    for label in CONTROLLERS:
        line = [label]
        for i, col in enumerate(t54["columns"]):
            case = "case_A_120km" if col.startswith("case_A") else "case_B_125km"
            r = results[(case, label)]
            ours = r.isv_deg2_s if col.endswith("ISV") else r.rmse_deg
            line += [t54[label][i], ours]
        b54.append(line)
    data = {"rows": rows, "bands": bands, "table_5_3": (h53, b53), "table_5_4": (h54, b54),
            "units": {"ISV": "deg^2 s", "RMSE": "deg"}}
    return data, results


def flight_arrays(flights: dict) -> dict:
    """The arrays the guidance figures need, keyed ``case/controller/field``."""
    out = {}
    for (case, label), r in flights.items():
        for key, v in (("t", r.t), ("x", r.x), ("de", r.de), ("surface", r.surface)):
            out[f"{case}/{label}/{key}"] = v
    return out


def write_guidance(data: dict, out: Path, arrays: dict | None = None) -> list[Path]:
    """Tables 5.3/5.4 (CSV), guidance.json and (with ``arrays``) the figures."""
    write_csv(out / "table_5_3.csv", *data["table_5_3"])
    write_csv(out / "table_5_4.csv", *data["table_5_4"])
    js = {"runs": data["rows"], "reachable_band_km": data["bands"], "units": data["units"]}
    (out / "guidance.json").write_text(json.dumps(js, indent=2))
    written = [out / "table_5_3.csv", out / "table_5_4.csv", out / "guidance.json"]
    if arrays:
        written += plot_guidance(arrays, out)
    return written


def format_guidance(g: dict, air: str = "") -> str:
    """Tables 5.3 and 5.4 as text; ``air`` names a moving air mass after each title."""
    lines = [
        f"Table 5.3 (terminal error, m){air}",
        f"{'controller':10s} {'case A thesis':>14s} {'ours':>10s} {'case B thesis':>14s} {'ours':>10s}",
    ]
    for line in g["table_5_3"][1]:
        lines.append(f"{line[0]:10s} {line[1]:14.2f} {line[2]:10.2f} {line[3]:14.2f} {line[4]:10.2f}")
    lines += ["", f"Table 5.4 (ISV in deg^2 s, RMSE in deg){air}",
              f"{'controller':10s} {'A ISV th.':>10s} {'ours':>10s} {'A RMSE th.':>11s} {'ours':>8s} "
              f"{'B ISV th.':>10s} {'ours':>10s} {'B RMSE th.':>11s} {'ours':>8s}"]
    for line in g["table_5_4"][1]:
        lines.append(f"{line[0]:10s} {line[1]:10.1f} {line[2]:10.1f} {line[3]:11.4f} {line[4]:8.4f} "
                     f"{line[5]:10.1f} {line[6]:10.1f} {line[7]:11.4f} {line[8]:8.4f}")
    lines.append("")
    for label, b in g["bands"].items():
        band = b["band_km"]
        lines.append(f"reachable intended ranges ({label}, terminal error <= {b['tol_m']:g} m): "
                     + (f"{band[0]:g}-{band[1]:g} km" if band else "none in the scanned band"))
    return "\n".join(lines)


def plot_guidance(arrays: dict, out: Path) -> list[Path]:
    from matplotlib.figure import Figure

    from .figures import envelope_points
    paths = []
    for case in CASES:
        fig = Figure(figsize=(15, 7))
        ax = fig.subplots(2, 3)
        for label in CONTROLLERS:
            g = lambda key: arrays[f"{case}/{label}/{key}"]
            t, x, de, surface = g("t"), g("x"), g("de"), g("surface")
            series = [(x[:, 4] / 1e3, x[:, 5] / 1e3), (t, x[:, 1] / DEG), (t, x[:, 2] / DEG),
                      (t, (x[:, 3] - x[:, 1]) / DEG), (t, de / DEG), (t, surface)]
            for a, (u, v) in zip(ax.flat, series):
                k = envelope_points(v)
                a.plot(u[k], v[k], label=label)
        titles = ["trajectory: h (km) vs R (km)", "alpha (deg)", "Q (deg/s)", "flight-path angle gamma (deg)",
                  "elevator (deg)", "sliding surface"]
        for a, title in zip(ax.flat, titles):
            a.set_title(title, fontsize=10)
            a.grid(alpha=0.3)
            a.legend(fontsize=8, loc="upper right")
        fig.suptitle(f"range guidance, {case}")
        fig.tight_layout()
        path = out / f"fig_guidance_{case}.png"
        fig.savefig(path, dpi=100)
        paths.append(path)
    return paths
