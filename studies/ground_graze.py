"""The ground graze of uniform N = 20: a flight that touches h = 0 and flies on.

    python studies/ground_graze.py [--airframe reference] [--dt 0.005]

Solves the `uniform_N20` run of `sqpglide reproduce` (node-constrained CVP, PCHIP, our SQP),
then flies its optimal control again with the dense integrator (step ``--dt``):

* without the stop (Eq. 4.33) at the first crossing: the lowest altitude on the way, and where
  the flight crosses h = 0 for good;
* with the stop, from release states a few millimetres higher: whether the same control then
  clears the ground, and how far it flies;
* the load factor and the pitch rate of the dive and the pull-up, between the last node before
  the touch and 10 s after it: the node-sampled NLP does not see them.

The stop makes the range discontinuous at a touch: a flight that grazes the ground and levels
off ends there, one a hair higher flies on.  The NLP's own discretization (RK4 steps of at most
0.1 s inside each shooting interval) decides on which side the SQP's last point lies.
"""
import argparse

import numpy as np

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.cvp.solve import solve_cvp
from sqpglide.errors import InputError
from sqpglide.sugv.model import params as P
from sqpglide.sugv.range_problem import range_ocp

DEG = np.pi / 180
RAISED_MM = (0.0, 2.0, 5.0, 10.0)
#: the pull-up after the touch whose load factor is reported, seconds after the flight is up again
PULL_UP_AFTER_S = 10.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--airframe", default="reference")
    ap.add_argument("--dt", type=float, default=0.005, help="step of the dense re-simulation (s)")
    args = ap.parse_args()
    if not args.dt > 0.0:
        ap.error(f"--dt: must be a positive step in seconds, got {args.dt}")
    try:
        af, sc = sg.get_airframe(args.airframe), sg.get_scenario("thesis")
    except InputError as exc:
        ap.error(str(exc))
    ocp = range_ocp(af, sc)
    res = solve_cvp(ocp, make_grid("uniform", 0.0, sc.t_max, 20, None),
                    {"samples": "nodes", "sqp": {"maxiter": 600}}, u_guess=np.full(20, 4.0 * DEG))
    print(f"uniform N = 20 ({af.name}): certificate {res.nlp.certificate}, {res.nlp.nit} iterations; "
          f"NLP stop {res.t_s:.2f} s, R_g (NLP) {-res.nlp.fun * ocp.objective_scale / 1e3:.4f} km")
    free = sg.simulate(af, res.control, sc, dt=args.dt, stop_on_ground=False)
    h, t = free.x[:, P.H], free.t
    below = np.flatnonzero(h < 0.0)
    if below.size == 0:
        print(f"dense flight (dt {args.dt} s, no stop): never below h = 0")
        return
    first = below[0]
    # the lowest point of the dip that starts at the first crossing, and the crossing for good
    back = first + int(np.argmax(h[first:] >= 0.0)) if np.any(h[first:] >= 0.0) else None
    low = first + int(np.argmin(h[first:back])) if back is not None else first
    print(f"dense flight (dt {args.dt} s, no stop): first below h = 0 at {t[first]:.2f} s, lowest "
          f"{h[low] * 1e3:.2f} mm at {t[low]:.2f} s", end="")
    if back is None:
        print(", and stays below")
        return
    again = back + int(np.argmax(h[back:] < 0.0)) if np.any(h[back:] < 0.0) else len(h) - 1
    print(f", above again at {t[back]:.2f} s, down for good at {t[again]:.2f} s with R_g "
          f"{free.x[again, P.ALEPH] / 1e3:.4f} km, R_h {free.x[again, P.R] / 1e3:.4f} km")
    # what the dive and the pull-up cost: the path constraints between the last node before
    # the touch and the touch's end, which the node-sampled NLP does not see
    nodes = res.nodes
    before = nodes[nodes < t[low]].max()
    span = (t >= before) & (t <= t[back] + PULL_UP_AFTER_S)
    lf = free.LF[span]
    q = free.x[span, P.QRATE] / DEG
    print(f"between the node at {before:.1f} s and {t[back] + PULL_UP_AFTER_S:.1f} s: load factor up to "
          f"{lf.max():.4f} (bound {sc.LF_max}), Q from {q.min():.3f} to {q.max():.3f} deg/s (bounds "
          f"{sc.Q_bounds[0] / DEG:.0f}, {sc.Q_bounds[1] / DEG:.0f})")
    print(f"{'release raised (mm)':>20s} {'stop (s)':>9s} {'R_g (km)':>9s} {'R_h (km)':>9s}")
    for raised_mm in RAISED_MM:
        x0 = sc.x0.copy()
        x0[P.H] += raised_mm * 1e-3
        tr = sg.simulate(af, res.control, sc, dt=args.dt, x0=x0)
        xf = tr.x[-1]
        print(f"{raised_mm:>20.0f} {tr.t[-1]:>9.2f} {xf[P.ALEPH] / 1e3:>9.4f} {xf[P.R] / 1e3:>9.4f}")


if __name__ == "__main__":
    main()
