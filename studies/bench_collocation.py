"""The SUGV collocation comparator: our sparse SCP and IPOPT on the identical LG NLP.

    python studies/bench_collocation.py [--intervals 40] [--degree 4] [--refinements 1] [--per-mesh]
                                        [--meshes K ...] [--no-final] [--qp-solver piqp]
                                        [--ipopt-pipeline] [--repeat N]

Runs the hp collocation (the ``collocation`` run of ``sqpglide reproduce``) with our SCP, then
hands the final mesh's NLP, from the initial guess the SCP's last solve started from, to IPOPT
(exact Hessian, through CasADi; ``pip install 'sqpglide[check]'``).  Prints, for both:
iterations, mesh size, wall time, objective (glide range aleph(t_s)), t_f, and the relative
difference of the optima (acceptance: within 1e-4), plus the dense re-simulation check of the SCP optimum.
``--per-mesh``: the same for every mesh the SCP solved (identical NLP and start), with the wall-time
ratio SCP / IPOPT, and the SCP's QP solves and QP backend iterations (a measure of its work that,
unlike the wall time, does not vary with the machine's load). ``--no-final`` leaves out the two
IPOPT solves of the final mesh (from the SCP's last start they take minutes), e.g.
``--per-mesh --meshes 0 --no-final`` for the first mesh alone.
"""
import argparse
import time

import numpy as np

from sqpglide.collocation import LGTranscription
from sqpglide.collocation.ipopt import solve_ipopt
from sqpglide.collocation.mesh import transfer
from sqpglide.collocation.options import CollocationOptions
from sqpglide.collocation.scp_sparse import scp_sparse
from sqpglide.collocation.solve import graded_mesh, solve_collocation
from sqpglide.sugv.model import params as P
from sqpglide.sugv.range_problem import range_ocp
from sqpglide.runs.config import RunConfig
from sqpglide.runs.runners import collocation_options
from sqpglide.sugv.simulate import simulate
from sqpglide.ocp.options import preferred
from sqpglide.ocp.verify import worst_violation

DEG = np.pi / 180


