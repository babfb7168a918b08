"""The OCP gallery solved by collocation (hp, default settings, no scales given), by CVP, and by
IPOPT on the identical collocation NLP; and the SUGV range problem by the collocation run of
``sqpglide reproduce`` (its settings, the SCP) beside IPOPT on its final mesh.

    python studies/bench_ocp.py [--problems brachistochrone,min_time,...] [--cvp-nodes 21]
                                [--tol TOL] [--no-sugv] [--json FILE]

``--tol`` sets the collocation's hp tolerance (default: the package's, 1e-6) for the gallery.

Per gallery problem (:data:`sqpglide.problems.GALLERY`) and method: the objective, its
relative gap to the known optimum (and whether it is within the reference's stated accuracy),
iterations, wall time and whether the result is converged (collocation: NLP, hp tolerance with
every switch on a mesh point, and dense verification; CVP: a certificate and an agreeing
re-simulation).  The collocation row also has ``ipopt_wall_s`` and ``ratio`` = ``wall_s /
ipopt_wall_s``, ``at_pace`` (at most PACE_ITERATIONS NLP iterations and a wall time within
max(PACE_RATIO x IPOPT, PACE_FLOOR_S); the last line counts them), why the hp refinement
stopped (``hp_reason``) and which NLP solver solved its meshes (``solvers``, from
``nlp="ipm"``, the default, with its SCP fallback).  IPOPT (CasADi, exact
Hessian; skipped without casadi) solves the final collocation mesh's NLP from the same initial
guess the hp pipeline started from, so its objective is the collocation NLP's own optimum and
the collocation's gap to it is the NLP solver's.  CVP runs with linear interpolation on ``--cvp-nodes``
uniform nodes (fractions of t_f for a free final time), the interior times added as nodes (its
label counts them all); its gap includes the error of that control grid.
"""
import argparse
import json
import time

from sqpglide import solve_collocation, solve_cvp
from sqpglide.collocation.ipm import INERTIA_COUNTS
from sqpglide.problems import GALLERY, known_optimum


#: the pace a collocation row is held to: at most PACE_ITERATIONS NLP iterations over all its
#: meshes and a wall time within PACE_RATIO times IPOPT's on the final mesh, or PACE_FLOOR_S
PACE_ITERATIONS, PACE_RATIO, PACE_FLOOR_S = 150, 5.0, 2.0
#: the collocation's default hp tolerance: a gap below it (or below the reference's own accuracy,
#: whichever is larger) is within what the reference and the method can tell apart
HP_TOL = 1e-6


def _row(problem, method, objective, optimum, accuracy, nit, wall, converged, note="", **extra):
    gap = abs(objective - optimum) / abs(optimum)
    return {"problem": problem, "method": method, "objective": float(objective), "gap": gap,
            "accuracy": float(accuracy), "within_accuracy": bool(gap <= max(accuracy, HP_TOL)),
            "iterations": int(nit), "wall_s": float(wall), "converged": bool(converged), "note": note,
            **extra}


def ipopt_on_final_mesh(col, guess) -> dict:
    """IPOPT (CasADi) on the collocation's final-mesh NLP, cold, from the guess the hp pipeline
    started from: its objective, iterations, success and wall time (or None without casadi)."""
    try:
        from sqpglide.collocation.ipopt import solve_ipopt
    except ImportError:
        return None
    tr = col.transcription
    u_guess = guess.get("u_guess")
    z0 = tr.initial_guess(control=u_guess) if callable(u_guess) else tr.initial_guess(u_const=u_guess)
    t0 = time.perf_counter()
    ip = solve_ipopt(tr, z0)
    return {"objective": tr.objective_value(ip.x), "nit": ip.nit, "success": bool(ip.success),
            "wall_s": time.perf_counter() - t0}


def run(name: str, cvp_nodes: int, tol: float | None = None, inertia: str | None = None) -> list:
    entry = GALLERY[name]
    make, guess, acc = entry.make, entry.guess, entry.accuracy
    optimum = known_optimum(name)
    t0 = time.perf_counter()
    opts = {**({} if tol is None else {"tol": tol}),
            **({} if inertia is None else {"ipm": {"inertia": inertia}})}
    col = solve_collocation(make(), opts, **guess)
    wall = time.perf_counter() - t0
    nit = sum(h["iterations"] for h in col.history)
    ip = ipopt_on_final_mesh(col, guess)
    timing = {} if ip is None else {"ipopt_wall_s": ip["wall_s"], "ratio": wall / ip["wall_s"],
                                    "at_pace": at_pace(nit, wall, ip["wall_s"])}
    solvers = sorted({h.get("solver", "?") for h in col.history})
    label = f"collocation ({'+'.join(s.upper() for s in solvers)}, hp)"
    points = "->".join(str(h["points"]) for h in col.history)
    rows = [_row(name, label, col.objective, optimum, acc, nit, wall, col.converged,
                 f"{col.n_points} LG points, {len(col.history)} meshes ({points}), hp: {col.hp_reason}",
                 hp_reason=col.hp_reason, verified=col.verified, solvers=solvers, **timing)]
    if ip is None:
        rows.append({"problem": name, "method": "IPOPT (final mesh)", "note": "casadi not installed"})
    else:
        rows.append(_row(name, "IPOPT (final mesh)", ip["objective"], optimum, acc, ip["nit"], ip["wall_s"],
                         ip["success"], "same NLP, cold start"))
    t0 = time.perf_counter()
    cvp = solve_cvp(make(), cvp_nodes, {"kind": "linear", "sqp": {"maxiter": 400}}, **guess)
    wall = time.perf_counter() - t0
    label = f"CVP (linear, N={cvp.transcription.nodes.size})"
    rows.append(_row(name, label, cvp.objective, optimum, acc, cvp.nlp.nit, wall,
                     cvp.nlp.certificate is not None and cvp.verification["agrees"],
                     f"certificate {cvp.nlp.certificate}{hessian_switch_note(cvp.nlp.history)}"))
    return rows


