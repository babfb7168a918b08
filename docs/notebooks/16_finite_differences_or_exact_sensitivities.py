# %% [markdown]
# # Finite differences or exact sensitivities: what an SQP run sees
#
# The CVP's Jacobian is, by default, forward differences of the batched RK4 (the thesis' choice):
# every variable re-integrates the intervals it acts on, and each row is differenced. With
# `sensitivities="exact"` it is the derivative of the RK4 recursion itself (the tangent RK4,
# the stop by the implicit function theorem on the Hermite crossing). Here both on the range
# problem: how far each is from the derivative, what each costs, and what an SQP run does with
# each.

# %% [markdown]
# ## What this notebook teaches
#
# How large the error of forward differences is on a shooting NLP (and where it comes from:
# the step against the rounding of long integrations), how to check a Jacobian against central
# differences row by row, and how to tell apart what a run does because of its derivatives from
# what it does because of the problem (a PCHIP kink): hand the optimum of one to the other.

# %%
import os
import time

import matplotlib.pyplot as plt
import numpy as np

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.cvp.options import CVPOptions
from sqpglide.cvp.transcription import CVPTranscription
from sqpglide.sugv.range_problem import SUGV_CVP, range_ocp

FAST = os.environ.get("SQPGLIDE_FAST") == "1"
DEG = np.pi / 180
sc = sg.get_scenario("thesis")
ocp = range_ocp()
N = 10
nodes = make_grid("uniform", 0.0, sc.t_max, N)
opts = {**SUGV_CVP.as_dict(), "samples": "nodes"}
fd = CVPTranscription(ocp, nodes, CVPOptions.of(opts))
exact = CVPTranscription(ocp, nodes, CVPOptions.of({**opts, "sensitivities": "exact"}))
rng = np.random.default_rng(0)
z = fd.initial_guess((4.0 + rng.uniform(-1, 1, (N, 1))) * DEG)   # nodal values apart: no kink at z
print(exact.tangents.methods)

# %% [markdown]
# Every function of the range problem has its derivative written out (`analytic`), and the
# flight's tangent is the compiled tangent of the RK4 kernel. Now the reference: central
# differences of the NLP's functions, column by column, and the gap of each Jacobian to it,
# relative to each row's largest entry.

# %%
def stacked(tr, z):
    return np.vstack(tr.jacobian(z))


ref = fd.central_jacobian(z, 1e-6)     # two evaluations per variable
scale = np.maximum(np.abs(ref).max(axis=1), 1e-3 * np.abs(ref).max())
for name, tr in (("fd", fd), ("exact", exact)):
    t0 = time.perf_counter()
    A = stacked(tr, z + 1e-9)
    wall = time.perf_counter() - t0
    gap = np.abs(stacked(tr, z) - ref).max(axis=1) / scale
    print(f"{name:6s} worst row gap {gap.max():.1e}, median {np.median(gap):.1e}, one Jacobian {1e3 * wall:.1f} ms")

# %% [markdown]
# The forward differences lose about half the digits (a step of 1e-7 against states of 1e5);
# the exact Jacobian agrees with the central differences to their own error. Both cost about
# the same: the tangent RK4 integrates each interval once with its sensitivities, where the
# differences integrate it once per variable.
#
# ## What a run does with each
#
# The thesis run on this grid (PCHIP controls, constraints at the nodes, our SQP piece by
# piece), solved with each, and the finite-difference optimum handed to the exact run as its
# start.

# %%
base = {"samples": "nodes", "sqp": {"maxiter": 120 if FAST else 600}}
u0 = np.full(N, 4.0 * DEG)
runs = {kind: sg.solve_cvp(ocp, nodes, {**base, "sensitivities": kind}, u_guess=u0) for kind in ("fd", "exact")}
runs["exact from the fd optimum"] = sg.solve_cvp(ocp, nodes, {**base, "sensitivities": "exact"}, z0=runs["fd"].z)
for name, r in runs.items():
    print(f"{name:26s} R_g {-r.objective / 1e3:.5f} km, {r.certificate}, {r.nit} iterations, "
          f"stationarity {r.kkt['stationarity']:.1e}")

# %%
fig, ax = plt.subplots(figsize=(7, 4))
for name in ("fd", "exact"):
    ax.semilogy([h["stationarity"] for h in runs[name].history], label=name)
ax.set_xlabel("SQP iteration (over every PCHIP piece)")
ax.set_ylabel("scaled stationarity")
ax.legend()
ax.grid(alpha=0.3)
plt.show()

# %% [markdown]
# ## What to look at
#
# The two runs take different paths (a derivative that differs in the sixth digit is enough to
# choose other steps, and on PCHIP pieces other kinks), and end at the same optimum with the
# same certificate. Handed the finite-difference optimum, the exact run certifies it within a
# few iterations: near its end the finite-difference run was held by the kink, not by its
# derivatives. `python studies/cvp_sensitivities.py` makes the same comparison on all seven
# thesis runs and the closure; the [reproduction report](../reproduction.md) has its table.
#
# ## Exercises
#
# 1. Make the controls linear (`"kind": "linear"`): the NLP is smooth, every certificate a KKT one.
#    Do the two runs still part ways?
# 2. Move the start (`u0 = np.full(N, 3.0 * DEG)`): which of the two runs' paths changes more?
# 3. Give the transcription a larger forward-difference step (`CVPTranscription(..., fd_step=1e-5)`):
#    how does the gap to the central differences change, and why does it first shrink?
# 4. With exact sensitivities, give the SQP the Hessian of the Lagrangian by differences of the
#    element gradients (`"sqp": {"hessian": "fd", "convexify": "inertia"}`): how fast does the
#    stationarity fall once the working set is right, and what does each iteration cost?
