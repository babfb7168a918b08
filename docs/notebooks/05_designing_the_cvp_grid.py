# %% [markdown]
# # Designing the CVP grid
#
# Uniform nodes (Eqs. 4.46-4.47) and exponential nodes (4.48-4.51) with spacing factor chi:
# the effect of chi, N and t_m (Figs. 4.21-4.23), and PCHIP vs a cubic spline on box-constrained
# nodal values (Fig. 4.24).

# %% [markdown]
# ## What this notebook teaches
#
# This notebook teaches how the CVP node grid is built (uniform, Eqs. 4.46-4.47; exponential, Eqs. 4.48-4.51) and why
# the controls are PCHIP (Eqs. 4.52-4.57): nodes where the release transient needs them, and an
# interpolant that stays in the elevator's box.

# %%
import numpy as np
import matplotlib.pyplot as plt
from scipy.interpolate import CubicSpline
from sqpglide.cvp import exponential_grid, uniform_grid
from sqpglide.cvp.interpolation import interpolate

fig, ax = plt.subplots(1, 3, figsize=(13, 3.5))
for chi in (10, 53.1, 108, 400):
    ax[0].plot(exponential_grid(0, 850, 20, chi), np.full(20, chi), "|", ms=12, label=f"chi={chi}")
ax[0].set_yscale("log"); ax[0].set_title("effect of chi (N=20, Fig. 4.21)")
for N in (10, 15, 20):
    ax[1].plot(exponential_grid(0, 850, N, 53.1), np.full(N, N), "|", ms=12)
ax[1].set_title("effect of N (chi=53.1, Fig. 4.22)")
for tm in (400, 850, 1200):
    ax[2].plot(exponential_grid(0, tm, 15, 56), np.full(15, tm), "|", ms=12)
ax[2].set_title("effect of t_m (Fig. 4.23)")
fig.tight_layout()
print(
    "first interval (s), N=20:",
    {chi: round(exponential_grid(0, 850, 20, chi)[1], 2) for chi in (10, 53.1, 108, 400)},
)
print("uniform N=20 spacing:", round(uniform_grid(0, 850, 20)[1], 2), "s")

# %% [markdown]
# Nodal values inside the elevator box [0, 6] deg: PCHIP stays inside, a cubic spline overshoots.

# %%
t = exponential_grid(0, 850, 10, 108)
u = np.array([0, 6, 6, 1, 0, 5, 6, 6, 2, 6.0])
tq = np.linspace(0, 850, 3000)
p = interpolate(t, u, tq, "pchip")
s = CubicSpline(t, u)(tq)
fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(tq, p, label="PCHIP"); ax.plot(tq, s, label="cubic spline"); ax.plot(t, u, "ko")
ax.axhline(0, color="k", ls="--"); ax.axhline(6, color="k", ls="--"); ax.legend(); ax.set_xscale("symlog")
print(f"PCHIP range [{p.min():.3f}, {p.max():.3f}], spline range [{s.min():.3f}, {s.max():.3f}]")
assert p.min() >= -1e-12 and p.max() <= 6 + 1e-12 and (s.min() < 0 or s.max() > 6)

# %% [markdown]
# ## What to look at
#
# * a larger chi packs the nodes into the first seconds, where the short period lives;
# * PCHIP never leaves [0, 6] deg; the cubic spline overshoots on both sides.

# %% [markdown]
# ## Exercises
#
# 1. Find the chi whose first interval is 1 s for N = 20. Compare with `studies/transient_feasibility.py`.
# 2. Replace PCHIP by `"pchip_smooth"`: where does it differ, and why does the SQP prefer it near kinks?
# 3. How many nodes does a uniform grid need for the same first interval as chi = 400, N = 20?
