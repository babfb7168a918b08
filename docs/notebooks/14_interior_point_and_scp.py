# %% [markdown]
# # Two NLP solvers on one collocation mesh: the interior point and the SCP
#
# `sqpglide.solve_collocation` solves every mesh's NLP by an interior-point method by default
# (`nlp="ipm"`) and keeps the sparse SCP (`nlp="scp_sparse"`) as its fallback and as the SUGV range
# problem's solver. This notebook puts both on the first mesh of Goddard's rocket
# (`sqpglide.problems.goddard`), where they differ most, and reads their iteration records.

# %% [markdown]
# ## What this notebook teaches
#
# Why a trust-region SCP with a convexified Hessian crawls where the dynamics are strongly
# curved in one variable and linear in the control, and what an interior point with the exact
# Hessian does instead: the barrier parameter falling, full Newton steps near the optimum, a
# certificate at the optimum of the same NLP that IPOPT finds.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

from sqpglide import solve_collocation
from sqpglide.collocation.ipm import ipm
from sqpglide.collocation.scp_sparse import scp_sparse
from sqpglide.problems import goddard

FAST = os.environ.get("SQPGLIDE_FAST") == "1"


class Unsolved:
    """A 'solver' that hands back its start: the pipeline's first mesh and guess, unsolved."""
    def __init__(self, z):
        self.x, self.fun, self.success, self.nit = z, 0.0, False, 0


first = solve_collocation(goddard.goddard_ocp(), {"max_refinements": 0, "feasibility_refinements": 0}, solve=lambda tr, z: Unsolved(z), **goddard.GUESS)
tr, z0 = first.transcription, first.z
print(f"first mesh: {len(tr.degrees)} intervals, {sum(tr.degrees)} LG points, {tr.n_var} variables")

# %% [markdown]
# Both solvers from the same guess. The SCP is stopped after 100 subproblems in fast mode
# (its default limit on a mesh is 300, which it reaches here).

# %%
a = ipm(tr, z0)
b = scp_sparse(tr, z0, maxiter=100 if FAST else 300)
print(f"interior point: {a.message}; {a.nit} iterations, objective {a.fun:.8f}")
print(f"SCP:            {b.message}; {b.nit} accepted steps of {len(b.history)} subproblems, "
      f"objective {b.fun:.8f}")

# %% [markdown]
# The objective (the negative final altitude, scaled) and the violation per iteration, and the
# interior point's barrier parameter mu and step length.

# %%
fig, ax = plt.subplots(1, 3, figsize=(14, 3.8))
for res, name in ((a, "interior point"), (b, "SCP")):
    h = res.history
    ax[0].plot([r["f"] - a.fun + 1e-12 for r in h], label=name)
    ax[1].semilogy([max(r["cv"], 1e-16) for r in h], label=name)
ax[0].set_yscale("log")
ax[0].set_title("objective minus the interior point's optimum")
ax[1].set_title("constraint violation (inf-norm)")
ax[2].semilogy([r["mu"] for r in a.history], label="mu")
ax[2].semilogy([r["alpha"] for r in a.history], ".", label="step length")
ax[2].set_title("interior point: barrier and step")
for axis in ax:
    axis.set_xlabel("iteration")
    axis.legend(fontsize=8)
    axis.grid(alpha=0.3)
fig.tight_layout()

# %% [markdown]
# Where the SCP's steps go: its trust radius and the share of it the step used. The drag factor
# exp(500 (1 - h)) curves the defects strongly in the altitude, so steps of a few thousandths
# already break the model; one radius holds every column, the thrust included, to that.

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.semilogy([r["trust"] for r in b.history], label="trust radius")
ax.semilogy([max(r["step"], 1e-16) for r in b.history], ".", ms=3, label="step (inf-norm)")
ax.set_xlabel("subproblem")
ax.legend()
ax.grid(alpha=0.3)
fig.tight_layout()
radii = np.array([r["trust"] for r in b.history])
print(f"the SCP's trust radius: median {np.median(radii):.1e}, last {radii[-1]:.1e}")

# %% [markdown]
# The interior point's certificate: the KKT residuals with its multipliers, the bound
# multipliers included, and the violation.

# %%
print({k: f"{v:.1e}" for k, v in a.kkt.items()})

# %% [markdown]
# ## Exercises
#
# 1. Start the SCP with a smaller first radius (`scp_sparse(tr, z0, trust=1e-2)`): does the
#    radius it settles at change, and why not? (docs/ocp.md lists the SCP variants tried on
#    this problem and what they did over the whole refinement.)
# 2. Start the interior point with `mu_init=1e-6` (`ipm(tr, z0, mu_init=1e-6)`): more or fewer
#    iterations, and why does a cold start far from the optimum prefer a large barrier?
# 3. Run the whole refinement with both solvers, `solve_collocation(goddard.goddard_ocp(),
#    {"nlp": "scp_sparse"}, **goddard.GUESS)` and the default, and compare the meshes they end on
#    (`col.history`): which intervals does each refine, and where do the switches go?
