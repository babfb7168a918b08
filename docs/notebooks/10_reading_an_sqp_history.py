# %% [markdown]
# # Reading an SQP history
#
# Every run of `sqpglide.minimize` keeps a record per iteration (`result.history`, the fields of
# `sqpglide.sqp.history.IterationRecord`). This notebook reads the history of a CVP run of the
# range problem: the KKT residuals, the step lengths, the penalty and the QP time, and what each
# phase of the plot means.

# %% [markdown]
# ## What this notebook teaches
#
# How to read an SQP run from its history: the termination test of Appendix A.1 (scaled
# stationarity, feasibility, complementarity), the L1 merit and its penalty (Powell's rule), the
# Armijo line search with second-order corrections, the QP time per iteration, and the moves
# between PCHIP pieces (Eqs. 4.52-4.57) that a CVP run makes.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.sugv.range_problem import range_ocp

FAST = os.environ.get("SQPGLIDE_FAST") == "1"
ocp = range_ocp("reference", "thesis")
N = 10
res = sg.solve_cvp(ocp, make_grid("exponential", 0.0, 850.0, N), {"samples": "nodes"}, u_guess=np.full(N, np.deg2rad(4.0)))
h = res.nlp.history
print(res.nlp.message, "|", len(h), "iterations, certificate", res.nlp.certificate)
print("fields of a row:", sorted(h[0]))

# %% [markdown]
# The package's own picture of the run (`sqpglide.plot_sqp_history`): KKT residuals, line
# search, merit and penalty, QP time by backend; red lines where the run moved to a new PCHIP piece.

# %%
from IPython.display import display

display(sg.plot_sqp_history(h, title="non-uniform N = 10"))

# %% [markdown]
# The same quantities by hand, with the three phases marked: far from the solution the
# violation falls while the stationarity stalls (the merit trades them with its penalty); then
# full steps (alpha = 1) and a superlinear fall of the stationarity; at the end the
# certificate's test holds.

# %%
it = np.arange(len(h))
col = lambda key: np.array([r.get(key, np.nan) for r in h], dtype=float)
fig, ax = plt.subplots(1, 3, figsize=(14, 3.6))
ax[0].semilogy(it, np.maximum(col("stationarity"), 1e-16), label="stationarity")
ax[0].semilogy(it, np.maximum(col("cv"), 1e-16), label="violation")
ax[0].axhline(1e-6, color="k", ls=":", lw=0.8)
ax[0].set_title("KKT residuals (tolerance dotted)")
ax[1].semilogy(it, np.maximum(col("step"), 1e-8), ".", label="alpha")
ax[1].semilogy(it, np.maximum(col("penalty"), 1e-8), "-", label="penalty mu")
ax[1].set_title("step length and penalty")
ax[2].bar(it, col("qp_time") * 1e3)
ax[2].set_title("QP time per iteration (ms)")
for a in ax:
    a.set_xlabel("iteration")
    a.legend() if a is not ax[2] else None
fig.tight_layout()
full = np.flatnonzero(col("step") >= 0.999)
print(f"full steps from iteration {full[0] if full.size else '-'}; second-order corrections in "
      f"{int(np.sum(col('soc_rounds') > 0))} iterations; QP time {col('qp_time').sum():.2f} s in all")

# %% [markdown]
# ## What to look at
#
# * the violation falls in the first iterations while the stationarity stays high: the SQP first
#   finds the constraints (the stop h(t_s) = 0, the continuity of the shooting intervals);
# * the penalty follows the largest multiplier (Powell's rule) and settles once the active set does;
# * once the steps are full (alpha = 1) the stationarity falls by orders of magnitude per
#   iteration: the quasi-Newton matrix has learned the curvature along the active constraints;
# * the QP time is nearly constant: the QP's size is fixed by the node and sample counts.
#
# ## Exercises
#
# 1. Rerun with `options={"hessian": "bfgs"}`. Which phase lengthens, and why does a dense BFGS
#    matrix learn the curvature of 10 shooting intervals more slowly than a partitioned one?
# 2. Rerun with `options={"soc": False}`: where in the history do the step lengths now fall below 1?
# 3. Plot `kkt` against `merit - merit[-1]` (both columns of the history): do they fall together?
