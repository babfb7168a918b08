"""Wall time of one 850 s flight and of a batch of 41 flights.

    python studies/bench_simulate.py [--dt 0.1] [--repeat 20]

Targets (benchmark, not test): one flight <= 20 ms; a batch of 41 <= 3x one
flight.  Times are medians over ``--repeat`` runs after a warm-up (JIT
compilation excluded; it is cached on disk after the first run).
"""
import argparse
import statistics
import time

import numpy as np

import sqpglide as sg
from sqpglide.sugv.integrator import integrate
from sqpglide.cvp.interpolation import NodalControl


def median_time(fn, repeat):
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    af, sc = sg.get_airframe("reference"), sg.get_scenario("thesis")
    nodes = np.linspace(0, 850, 20)
    rng = np.random.default_rng(0)
    controls = [NodalControl(nodes, rng.uniform(0, 6, 20) * np.pi / 180) for _ in range(41)]
    p = af.parameter_vector(sc.g)
    n = int(round(850 / args.dt))
    u1 = np.full((1, 2 * n + 1), 0.1)
    u41 = np.full((41, 2 * n + 1), 0.1)
    x1, x41 = sc.x0[None], np.tile(sc.x0, (41, 1))
    rows = [
        ("kernel, 1 flight", median_time(lambda: integrate(x1, 0.0, args.dt, n, u1, p), args.repeat)),
        ("kernel, batch of 41", median_time(lambda: integrate(x41, 0.0, args.dt, n, u41, p), args.repeat)),
        ("simulate(), 1 flight (PCHIP control, summary)",
         median_time(lambda: sg.simulate(af, controls[0], sc, dt=args.dt).summary(), args.repeat)),
        ("simulate_batch(), 41 flights (PCHIP controls)",
         median_time(lambda: sg.simulate_batch(af, controls, sc, dt=args.dt), args.repeat)),
    ]
    print(f"850 s flights, RK4 dt = {args.dt} s ({n} steps), {args.repeat} repeats, median wall time")
    for name, t in rows:
        print(f"  {name:48s} {t * 1e3:8.2f} ms")
    one, batch = rows[0][1], rows[1][1]
    print(f"  batch/one ratio (kernel): {batch / one:.1f}x   "
          f"(target: one <= 20 ms: {'met' if one <= 0.02 else 'NOT met'}; "
          f"batch <= 3 x 20 ms = 60 ms: {'met' if batch <= 0.06 else 'NOT met'}; "
          f"batch <= 3 x measured one: {'met' if batch <= 3 * one else 'NOT met'})")


if __name__ == "__main__":
    main()
