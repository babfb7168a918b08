"""The OCP gallery solved by collocation (hp, default settings, no scales given), by CVP, and by
IPOPT on the identical collocation NLP.

    python studies/bench_ocp.py [--problems brachistochrone,min_time,...] [--cvp-nodes 21]
                                [--json FILE]

Per gallery problem (:data:`sqpglide.problems.GALLERY`) and method: the objective, its
relative gap to the known optimum, iterations, wall time and whether the result is converged
(collocation: NLP, hp tolerance and dense verification; CVP: a certificate and an agreeing
re-simulation).  IPOPT (CasADi, exact Hessian; skipped without casadi) solves the final
collocation mesh's NLP from the same initial guess the hp pipeline started from, so its
objective is the collocation NLP's own optimum and the SCP's gap to it is the SCP's.  CVP runs
with linear interpolation on ``--cvp-nodes`` uniform nodes (fractions of t_f for a free final
time); its gap includes the error of that control grid.
"""
import argparse
import json
import time

from sqpglide import solve_collocation, solve_cvp
from sqpglide.collocation.solve import nlp_objective
from sqpglide.problems import GALLERY, known_optimum


def _row(problem, method, objective, optimum, nit, wall, converged, note=""):
    return {"problem": problem, "method": method, "objective": float(objective),
            "gap": abs(objective - optimum) / abs(optimum), "iterations": int(nit), "wall_s": float(wall),
            "converged": bool(converged), "note": note}


def run(name: str, cvp_nodes: int) -> list:
    make, _, guess, _ = GALLERY[name]
    optimum = known_optimum(name)
    rows = []
    t0 = time.perf_counter()
    col = solve_collocation(make(), **guess)
    wall = time.perf_counter() - t0
    nit = sum(h["iterations"] for h in col.history)
    rows.append(_row(name, "collocation (SCP, hp)", col.objective, optimum, nit, wall, col.converged,
                     f"{col.n_points} LG points, hp {'met' if col.hp_converged else 'not met'}"))
    try:
        from sqpglide.collocation.ipopt import solve_ipopt
        tr = col.transcription
        z0 = tr.initial_guess(control=guess["u_guess"]) if callable(guess["u_guess"]) else \
            tr.initial_guess(u_const=guess["u_guess"])
        t0 = time.perf_counter()
        ip = solve_ipopt(tr, z0)
        wall = time.perf_counter() - t0
        rows.append(_row(name, "IPOPT (final mesh)", nlp_objective(tr, ip.x), optimum, ip.nit, wall,
                         ip.success, "same NLP, cold start"))
    except ImportError:
        rows.append({"problem": name, "method": "IPOPT (final mesh)", "note": "casadi not installed"})
    t0 = time.perf_counter()
    cvp = solve_cvp(make(), cvp_nodes, kind="linear", options={"maxiter": 400}, **guess)
    wall = time.perf_counter() - t0
    rows.append(_row(name, f"CVP (linear, N={cvp_nodes})", cvp.objective, optimum, cvp.nlp.nit, wall,
                     cvp.nlp.certificate is not None and cvp.verification["agrees"],
                     f"certificate {cvp.nlp.certificate}"))
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--problems", default=",".join(GALLERY))
    ap.add_argument("--cvp-nodes", type=int, default=21)
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args()
    names = [p.strip() for p in args.problems.split(",") if p.strip()]
    for p in names:
        if p not in GALLERY:
            ap.error(f"--problems: unknown problem {p!r} (choose from {', '.join(GALLERY)})")
    rows = []
    print(f"{'problem':<17} {'method':<24} {'objective':>14} {'gap':>9} {'its':>5} {'wall s':>7} conv  note")
    for p in names:
        for r in run(p, args.cvp_nodes):
            rows.append(r)
            head = f"{r['problem']:<17} {r['method']:<24}"
            if "objective" not in r:
                print(f"{head} {'':>45} {r['note']}")
                continue
            conv = "yes" if r["converged"] else "no"
            print(f"{head} {r['objective']:>14.8f} {r['gap']:>9.1e} {r['iterations']:>5d} "
                  f"{r['wall_s']:>7.2f} {conv:<5} {r['note']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