def run_sugv() -> list:
    """The SUGV range problem (reference airframe, thesis scenario) as ``sqpglide reproduce``'s
    collocation run states and solves it, and IPOPT on its final mesh from the same guess.  It
    has no published optimum (the thesis' airframe is not published): the reference is IPOPT's
    objective on the identical NLP, so the gap is the NLP solver's alone."""
    from sqpglide.runs.config import RunConfig
    from sqpglide.runs.runners import collocation_guess, collocation_options
    from sqpglide.sugv.range_problem import range_ocp
    from sqpglide.sugv.vehicle import get_airframe, get_scenario
    af, sc = get_airframe("reference"), get_scenario("thesis")
    guess = collocation_guess(af, sc)
    t0 = time.perf_counter()
    col = solve_collocation(range_ocp(af, sc), collocation_options(RunConfig()), **guess)
    wall = time.perf_counter() - t0
    nit = sum(h["iterations"] for h in col.history)
    ip = ipopt_on_final_mesh(col, guess)
    if ip is None:
        return [{"problem": "sugv_range", "method": "IPOPT (final mesh)", "note": "casadi not installed"}]
    solvers = sorted({h.get("solver", "?") for h in col.history})
    label = f"collocation ({'+'.join(s.upper() for s in solvers)}, hp)"
    timing = {"ipopt_wall_s": ip["wall_s"], "ratio": wall / ip["wall_s"],
              "at_pace": at_pace(nit, wall, ip["wall_s"])}
    note = f"{col.n_points} LG points, {len(col.history)} meshes, hp: {col.hp_reason}; optimum: IPOPT's"
    return [_row("sugv_range", label, col.objective, ip["objective"], 1e-6, nit, wall, col.converged, note,
                 hp_reason=col.hp_reason, verified=col.verified, solvers=solvers, **timing),
            _row("sugv_range", "IPOPT (final mesh)", ip["objective"], ip["objective"], 1e-6, ip["nit"],
                 ip["wall_s"], ip["success"], "same NLP, cold start")]


def at_pace(iterations: int, wall: float, ipopt_wall: float) -> bool:
    """Whether a collocation row keeps the pace (PACE_ITERATIONS, PACE_RATIO, PACE_FLOOR_S)."""
    return bool(iterations <= PACE_ITERATIONS and wall <= max(PACE_RATIO * ipopt_wall, PACE_FLOOR_S))


def pace_summary(rows) -> str:
    """One line: how many collocation rows keep the pace, and the ones that do not."""
    col = [r for r in rows if "at_pace" in r]
    slow = [f"{r['problem']} ({r['iterations']} iterations, {r['wall_s']:.1f} s)"
            for r in col if not r["at_pace"]]
    head = (f"pace (at most {PACE_ITERATIONS} NLP iterations, wall at most max({PACE_RATIO:g} x IPOPT, "
            f"{PACE_FLOOR_S:g} s)): {len(col) - len(slow)} of {len(col)}")
    return head + (f"; not: {', '.join(slow)}" if slow else "")


def hessian_switch_note(history) -> str:
    """', hessian A -> B at iteration k' when the run's Hessian approximation changed
    (``hessian_switch``), else ''."""
    names = [r["hessian"] for r in history]
    for k in range(1, len(names)):
        if names[k] != names[k - 1]:
            return f", hessian {names[k - 1]} -> {names[k]} at iteration {k}"
    return ""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--problems", default=",".join(GALLERY))
    ap.add_argument("--cvp-nodes", type=int, default=21)
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    ap.add_argument("--no-sugv", action="store_true", help="leave out the SUGV range problem's row")
    ap.add_argument("--tol", type=float, default=None, help="the gallery's hp tolerance (default: 1e-6)")
    ap.add_argument("--inertia", choices=INERTIA_COUNTS, default=None,
                    help="how the interior point counts the inertia (default: IPMOptions' default)")
    args = ap.parse_args()
    names = [p.strip() for p in args.problems.split(",") if p.strip()]
    for p in names:
        if p not in GALLERY:
            ap.error(f"--problems: unknown problem {p!r} (choose from {', '.join(GALLERY)})")
    rows = []
    print(f"{'problem':<17} {'method':<24} {'objective':>14} {'gap':>9} {'its':>5} {'wall s':>7} "
          f"{'ratio':>6} conv  note")
    if args.tol is not None and not args.tol > 0:
        ap.error("--tol: a positive number")
    jobs = [lambda p=p: run(p, args.cvp_nodes, args.tol, args.inertia) for p in names]
    jobs += [] if args.no_sugv else [run_sugv]
    for job in jobs:
        for r in job():
            rows.append(r)
            head = f"{r['problem']:<17} {r['method']:<24}"
            if "objective" not in r:
                print(f"{head} {'':>45} {r['note']}")
                continue
            conv = "yes" if r["converged"] else "no"
            ratio = f"{r['ratio']:6.1f}" if "ratio" in r else f"{'':6}"
            print(f"{head} {r['objective']:>14.8f} {r['gap']:>9.1e} {r['iterations']:>5d} "
                  f"{r['wall_s']:>7.2f} {ratio} {conv:<5} {r['note']}", flush=True)
    print(pace_summary(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
