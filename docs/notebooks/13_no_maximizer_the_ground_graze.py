# %% [markdown]
# # When a problem has no maximizer: the ground graze of uniform N = 20
#
# The thesis' range problem stops the flight at the *first* crossing of h = 0 (Eqs. 4.31-4.33).
# A flight that touches the ground and levels off ends at the touch; one a hair higher flies on.
# On the uniform N = 20 grid the SQP runs into exactly that (docs/reproduction.md, "the graze").

# %% [markdown]
# ## What this notebook teaches
#
# That an optimal control problem may have a supremum and no maximizer: the first-crossing stop
# makes the set of feasible flights open at a touch of the ground, the range jumps there, and a
# local method ends uncertified next to the touch. How to diagnose it: fly the control again
# without the stop, find the dip, and raise the release by millimetres.

# %%
import matplotlib.pyplot as plt
import numpy as np

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.sugv.model import params as P
from sqpglide.sugv.range_problem import range_ocp

af, sc = sg.get_airframe("reference"), sg.get_scenario("thesis")
ocp = range_ocp(af, sc)
res = sg.solve_cvp(ocp, make_grid("uniform", 0.0, sc.t_max, 20, None), {"samples": "nodes", "sqp": {"maxiter": 600}}, u_guess=np.full(20, np.deg2rad(4.0)))
print(f"certificate {res.nlp.certificate}, {res.nlp.nit} iterations: {res.nlp.message}")
print(f"the NLP's stop {res.t_s:.2f} s; the dense re-simulation stops at {res.verification['t_f']:.2f} s")

# %% [markdown]
# The same control flown with the dense integrator and no stop: the lowest altitude on the way.

# %%
free = sg.simulate(af, res.control, sc, dt=0.005, stop_on_ground=False)
h, t = free.x[:, P.H], free.t
first = int(np.argmax(h < 0.0)) if np.any(h < 0.0) else None
fig, ax = plt.subplots(1, 2, figsize=(12, 3.6))
ax[0].plot(t, h / 1e3)
ax[0].set_xlabel("t (s)"); ax[0].set_ylabel("h (km)"); ax[0].set_title("the whole flight, no stop")
if first is not None:
    w = (t > t[first] - 40) & (t < t[first] + 40)
    ax[1].plot(t[w], h[w] * 1e3)
    ax[1].axhline(0.0, color="r", lw=0.8)
    ax[1].set_title("around the first touch (mm)")
    ax[1].set_xlabel("t (s)")
fig.tight_layout()
if first is not None:
    print(f"first below h = 0 at {t[first]:.2f} s, lowest {1e3 * h[first:].min():.1f} mm after it")

# %% [markdown]
# The dive and the pull-up: the load factor between the last node before the dip and 10 s after
# it, where the node-sampled NLP checks nothing.

# %%
if first is not None:
    before = res.nodes[res.nodes < t[first]].max()
    span = (t >= before) & (t <= t[first] + 10.0)
    print(f"load factor up to {free.LF[span].max():.4f} between {before:.1f} s and {t[first] + 10.0:.1f} s "
          f"(bound LF_max = {sc.LF_max})")

# %% [markdown]
# Raised by a few millimetres at the release, the same control clears the touch and flies on:
# the range is discontinuous there.

# %%
for raised_mm in (0.0, 2.0, 5.0, 10.0):
    x0 = sc.x0.copy()
    x0[P.H] += raised_mm * 1e-3
    tr = sg.simulate(af, res.control, sc, dt=0.005, x0=x0)
    print(f"release raised {raised_mm:4.0f} mm: stop {tr.t[-1]:7.2f} s, R_g {tr.x[-1, P.ALEPH] / 1e3:8.4f} km")

# %% [markdown]
# ## What to look at
#
# * the free flight dips to (or just below) h = 0 long before the end and climbs again: the
#   first-crossing stop ends it there;
# * a release a few millimetres higher clears the dip and flies kilometres further: the range, as
#   a function of the control, jumps at the touch, so no control attains the supremum;
# * the SQP's message: the graze watch (`sqpglide.cvp.graze.GrazeWatch`) saw the stop function's
#   interior minimum fall to millimetres and stopped the run early, uncertified;
# * the load factor of the pull-up after the dip: it exceeds LF_max between two nodes, where the
#   node-sampled NLP does not look, which is why the touch can pay;
# * the closure of the problem, h(t) >= 0 on the whole flight with h(t_f) = 0
#   (`range_ocp(formulation="ground_arc")`, the `ground_arc` run of `sqpglide reproduce`), has a
#   maximizer again, and its optimum is the supremum of the thesis' problem.
#
# ## Exercises
#
# 1. Solve the same problem on the exponential grid (`make_grid("exponential", ...)`): does its
#    optimum come near the ground before the end?
# 2. Solve the closure, `range_ocp(af, sc, formulation="ground_arc")`, by collocation
#    (`sg.solve_collocation`): does its flight come near the ground before the end?
# 3. Why does a finer RK4 step in the NLP (`dt_max`) move where the SQP's last point lies?
