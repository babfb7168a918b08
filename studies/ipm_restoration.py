"""The interior point's restoration phase: the gallery's first meshes from scattered starts, with
and without the phase, and the SUGV range problem by the interior point on every mesh.

    python studies/ipm_restoration.py [--seeds 3] [--sugv] [--ground-arc] [--json FILE]

For every gallery problem the first mesh's guess is scattered by unit-relative normal noise
(seeds 0..``--seeds``-1, clipped to the bounds) and the interior point runs from it twice, with
``restoration=False`` and with the phase; a row says how each ended, its iterations and its
objective, and how often the phase was entered.  With ``--sugv`` it also solves the SUGV range
problem as ``sqpglide reproduce``'s collocation run states it, but with ``nlp="ipm"``, and prints
each mesh's solver, iterations, objective and hp error beside the wall time (after a feasibility
round, the dense check's worst violation and where it is); ``--ground-arc`` does the same for the
problem's closure (``range_ocp(formulation="ground_arc")``).
"""
import argparse
import json
import time
import warnings

import numpy as np

from sqpglide import solve_collocation
from sqpglide.collocation.ipm import ipm
from sqpglide.collocation.scp_core import bound_arrays
from sqpglide.problems import GALLERY


class Unsolved:
    """A 'solve' that returns its start: the pipeline's transcription and first guess."""
    def __init__(self, z):
        self.x, self.fun, self.success, self.nit = z, 0.0, False, 0


def first_mesh(entry):
    col = solve_collocation(entry.make(), {"max_refinements": 0, "feasibility_refinements": 0},
                            solve=lambda tr, z: Unsolved(z), **entry.guess)
    return col.transcription, col.z


def scattered(tr, z0, seed):
    lb, ub = bound_arrays(tr)
    rng = np.random.default_rng(seed)
    return np.clip(z0 + rng.normal(0.0, 1.0, z0.size) * np.maximum(1.0, np.abs(z0)), lb, ub)


def gallery_rows(seeds: int) -> list:
    rows = []
    for name, entry in GALLERY.items():
        tr, z0 = first_mesh(entry)
        for seed in range(seeds):
            z = scattered(tr, z0, seed)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)    # a start the model overflows at
                plain, resto = ipm(tr, z, restoration=False), ipm(tr, z)
            rows.append({"problem": name, "seed": seed, "plain": plain.status.name, "plain_nit": plain.nit,
                         "plain_f": float(plain.fun), "restoration": resto.status.name,
                         "restoration_nit": resto.nit, "restoration_f": float(resto.fun),
                         "entered": sum(h.get("stop") == "restoration" for h in resto.history)})
            r = rows[-1]
            print(f"{name:16s} {seed} without: {r['plain']:8s} {r['plain_nit']:4d} its f {r['plain_f']:11.6g}"
                  f"  with: {r['restoration']:8s} {r['restoration_nit']:4d} its f {r['restoration_f']:11.6g}"
                  f"  entered {r['entered']}", flush=True)
    return rows


def mesh_line(h: dict) -> str:
    """One mesh of a collocation history: its solver and iterations, the objective, the hp error
    estimate and, after a feasibility round, the worst relative dense violation and its time."""
    line = (f"{h.get('solver')} {h['iterations']:3d} its, {h['points']} LG points, objective "
            f"{h['objective']:.2f}, max error {h['max_error']:.3g}")
    if h.get("violations"):
        name, v = max(h["violations"].items(), key=lambda kv: kv[1]["relative"] or 0.0)
        line += f"; dense: worst {name} {v['relative']:.2g} at {v['at_t']:.1f} s"
    return line


def sugv_rows(formulation: str = "first_crossing") -> list:
    from sqpglide.runs.config import RunConfig
    from sqpglide.runs.runners import collocation_guess, collocation_options
    from sqpglide.sugv.range_problem import range_ocp
    from sqpglide.sugv.vehicle import get_airframe, get_scenario
    af, sc = get_airframe("reference"), get_scenario("thesis")
    rows = []
    for nlp in ("scp_sparse", "ipm"):
        opts = {**collocation_options(RunConfig()), "nlp": nlp}
        t0 = time.perf_counter()
        ocp = range_ocp(af, sc, formulation=formulation)
        col = solve_collocation(ocp, opts, **collocation_guess(af, sc))
        wall = time.perf_counter() - t0
        meshes = [f"{h.get('solver')} {h['iterations']}" for h in col.history]
        rows.append({"problem": f"sugv_range ({formulation})", "nlp": nlp, "wall_s": wall,
                     "R_aleph_km": -col.objective / 1e3, "meshes": meshes, "hp_reason": col.hp_reason,
                     "verified": bool(col.verified), "history": [mesh_line(h) for h in col.history]})
        print(f"SUGV ({formulation}), nlp={nlp}: {wall:.1f} s, R_aleph {-col.objective / 1e3:.6f} km, "
              f"hp {col.hp_reason}, verified {col.verified}; meshes (solver, iterations): "
              f"{', '.join(meshes)}", flush=True)
        for h in col.history:
            print(f"    {mesh_line(h)}", flush=True)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--sugv", action="store_true", help="also the SUGV range problem by the interior point")
    ap.add_argument("--ground-arc", action="store_true", help="also the closure, formulation='ground_arc'")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args()
    rows = gallery_rows(a.seeds)
    ended = {k: sum(r[k] == "SUCCESS" for r in rows) for k in ("plain", "restoration")}
    print(f"certified from {len(rows)} scattered starts: {ended['plain']} without the phase, "
          f"{ended['restoration']} with it")
    if a.sugv:
        rows += sugv_rows()
    if a.ground_arc:
        rows += sugv_rows("ground_arc")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
