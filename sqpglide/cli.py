"""Command-line interface: ``sqpglide simulate|airframe|reproduce``.

Bad input prints one line on stderr naming the problem and exits with status 2.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from .errors import InputError
from .runs.config import add_arguments
from .sugv.units import DEG



class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise InputError(message)


def _cmd_simulate(args) -> int:
    from .sugv.simulate import simulate
    from .sugv.vehicle import get_airframe
    if not (math.isfinite(args.dt) and args.dt > 0):
        raise InputError(f"--dt: must be a positive number, got {args.dt}")
    af = get_airframe(args.airframe)
    sc = _scenario(args)
    de = args.elevator_deg * DEG
    lo, hi = sc.de_bounds
    if not math.isfinite(args.elevator_deg) or not (lo - 1e-12 <= de <= hi + 1e-12):
        raise InputError(f"--elevator-deg: {args.elevator_deg} is outside the scenario bounds "
                         f"[{lo / DEG:g}, {hi / DEG:g}] deg")
    tr = simulate(af, de, sc, dt=args.dt)
    s = tr.summary()
    s.update(airframe=af.name, dt=args.dt)
    if not sc.wind.still:
        s["wind"] = sc.wind.describe()
    return _emit(args, s, [
        f"airframe {af.name}, elevator held at {args.elevator_deg:g} deg, dt {args.dt:g} s"
        + ("" if sc.wind.still else f", wind: {sc.wind.describe()}"),
        f"  stop: {s['stop_reason']} at t_s = {s['t_s']:.3f} s",
        f"  R_g = {s['R_g_km']:.3f} km   R_h = {s['R_h_km']:.3f} km",
        f"  alpha_max = {s['alpha_max_deg']:.4f} deg   Q in [{s['Q_min_deg_s']:.4f}, "
        f"{s['Q_max_deg_s']:.4f}] deg/s   LF_max = {s['LF_max']:.4f}"])


def _scenario(args):
    """The scenario of ``--scenario`` with ``--wind`` over its air mass when given."""
    from .sugv.vehicle import get_scenario
    from .sugv.wind import parse_wind
    sc = get_scenario(args.scenario)
    return sc if args.wind is None else sc.with_(wind=parse_wind(args.wind))


def _emit(args, record: dict, lines: list[str]) -> int:
    """Print ``record`` as one JSON line with ``--json``, else the readable ``lines``."""
    print(json.dumps(record) if args.json else "\n".join(lines))
    return 0


def _cmd_airframe(args) -> int:
    from .sugv.vehicle import get_airframe
    af = get_airframe(args.airframe)
    d = af.to_dict()
    return _emit(
        args, d, [f"airframe {af.name}: {af.description}"] + [f"  {k:9s} {v: .8g}" for k, v in d.items()]
    )


def _cmd_guidance(args) -> int:
    from .guidance import simulate_guidance
    from .sugv.vehicle import get_airframe
    if not (math.isfinite(args.range_km) and args.range_km > 0):
        raise InputError(f"--range-km: must be a positive number, got {args.range_km}")
    af, sc = get_airframe(args.airframe), _scenario(args)
    if args.range_km * 1e3 <= sc.x0[4]:
        raise InputError(f"--range-km: must exceed the release range {sc.x0[4] / 1e3:g} km")
    from .guidance.reachable import REACH_TOL_M, reached
    r = simulate_guidance(args.range_km * 1e3, args.controller, af, sc)
    s = r.summary()
    s["airframe"] = af.name
    if not sc.wind.still:
        s["wind"] = sc.wind.describe()
    s["reachable"] = reached(s["terminal_error_m"])
    s["reach_tol_m"] = REACH_TOL_M
    rc = _emit(
        args,
        s,
        [
            f"{args.controller} to {args.range_km:g} km, airframe {af.name}",
            f"  R_h = {s['R_h_km']:.3f} km at t_s = {s['t_s']:.2f} "
            f"s, terminal error {s['terminal_error_m']:.2f} m",
            f"  RMSE {s['RMSE']:.4f} deg, ISV {s['ISV']:.1f} deg^2 "
            f"s, saturated {100 * s['saturated_fraction']:.1f} % "
            f"of the time",
        ],
    )
    if s["reachable"] or args.allow_unreachable:
        return rc
    print(f"sqpglide: {args.range_km:g} km is not reachable by {args.controller} on airframe {af.name}: "
          f"terminal error {s['terminal_error_m']:.0f} m > {REACH_TOL_M:g} m "
          "(--allow-unreachable exits 0)", file=sys.stderr)
    return 1


def _cmd_reproduce(args) -> int:
    from .runs.reproduce import run_reproduce
    return run_reproduce(args)


def _cmd_sweep(args) -> int:
    from .runs.processes import Terminated, terminate_as_exception
    from .runs.sweep import finished_tasks, run_sweep
    try:
        with terminate_as_exception():
            doc = run_sweep(args.spec, args.out, resume=args.resume, workers=args.workers,
                            scheduler=args.scheduler, progress=None if args.quiet else sys.stderr,
                            time_limit_s=args.time_limit, retry_failed=args.retry_failed)
    except (KeyboardInterrupt, Terminated) as exc:
        print(f"\nsqpglide: interrupted; {finished_tasks(args.out)} finished task record(s) kept in "
              f"{args.out}/runs; rerun with --resume to complete the rest", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    counts = {}
    for t in doc["tasks"]:
        counts[t["status"]] = counts.get(t["status"], 0) + 1
    print(f"sweep {doc['name']}: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
          + f"; records in {doc['store']}, table in {args.out}/sweep.csv")
    for t in doc["tasks"]:
        if t["status"] != "done":
            print(f"  {t['id']}: {t['status']}: {t['error']}")
    return 0


#: the help of ``--wind`` on simulate and guidance (reproduce's is RunConfig's)
WIND_HELP = ("the air mass: a number, a constant horizontal wind in m/s (positive: a tailwind), or a TOML "
             "file of [[wind]] component tables (docs/wind.md); default: the scenario's (still air)")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(
        prog="sqpglide",
        description="SUGV range maximization: simulate, optimize, reproduce the thesis tables",
    )
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("simulate", help="uncontrolled flight with the elevator held constant")
    s.add_argument("--elevator-deg", type=float, default=6.0, help="elevator deflection (deg), default 6")
    s.add_argument("--airframe", default="reference", help="shipped airframe name or TOML file")
    s.add_argument("--scenario", default="thesis", help="shipped scenario name or TOML file")
    s.add_argument("--dt", type=float, default=0.1, help="RK4 step (s), default 0.1")
    s.add_argument("--wind", default=None, help=WIND_HELP)
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=_cmd_simulate)

    a = sub.add_parser("airframe", help="print an airframe (SI units, per radian)")
    a.add_argument("--airframe", default="reference", help="shipped airframe name or TOML file")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=_cmd_airframe)

    g = sub.add_parser("guidance", help="closed-loop range guidance with a sliding-mode controller (Ch. 5)")
    g.add_argument("--range-km", type=float, required=True, help="intended horizontal range (km)")
    g.add_argument("--controller", default="ia-smc", choices=["ia-smc", "pid-smc"])
    g.add_argument("--airframe", default="reference", help="shipped airframe name or TOML file")
    g.add_argument("--scenario", default="thesis", help="shipped scenario name or TOML file")
    g.add_argument("--wind", default=None, help=WIND_HELP)
    g.add_argument("--json", action="store_true", help="print one JSON object")
    g.add_argument("--allow-unreachable", action="store_true",
                   help="exit 0 even when the terminal error exceeds the reach tolerance (100 m)")
    g.set_defaults(func=_cmd_guidance)

    r = sub.add_parser("reproduce", help="regenerate the thesis tables and figures")
    r.add_argument("--only", default=None, help="comma-separated run names (default: all)")
    r.add_argument("--out", default="results", help="output directory (default: results/)")
    add_arguments(r)            # every run option, as RunConfig declares it
    r.add_argument("--resume", action="store_true",
                   help="keep the runs whose record in OUT/runs has identical inputs; run the rest")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=_cmd_reproduce)

    w = sub.add_parser("sweep", help="run a list or grid of airframe-family tasks on Dask distributed")
    w.add_argument("spec", help="sweep spec (TOML), e.g. sqpglide/data/sweeps/family_small.toml")
    w.add_argument("--out", required=True, help="output directory (the run store and sweep.json)")
    w.add_argument("--resume", action="store_true",
                   help="run only the tasks without a finished record (one stopped by its time limit counts "
                        "as finished)")
    w.add_argument("--retry-failed", action="store_true",
                   help="with --resume: run again every task whose record is not 'done' (time limit too)")
    w.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="seconds per task, after which it is stopped with status 'time limit' "
                        "(default: the spec's [sweep] time_limit, else none)")
    w.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster (default 2)")
    w.add_argument(
        "--scheduler", default=None, help="address of a running Dask scheduler (instead of a LocalCluster)"
    )
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=_cmd_sweep)
    return ap


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except InputError as exc:
        print(f"sqpglide: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sqpglide: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
