# %% [markdown]
# # Comparing Hessian choices and QP backends on one NLP
#
# The SQP's two exchangeable parts: the approximation of the Hessian of the Lagrangian
# (`options={"hessian": ...}`) and the QP backend (`qp_solver=...`). This notebook solves one CVP
# NLP of the range problem with several of each and compares iterations, wall time and optimum.
# The full matrix over every installed backend and every Hessian is a shipped sweep:
# `sqpglide sweep sqpglide/data/sweeps/solver_matrix.toml --out results/solver_matrix`.

# %% [markdown]
# ## What this notebook teaches
#
# What the Hessian choice buys on a multiple-shooting NLP (dense BFGS against the partitioned
# update over the shooting intervals of Griewank and Toint, Appendix A.1's quasi-Newton step),
# that the QP backend changes the cost of an iteration but not the iterates (every answer is
# checked to the same tolerance), and how to read such a comparison as a table and a figure.

# %%
import os
import time

import matplotlib.pyplot as plt
import numpy as np

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.sugv.range_problem import range_ocp

FAST = os.environ.get("SQPGLIDE_FAST") == "1"
ocp = range_ocp("reference", "thesis")
N = 10
nodes = make_grid("exponential", 0.0, 850.0, N)
hessians = ["partitioned-sr1", "bfgs"] if FAST else ["partitioned-sr1", "partitioned-bfgs", "block-bfgs", "bfgs"]
backends = ["clarabel", "daqp"]
rows = []
for hessian in hessians:
    for backend in backends:
        t0 = time.perf_counter()
        r = sg.solve_cvp(ocp, nodes, {"samples": "nodes", "qp_solver": backend, "sqp": {"hessian": hessian, "maxiter": 400}}, u_guess=np.full(N, np.deg2rad(4.0)))
        rows.append({"hessian": hessian, "qp": backend, "iterations": r.nlp.nit, "nfev": r.nlp.nfev,
                     "wall_s": time.perf_counter() - t0, "R_g_km": -r.objective / 1e3,
                     "certificate": r.nlp.certificate})
print(f"{'hessian':17s} {'QP':9s} {'iter':>5s} {'nfev':>6s} {'wall (s)':>9s} {'R_g (km)':>10s}  certificate")
for r in rows:
    print(f"{r['hessian']:17s} {r['qp']:9s} {r['iterations']:5d} {r['nfev']:6d} {r['wall_s']:9.2f} "
          f"{r['R_g_km']:10.4f}  {r['certificate']}")

# %%
fig, ax = plt.subplots(1, 2, figsize=(12, 3.8))
labels = [f"{r['hessian']}\n{r['qp']}" for r in rows]
ax[0].bar(labels, [r["iterations"] for r in rows], color=["C0" if r["certificate"] else "C3" for r in rows])
ax[0].set_title("SQP iterations (red: no certificate)")
ax[1].bar(labels, [r["wall_s"] for r in rows])
ax[1].set_title("wall time (s)")
for a in ax:
    a.tick_params(axis="x", labelsize=7)
fig.tight_layout()
certified = [r["R_g_km"] for r in rows if r["certificate"]]
print(f"certified optima agree to {1e3 * (max(certified) - min(certified)):.2f} m")

# %% [markdown]
# ## What to look at
#
# * for a given Hessian the two backends take nearly the same iterations: their QP answers meet
#   one tolerance of our check, but differ within it, so the iterates drift apart by rounding and
#   may end on different local optima (the shipped solver-matrix sweep over N = 20 ends on two,
#   119.3400 and 119.3372 km, depending on the pair); a run without a certificate is marked;
# * the partitioned update needs far fewer iterations than dense BFGS: each shooting interval's
#   curvature is learned from that interval's own gradient differences;
# * the certified optima of this N = 10 NLP agree to the metre whichever pair found them.
#
# ## Exercises
#
# 1. Add `"fd"` (finite-difference Hessians at every point): fewer iterations, but at what cost
#    per iteration?
# 2. Add the backend `"osqp"`: what does its first-order method do to the QP time, and does our
#    check ask for retries (see `history[i]["qp_status"]`)?
# 3. Run the shipped solver-matrix sweep and read its heat table (`fig_solver_matrix.png`).
