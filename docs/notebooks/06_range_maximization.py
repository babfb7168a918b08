# %% [markdown]
# # Range maximization end to end
#
# The SUGV range problem (Eqs. 4.38-4.45, Table 4.3 bounds) with the reconstructed reference
# airframe, solved by non-uniform CVP (multiple shooting, our SQP), then checked on a dense
# re-simulation. The full tables come from `sqpglide reproduce` (see docs/reproduction.md).

# %% [markdown]
# ## What this notebook teaches
#
# This notebook teaches the SUGV range problem end to end (Eqs. 4.29-4.45): the stop at the first crossing of h = 0,
# non-uniform CVP with our SQP, and the dense re-simulation that checks every optimum.

# %%
import os
import numpy as np
import sqpglide as sg
from sqpglide.cvp import make_grid
from sqpglide.cvp.solve import solve_cvp
from sqpglide.sugv.range_problem import range_ocp
from sqpglide.runs.figures import plot_runs

FAST = os.environ.get("SQPGLIDE_FAST") == "1"
ocp = range_ocp("reference", "thesis")
N = 10
nodes = make_grid("exponential", 0.0, 850.0, N)          # chi = 108 (Table 4.1)
res = solve_cvp(ocp, nodes, {"samples": "nodes", "sqp": {"maxiter": 60 if FAST else 600}}, u_guess=np.full(N, np.deg2rad(4.0)))
print(res.nlp.message, "| iterations", res.nlp.nit)
print(f"t_s = {res.t_s:.2f} s, glide range {-res.nlp.fun * ocp.objective_scale / 1e3:.3f} km")

# %% [markdown]
# The dense re-simulation (dt = 0.02 s) and the worst violation of each path constraint. With
# constraints imposed only at the nodes, the release transient violates them between nodes.

# %%
for name, v in res.verification["violations"].items():
    print(
        f"{name:6s} range [{v['min']:.4f}, {v['max']:.4f}] "
        f"{v['unit']}, worst violation {v['max_violation']:.4f}"
    )
traj = sg.simulate("reference", res.control, dt=0.02)
uncontrolled = sg.simulate("reference", np.deg2rad(6.0), dt=0.02)
paths = plot_runs({"max_de": uncontrolled, "nonuniform_N10": traj}, sg.get_scenario(), "nb_out")
paths

# %%
from IPython.display import Image, display
for path in paths[:3]:
    display(Image(filename=str(path)))

# %% [markdown]
# ## What to look at
#
# * the range and the stop time of the optimum against the uncontrolled flight;
# * the release transient in the first 30 s: with constraints only at the nodes, Q and LF leave
#   their bounds between nodes (the dense check says so).

# %% [markdown]
# ## Exercises
#
# 1. Solve with `samples="dense"` (constraints every step in the first 20 s): what does it cost in range?
# 2. Use N = 15: does the range change by more than a few metres?
# 3. Start from `u_guess=np.full(N, np.deg2rad(6.0))`: the same optimum?
