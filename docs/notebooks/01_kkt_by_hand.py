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

# %%
import math
import sqpglide as sg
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
