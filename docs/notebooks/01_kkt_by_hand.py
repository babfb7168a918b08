# %% [markdown]
# # KKT by hand: the closed tank (thesis Sec. 4.1.1.1)
#
# A closed cylindrical tank of volume $V$ with least surface $A = 2\pi R(R+H)$.
# Lagrangian $\mathcal{L} = 2\pi R(R+H) + \lambda(\pi R^2 H - V)$ (Eq. 4.3):
#
# $\partial_R \mathcal{L} = 2\pi(R(2+\lambda H) + H) = 0,$
# $\partial_H \mathcal{L} = \pi R(2+\lambda R) = 0,\quad \pi R^2 H = V$
#
# The second gives $\lambda = -2/R$, then the first $H = 2R$, and the constraint
# $R^* = (V/2\pi)^{1/3}$, $H^* = (4V/\pi)^{1/3}$, $A^* = 6\pi R^{*2}$, $\lambda^* = -2/R^*$.
# (The thesis prints $A^* = 3(V/2\pi)^{0.67}$ and $\lambda^* = -1/(\pi R^*)$; the derivation above
# gives the values checked here.)

# %% [markdown]
# ## What this notebook teaches
#
# This notebook teaches the Karush-Kuhn-Tucker conditions of an equality-constrained problem solved by hand and by
# the SQP, and how to read the multiplier the SQP returns in the thesis' sign convention.
# Equations: the Lagrangian (4.3) and its stationarity conditions (Sec. 4.1.1.1).

# %%
import math
import sqpglide as sg
import matplotlib.pyplot as plt
from sqpglide.problems import tank

V = 1.0
R = (V / (2 * math.pi)) ** (1 / 3)
analytic = {"R": R, "H": (4 * V / math.pi) ** (1 / 3), "A": 6 * math.pi * R ** 2, "lambda": -2 / R}
analytic

# %% [markdown]
# The same problem through `sqpglide.minimize` (scipy's calling convention). Our multipliers satisfy
# $\nabla f = J^\top \lambda_{eq}$, so the thesis' $\lambda$ is $-\lambda_{eq}$.

# %%
p = tank(V)
res = sg.minimize(**p.kwargs(), options={"disp": True})
numeric = {"R": res.x[0], "H": res.x[1], "A": res.fun, "lambda": -res.multipliers["eq"][0]}
for k in analytic:
    print(f"{k:7s} analytic {analytic[k]: .8f}   sqpglide {numeric[k]: .8f}")
assert all(abs(numeric[k] - analytic[k]) < 1e-4 * max(1, abs(analytic[k])) for k in analytic)

# %% [markdown]
# The KKT residuals the solver reports at its last iterate:

# %%
res.kkt

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
it = [r["iter"] for r in res.history]
ax.semilogy(it, [max(r["stationarity"], 1e-16) for r in res.history], "o-", label="stationarity")
ax.semilogy(it, [max(r["cv"], 1e-16) for r in res.history], "s-", label="constraint violation")
ax.set_xlabel("SQP iteration"); ax.legend(); ax.set_title("the tank problem: KKT residuals")
fig.tight_layout()

# %% [markdown]
# ## What to look at
#
# * the analytic and numerical optimum agree to the SQP's tolerance, the multiplier included once
#   its sign is flipped (our convention: $\nabla f = J^\top \lambda_{eq}$);
# * the iteration table: the violation falls first, then the stationarity, as the SQP approaches the
#   optimum along the constraint.

# %% [markdown]
# ## Exercises
#
# 1. Double the volume $V$: how do $R^*$, $H^*$ and $\lambda^*$ scale? Check with the solver.
# 2. Replace the equality by $\pi R^2 H \ge V$. Why does the optimum not change, and what sign has the multiplier now?
# 3. Start the SQP from $R = H = 0.1$. How many iterations does it take, and which phase of the table grows?
