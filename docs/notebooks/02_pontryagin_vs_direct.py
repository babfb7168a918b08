# %% [markdown]
# # Pontryagin vs direct: the CSTR (thesis Sec. 4.1.1.2)
#
# States $x_1, x_2$ (temperature and concentration deviations), coolant control $0 \le u \le 1.2$,
# cost $J = \int_0^{0.8} (x_1^2 + x_2^2 + 0.1u^2)\,dt$, written as the augmented state $x_3$.
# Indirect: control vector iteration (Eq. 4.26) with forward states and backward co-states.
# Direct: CVP + our SQP on the same problem.

# %% [markdown]
# ## What this notebook teaches
#
# This notebook teaches the indirect method (Pontryagin's minimum principle, control vector iteration, Eqs. 4.15-4.26)
# against a direct one (CVP + SQP, Eqs. 4.46-4.57) on the CSTR of Sec. 4.1.1.2: the same optimum
# reached from the co-state equations and from a finite-dimensional NLP.

# %%
import os
import numpy as np
import matplotlib.pyplot as plt
from sqpglide.problems import cstr_ocp
from sqpglide.problems.pontryagin import control_vector_iteration
from sqpglide.cvp import uniform_grid
from sqpglide.cvp.solve import solve_cvp

FAST = os.environ.get("SQPGLIDE_FAST") == "1"
ocp = cstr_ocp()
cvi = control_vector_iteration(ocp, n_grid=81 if FAST else 201, W=0.5, tol=1e-5 if FAST else 1e-6)
print(f"CVI: J = {cvi.cost:.6f} after {cvi.iterations} iterations (converged: {cvi.converged})")

# %%
direct = solve_cvp(ocp, uniform_grid(0, 0.8, 21), {"kind": "linear", "qp_solver": "osqp", "dt_max": 0.01, "sample_dt": 0.01})
J_direct = direct.nlp.fun * ocp.objective_scale
print(f"CVP + SQP (21 nodes, linear): J = {J_direct:.6f}, {direct.nlp.message}")
print(f"relative difference {abs(J_direct - cvi.cost) / cvi.cost:.2e}")

# %% [markdown]
# Figures like Figs. 4.10-4.13: states, co-states, the Hamiltonian (constant along the optimum of an
# autonomous problem) and the optimal control.

# %%
fig, ax = plt.subplots(2, 2, figsize=(10, 6))
ax[0, 0].plot(cvi.t, cvi.x[:, 0], label="x1")
ax[0, 0].plot(cvi.t, cvi.x[:, 1], label="x2")
ax[0, 0].legend()
ax[0, 0].set_title("states")
ax[0, 1].plot(cvi.t, cvi.costate[:, 0], label="lambda1")
ax[0, 1].plot(cvi.t, cvi.costate[:, 1], label="lambda2")
ax[0, 1].legend()
ax[0, 1].set_title("co-states")
ax[1, 0].plot(cvi.t, cvi.hamiltonian); ax[1, 0].set_title("Hamiltonian")
ax[1, 1].plot(cvi.t, cvi.u[:, 0], label="CVI")
ax[1, 1].plot(direct.verification["t"], direct.verification["u"][:, 0], "--", label="CVP")
ax[1, 1].legend(); ax[1, 1].set_title("control")
for a in ax.flat:
    a.set_xlabel("t")
fig.tight_layout()
print("Hamiltonian spread", np.ptp(cvi.hamiltonian))

# %% [markdown]
# ## What to look at
#
# * the Hamiltonian is (nearly) constant along the optimum: the problem is autonomous;
# * the co-states end at zero: the terminal cost has no state term (transversality);
# * the CVP control follows the CVI control; the gap in J is the discretization of 21 nodes.

# %% [markdown]
# ## Exercises
#
# 1. Halve the CVI weight `W`. Does it converge in fewer iterations, or does it oscillate?
# 2. Solve the CVP on 11 and 41 nodes: how does the gap in J to CVI shrink with the node count?
# 3. Raise the control weight 0.1 to 1.0 in the cost (write your own `OCP`): what happens to the control's saturation?