def main():
    ap = argparse.ArgumentParser()
    run = collocation_options(RunConfig())
    ap.add_argument("--intervals", type=int, default=run["n_intervals"])
    ap.add_argument("--degree", type=int, default=preferred(range_ocp(), CollocationOptions).degrees)
    ap.add_argument("--refinements", type=int, default=run["max_refinements"])
    ap.add_argument("--airframe", default="reference")
    ap.add_argument("--qp-solver", default=RunConfig().colloc_qp,
                    help="QP backend of the SCP (default: that of `sqpglide reproduce`, --colloc-qp)")
    ap.add_argument("--cold", action="store_true",
                    help="start IPOPT from the constant-elevator guess instead of the SCP's last start")
    ap.add_argument("--ipopt-pipeline", action="store_true",
                    help="also run the whole hp pipeline (same initial mesh and guess, same refinement "
                         "rules) with IPOPT in place of the SCP on every mesh (first mesh cold, later "
                         "meshes warm-started from IPOPT's own previous solution)")
    ap.add_argument("--per-mesh", action="store_true",
                    help="also hand every mesh's NLP, from the start the SCP had, to IPOPT and print "
                         "iterations, wall time, objective and the wall-time ratio per mesh")
    ap.add_argument("--meshes", type=int, nargs="+", metavar="K",
                    help="with --per-mesh: only these meshes (0 is the first); IPOPT on the checked "
                         "meshes takes most of the 25 minutes of a full --per-mesh")
    ap.add_argument("--repeat", type=int, default=1, metavar="N",
                    help="with --per-mesh: solve every compared mesh N times with each solver, "
                         "alternating, and compare the fastest of each (the wall times of a shared "
                         "machine vary by 20-40 %% from run to run; the iterations do not)")
    ap.add_argument("--no-final", action="store_true",
                    help="skip IPOPT on the final mesh (from the SCP's last start and from its optimum); "
                         "with --per-mesh --meshes 0 the first mesh's comparison takes about as long as "
                         "the SCP pipeline")
    args = ap.parse_args()
    if args.no_final and not (args.per_mesh or args.ipopt_pipeline):
        ap.error("--no-final: nothing to compare without --per-mesh or --ipopt-pipeline")
    if args.repeat < 1:
        ap.error(f"--repeat: must be at least 1, got {args.repeat}")
    ocp = range_ocp(args.airframe)
    guess = simulate(args.airframe, 5 * DEG)
    # the collocation run of `sqpglide reproduce`, with the mesh options of this script
    settings = {**collocation_options(RunConfig()), "n_intervals": args.intervals, "degrees": args.degree,
                "max_refinements": args.refinements}
    guesses = {"u_guess": [5 * DEG], "t_guess": guess.t_s}
    solved = []                              # (transcription, start, warm start, result) per mesh

    def solve_mesh(tr_, z_, warm=None):
        return scp_sparse(tr_, z_, maxiter=300, warm=warm, qp_solver=args.qp_solver)

    def scp(tr_, z_, warm=None):
        r = solve_mesh(tr_, z_, warm)
        solved.append((tr_, z_, warm, r))
        return r
    t0 = time.perf_counter()
    res = solve_collocation(
        ocp,
        settings,
        **guesses,
        solve=scp,
        progress=lambda h: print(
            f"  mesh {h['refinement']}: {h['intervals']} intervals, "
            f"{h['points']} points, {h['iterations']} SCP iterations, "
            f"{h['wall_time_s']:.1f} s, aleph {-h['objective'] / 1e3:.5f} km, "
            f"max error {h['max_error']:.1e}",
            flush=True,
        ),
    )
    t_scp = time.perf_counter() - t0
    tr = res.transcription
    # IPOPT on the final mesh's NLP from the initial guess the SCP's last solve started from
    # (the previous mesh's solution transferred); from a cold start on this mesh it can end in
    # another local optimum (see --cold)
    rows = [("SCP (ours, final mesh)", res.nlp.nit, res.nlp.success, res.nlp.wall_time, res.nlp.fun, res.t_f)]
    others = []
    if not args.no_final:
        z_init = res.extra.get("z_start_final")
        if args.cold or z_init is None:
            mesh_opts = preferred(ocp, CollocationOptions)
            tr0 = LGTranscription(ocp, graded_mesh(args.intervals, mesh_opts.n_graded, mesh_opts.chi,
                                                   mesh_opts.graded_until), args.degree, t_guess=guess.t_s)
            z_init = transfer(tr0, tr0.initial_guess(u_const=[5 * DEG]), tr, how="simulate")
        ip = solve_ipopt(tr, z_init)
        # and from the SCP's optimum (barrier started small): does IPOPT accept it as a local optimum?
        ip_w = solve_ipopt(tr, res.z, from_optimum=True)
        rows += [("IPOPT, same start", ip.nit, ip.success, ip.wall_time, ip.fun, tr.t_f(ip.x)),
                 ("IPOPT, from SCP optimum", ip_w.nit, ip_w.success, ip_w.wall_time, ip_w.fun,
                  tr.t_f(ip_w.x))]
        others += [("same start", ip), ("from SCP optimum", ip_w)]
    if args.ipopt_pipeline:
        first = [True]

        def ipopt(tr_, z_):
            r = solve_ipopt(tr_, z_, from_optimum=not first[0])
            first[0] = False
            return r
        pipe = solve_collocation(
            ocp,
            settings,
            **guesses,
            solve=ipopt,
            progress=lambda h: print(
                f"  IPOPT pipeline, mesh {h['refinement']}: "
                f"{h['intervals']} intervals, {h['points']} points, "
                f"{h['iterations']} iterations, {h['wall_time_s']:.1f} s, "
                f"aleph {-h['objective'] / 1e3:.5f} km",
                flush=True,
            ),
        )
        rows.append(
            (
                "IPOPT pipeline, final mesh",
                pipe.nlp.nit,
                pipe.nlp.success,
                pipe.nlp.wall_time,
                pipe.nlp.fun,
                pipe.t_f,
            )
        )
        print(f"IPOPT pipeline: final mesh {len(pipe.degrees)} intervals, {pipe.n_points} LG points, "
              f"{sum(h['iterations'] for h in pipe.history)} iterations over all meshes; dense check worst "
              f"relative violation {worst_violation(pipe.verification):.2e}")
        others.append(("whole IPOPT pipeline", pipe.nlp))
    print(f"\nfinal mesh: {len(res.degrees)} intervals, {res.n_points} LG points, {tr.n_var} variables; "
          f"SCP total over all meshes {sum(h['iterations'] for h in res.history)} iterations, {t_scp:.1f} s")
    print(
        f"{'solver':26s}{'iterations':>11s}{'success':>9s}{'wall (s)':>10s}"
        f"{'aleph (km)':>13s}{'t_f (s)':>10s}"
    )
    for name, it, ok, wall, f, tf in rows:
        print(f"{name:26s}{it:>11d}{str(bool(ok)):>9s}{wall:>10.1f}{-f * 100:>13.5f}{tf:>10.3f}")
    for label, other in others:
        rel = abs(res.nlp.fun - other.fun) / abs(other.fun)
        dz = (
            f"max |z difference| {np.max(np.abs(res.z - other.x)):.1e}"
            if other.x.size == res.z.size
            else "other mesh"
        )
        print(f"relative difference SCP vs IPOPT ({label}): {rel:.2e} "
              f"(acceptance 1e-4: {'met' if rel <= 1e-4 else 'NOT met'}); {dz}")
    if args.per_mesh:
        per_mesh(solved, args.meshes, args.repeat, solve_mesh)
    ver = res.verification
    print(
        f"dense re-simulation of the SCP control (dt 0.02 s): t_s {ver['t_s']:.3f} s, "
        f"R_g {ver['x_f'][P.ALEPH] / 1e3:.4f} km, R_h "
        f"{ver['x_f'][P.R] / 1e3:.4f} km, worst relative violation "
        f"{worst_violation(ver):.2e}"
    )
    for k, v in ver["violations"].items():
        print(
            f"  {k:6s} range [{v['min']:.4f}, {v['max']:.4f}] "
            f"{v['unit']}, worst violation {v['max_violation']:.2e}"
        )


