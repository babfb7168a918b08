# %% [markdown]
# # Why PCHIP kinks stall an SQP, and what the nonsmooth certificate says
#
# PCHIP (Eq. 4.52) picks each nodal slope by the signs of the neighbouring secants (Eqs. 4.53-4.57):
# where two nodal values are equal the slope formula switches. The interpolant stays smooth in
# time, but it is only *piecewise* smooth in the nodal values, and so is the CVP's NLP.

# %% [markdown]
# ## What this notebook teaches
#
# Why a smooth SQP stalls on a kink of a piecewise-smooth NLP, how `sqpglide` solves the CVP
# NLP piece by piece (`sqpglide.cvp.pieces.solve_on_pieces`), and what the nonsmooth certificate
# checks: the KKT conditions on the piece, plus a one-sided test across its boundary
# (`sqpglide.sqp.nonsmooth`) that no direction into the neighbouring piece decreases the Lagrangian.

# %%
import matplotlib.pyplot as plt
import numpy as np

import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.cvp.interpolation import interpolate
from sqpglide.sugv.range_problem import range_ocp

# %% [markdown]
# The interpolant's value at a fixed time as one nodal value passes its neighbour: its slope in
# the nodal value jumps where the secants change sign.

# %%
t_nodes = np.array([0.0, 1.0, 2.0, 3.0])
values = np.linspace(0.5, 1.5, 401)                    # node 2 passes node 1 (= 1.0)
at = np.array([1.5])
u = np.array([interpolate(t_nodes, np.array([0.0, 1.0, v, 0.0]), at, "pchip")[0] for v in values])
du = np.gradient(u, values)
fig, ax = plt.subplots(1, 2, figsize=(11, 3.5))
ax[0].plot(values, u)
ax[0].set_xlabel("nodal value u_2"); ax[0].set_ylabel("u(1.5)"); ax[0].set_title("PCHIP at t = 1.5")
ax[1].plot(values, du)
ax[1].axvline(1.0, color="r", lw=0.8)
ax[1].set_xlabel("nodal value u_2"); ax[1].set_title("d u(1.5) / d u_2: a jump at u_2 = u_1")
fig.tight_layout()
print(f"derivative just below the kink {du[values < 0.999][-1]:.3f}, just above {du[values > 1.001][0]:.3f}")

# %% [markdown]
# The uniform N = 10 range problem ends on such a kink: the solve on pieces reports the pieces
# it visited and a `nonsmooth` certificate.

# %%
ocp = range_ocp("reference", "thesis")
res = sg.solve_cvp(ocp, make_grid("uniform", 0.0, 850.0, 10, None), {"samples": "nodes"}, u_guess=np.full(10, np.deg2rad(4.0)))
print("certificate:", res.nlp.certificate, "| pieces visited:", res.nlp.pieces)
ns = res.nlp.nonsmooth
if ns is not None:
    print("rows on the piece boundary (control, row):", ns["on_boundary"])
    for row in ns["rows"]:
        print(f"  one-sided test: worst directional derivative {row['worst']:+.2e}, passes {row['passes']}")
U = np.rad2deg(res.U[:, 0])
print("nodal elevator (deg):", np.round(U, 4))
print("smallest gap between neighbouring nodal values (deg):", f"{np.min(np.abs(np.diff(U))):.2e}")

# %%
fig, ax = plt.subplots(figsize=(8, 3.5))
t = np.linspace(0, res.t_f, 2000)
ax.plot(t, np.rad2deg(np.asarray(res.control(t)).reshape(t.size, -1)[:, 0]))
ax.plot(res.nodes, U, "ko")
ax.set_xlabel("t (s)"); ax.set_ylabel("elevator (deg)"); ax.set_title("the certified control and its nodes")
fig.tight_layout()

# %% [markdown]
# ## What to look at
#
# * the derivative of the interpolant in a nodal value jumps where that value meets its
#   neighbour: a gradient-based SQP that steps across it sees the model change under it, and its
#   line search cuts the steps to nothing;
# * on the certified point two neighbouring nodal values are equal (the gap printed is at
#   rounding level): the optimum sits on the kink, not beside it;
# * the one-sided test is what makes such a point a certified optimum: on every row of the piece
#   boundary, no direction into the other piece decreases the Lagrangian.
#
# ## Exercises
#
# 1. Solve with `kind="pchip_smooth"` (the slope formulas blended smoothly): is the optimum the
#    same to the metre, and which certificate does it get?
# 2. Solve with `kind="linear"`: where are its kinks, and why does the optimum move?
# 3. Take the certified point and move the two equal nodal values apart by 1e-4 deg in each
#    direction: does the objective rise on both sides?
