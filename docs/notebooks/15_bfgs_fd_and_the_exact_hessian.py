# %% [markdown]
# # BFGS, finite differences and the exact Hessian on one NLP
#
# `sqpglide.minimize` approximates the Hessian of the Lagrangian by BFGS unless told otherwise;
# given `hess`, the Hessian of the Lagrangian itself, it uses that, shifted by the smallest
# multiple of the identity that keeps the QP convex where it must (the inertia correction of
# Waechter and Biegler). Here the three on Hock-Schittkowski problem 71, and what each does to
# the last iterations.

# %% [markdown]
# ## What this notebook teaches
#
# How the Hessian changes the local convergence of an SQP: superlinear with BFGS, quadratic with
# the exact Hessian, and the price of finite differences; and how to read the shift the exact
# Hessian needed (`hessian_shift`) and the QP's convexification (`convexification`) per iteration.

# %%
import matplotlib.pyplot as plt
import numpy as np

import sqpglide as sg
from sqpglide.problems import get

p = get("hs071")


def hess(x, l_eq, l_ineq):
    """The Hessian of f - l_eq c_eq - l_ineq c_ineq (minimize's multiplier convention)."""
    s = 2 * x[0] + x[1] + x[2]
    Hf = np.array([[2 * x[3], x[3], x[3], s], [x[3], 0, 0, x[0]], [x[3], 0, 0, x[0]], [s, x[0], x[0], 0]])
    Hc = np.array([[0, x[2] * x[3], x[1] * x[3], x[1] * x[2]], [x[2] * x[3], 0, x[0] * x[3], x[0] * x[2]],
                   [x[1] * x[3], x[0] * x[3], 0, x[0] * x[1]], [x[1] * x[2], x[0] * x[2], x[0] * x[1], 0]])
    return Hf - l_ineq[0] * Hc - l_eq[0] * 2 * np.eye(4)


runs = {"BFGS": sg.minimize(**p.kwargs(), qp_solver="clarabel"),
        "finite differences": sg.minimize(**p.kwargs(), qp_solver="clarabel", options={"hessian": "fd"}),
        "exact": sg.minimize(**p.kwargs(), qp_solver="clarabel", hess=hess)}
for name, r in runs.items():
    print(f"{name:20s} {r.message[:40]:40s} {r.nit:3d} iterations, f = {r.fun:.8f} (published {p.f_opt})")

# %%
fig, ax = plt.subplots(figsize=(7, 4))
for name, r in runs.items():
    ax.semilogy([h["stationarity"] for h in r.history], "o-", label=name)
ax.set_xlabel("iteration")
ax.set_ylabel("scaled stationarity")
ax.legend()
ax.grid(alpha=0.3)
plt.show()

# %% [markdown]
# Near the optimum the exact Hessian squares the residual from one iteration to the next; BFGS
# only shrinks the ratio. The exact run's record says which QP Hessian each iteration used: the
# augmented form B + rho A'A where the Hessian reduced to the active constraints is positive
# definite, the shifted B + delta I where it is not.

# %%
for h in runs["exact"].history:
    print(h["iter"], f"{h['stationarity']:.1e}", h["convexification"], f"rho {h['rho_augmented']:.1e}",
          f"shift {h['hessian_shift']:.1e}")

# %% [markdown]
# ## Exercises
#
# 1. Give the exact Hessian `options={"convexify": "eigen"}`: every QP then takes the shifted
#    matrix. What happens to the last iterations, and why does the shift cost the quadratic rate?
# 2. `python studies/bench_nlp_scale.py` runs the same comparison on the hanging chain of COPS from
#    104 to 1604 variables: where do the iteration counts of BFGS and the exact Hessian part ways?