def per_mesh(solved, meshes=None, repeat=1, solve_mesh=None):
    """SCP and IPOPT on every mesh's identical NLP (or those of ``meshes``) from the SCP's start
    on that mesh; with ``repeat`` > 1 each solver runs ``repeat`` times (the pipeline's SCP solve
    counts as the first, ``solve_mesh(tr, z, warm)`` the pipeline's own solve repeats it),
    alternating, and the fastest of each is compared."""
    print("\nper mesh, identical NLP and start (IPOPT cold: its own multipliers from zero)"
          + (f", fastest of {repeat} solves each, alternating:" if repeat > 1 else ":"))
    print(f"{'mesh':>4s}{'points':>8s}{'checked':>8s}{'SCP it':>8s}{'QPs':>6s}{'QP its':>8s}{'SCP s':>8s}"
          f"{'IPOPT it':>9s}{'IPOPT s':>9s}{'ratio':>7s}{'aleph SCP (km)':>16s}{'aleph IPOPT (km)':>18s}")
    for m, (tr_, z_, warm, r) in enumerate(solved):
        if meshes is not None and m not in meshes:
            continue
        scp_walls, ip_walls = [r.wall_time], []
        for k in range(repeat):
            ip = solve_ipopt(tr_, z_)
            ip_walls.append(ip.wall_time)
            if k + 1 < repeat:
                again = solve_mesh(tr_, z_, warm)
                if again.nit != r.nit or again.fun != r.fun:
                    raise RuntimeError(f"mesh {m}: the SCP's repeated solve differs from the pipeline's "
                                       f"({again.nit} iterations, {again.fun!r} against {r.nit}, {r.fun!r})")
                scp_walls.append(again.wall_time)
        t_scp, t_ip = min(scp_walls), min(ip_walls)
        print(f"{m:>4d}{sum(tr_.degrees):>8d}{sum(tr_.path_checks):>8d}{r.nit:>8d}{r.nqp:>6d}"
              f"{r.qp_iterations:>8d}{t_scp:>8.1f}"
              f"{ip.nit:>9d}{t_ip:>9.1f}{t_scp / t_ip:>7.1f}"
              f"{-r.fun * 100:>16.6f}{-ip.fun * 100:>18.6f}", flush=True)
        if repeat > 1:
            print(f"      wall times (s): SCP {', '.join(f'{w:.2f}' for w in scp_walls)}; "
                  f"IPOPT {', '.join(f'{w:.2f}' for w in ip_walls)}", flush=True)


if __name__ == "__main__":
    main()
