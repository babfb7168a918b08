# %% [markdown]
# # Anatomy of an SQP iteration
#
# A 2-D problem: minimize $(x_1-2)^2 + (x_2-1)^2$ subject to $x_1 - 2x_2 + 1 = 0$ and
# $1 - x_1^2/4 - x_2^2 \ge 0$ (Hock-Schittkowski 14), from the infeasible start (2, 2).
# Every iteration solves the QP of Appendix A.1, Eq. (2), then a line search on the L1 merit.

# %% [markdown]
# ## What this notebook teaches
#
# This notebook teaches what one SQP iteration does (Appendix A.1): the QP subproblem of Eq. (2), the L1 merit line
# search, the BFGS update with Powell's damping, and how `result.history` records each of them.

# %%
import numpy as np
import matplotlib.pyplot as plt
import sqpglide as sg
from sqpglide.problems import get

p = get("hs014")
xs = [np.array(p.x0)]
res = sg.minimize(**p.kwargs(), callback=lambda xk: xs.append(xk.copy()), options={"disp": True})
xs = np.array(xs)

# %% [markdown]
# Iterates over the contours of f, with the equality (line) and the inequality (ellipse):

# %%
g1, g2 = np.meshgrid(np.linspace(-1, 3, 200), np.linspace(-1, 2.5, 200))
fig, ax = plt.subplots(figsize=(6, 5))
ax.contour(g1, g2, (g1 - 2) ** 2 + (g2 - 1) ** 2, 25, cmap="Greys")
ax.contour(g1, g2, 1 - g1 ** 2 / 4 - g2 ** 2, [0], colors="C1")
ax.plot(g1[0], (g1[0] + 1) / 2, "C2")
ax.plot(xs[:, 0], xs[:, 1], "o-C0")
ax.set_xlim(-1, 3); ax.set_ylim(-1, 2.5)

# %% [markdown]
# What `result.history` records for every iteration: merit value, penalty, step length, BFGS
# damping factor (theta < 1: Powell's damping was needed), KKT residuals.

# %%
h = res.history
fig, ax = plt.subplots(1, 3, figsize=(12, 3.5))
it = [r["iter"] for r in h]
ax[0].semilogy(it, [max(r["stationarity"], 1e-16) for r in h], label="stationarity")
ax[0].semilogy(it, [max(r["cv"], 1e-16) for r in h], label="violation")
ax[0].legend(); ax[0].set_title("KKT residuals")
ax[1].plot(it, [r["merit"] for r in h], "o-"); ax[1].set_title("L1 merit")
ax[2].plot(it, [r["damping"] for r in h], "o-", label="BFGS theta")
ax[2].plot(it, [r["step"] for r in h], "s-", label="step alpha"); ax[2].legend()
fig.tight_layout()
[(r["iter"], round(r["penalty"], 3), r["active"], r["qp_status"]) for r in h]

# %% [markdown]
# ## What to look at
#
# * the first steps leave the infeasible start towards the constraints, then walk along them;
# * theta < 1 marks an iteration where Powell's damping kept the BFGS matrix positive definite;
# * a step length below 1 is the merit line search cutting a step the linearization oversold.

# %% [markdown]
# ## Exercises
#
# 1. Start from (-1, 2). Does the SQP reach the same point, and in how many iterations?
# 2. Run with `options={"hessian": "fd"}`: how do the iterations and the damping column change?
# 3. Turn the second-order correction off (`options={"soc": False}`): do the step lengths change?
