# %% [markdown]
# # Stating your own optimal control problem
#
# `sqpglide.OCP` describes a problem once; `sqpglide.solve_collocation` (hp Legendre-Gauss
# collocation) and `sqpglide.solve_cvp` (control vector parameterization, multiple shooting)
# solve it and verify the answer by a dense re-simulation.  This notebook states the
# brachistochrone from scratch -- a free final time and conditions on the final state -- then
# adds a static parameter, and reads the results.  No scales are given: the solvers choose them
# along the initial guess.  The field reference is `docs/ocp.md`.

# %% [markdown]
# ## What this notebook teaches
#
# This notebook teaches how to state an optimal control problem of your own with `sqpglide.OCP` (a free final time,
# boundary conditions, a static parameter) and read the result contract both solvers return.

# %%
import numpy as np
import matplotlib.pyplot as plt
import sqpglide as sg

g = 9.80665


def dynamics(x, u, t):
    """Vectorized: x (..., 3) = (x, y, v), u (..., 1) = the path angle from the vertical."""
    v, theta = x[..., 2], u[..., 0]
    return np.stack([v * np.sin(theta), -v * np.cos(theta), g * np.cos(theta)], axis=-1)


ocp = sg.OCP(
    dynamics=dynamics,
    x0=[0.0, 10.0, 0.0],                       # start at rest at (0, 10)
    final_time=(0.5, 10.0),                    # t_f free in this interval
    u_lower=[0.0], u_upper=[np.pi],
    objective=lambda xf, tf: tf,               # minimize the descent time
    boundary=[sg.BoundaryConstraint("end", lambda x0, xf, tf: xf[:2] - [10.0, 5.0])],  # = 0
    state_names=("x", "y", "v"),
)

# %% [markdown]
# Collocation with its default mesh (10 intervals of 4 LG points, hp refinement) and the CVP on
# 21 nodes, which for a free final time are fractions of t_f.

# %%
col = sg.solve_collocation(ocp, u_guess=[1.0], t_guess=2.0)
cvp = sg.solve_cvp(ocp, 21, {"kind": "linear"}, u_guess=[1.0], t_guess=2.0)
from sqpglide.problems.brachistochrone import brachistochrone_time
T = brachistochrone_time()
for name, r in (("collocation", col), ("CVP", cvp)):
    print(f"{name:12s} t_f = {r.t_f:.8f}  (cycloid {T:.8f}, gap {abs(r.t_f - T) / T:.1e})  "
          f"converged {r.converged}, re-simulation agrees {r.verification['agrees']}")
print("scales chosen for the collocation:", col.transcription.ocp.x_scale, col.transcription.ocp.u_scale)

# %% [markdown]
# The result contract is the same for both: `objective` and `t_f` in the problem's units,
# `converged`, `kkt`, `multipliers` (the sign convention of `sqpglide.minimize`), and
# `verification`, the dense re-simulation with its own objective, final time and the worst
# violation of every path and boundary constraint.

# %%
v = col.verification
print({k: v[k] for k in ("objective", "t_f", "objective_gap", "t_f_gap", "agrees", "verified")})
print(v["violations"]["boundary:end"]["max_violation"])
t = np.linspace(0, col.t_f, 6)
print(np.round(np.degrees(col.control(t)[:, 0]), 2), "deg")

# %% [markdown]
# ## A static parameter
#
# With `p0` (and bounds) every function receives the parameters last.  Here the gravity is a
# design choice with a price: minimize t_f + 0.01 (g - 9.81)^2 over the path and g in [5, 15].
# A stronger g shortens the descent, its price holds it back.

# %%
def dynamics_p(x, u, t, p):
    v, theta = x[..., 2], u[..., 0]
    return np.stack([v * np.sin(theta), -v * np.cos(theta), p[..., 0] * np.cos(theta)], axis=-1)


ocp_p = sg.OCP(dynamics=dynamics_p, x0=[0.0, 10.0, 0.0], final_time=(0.5, 10.0), u_lower=[0.0],
               u_upper=[np.pi], objective=lambda xf, tf, p: tf + 0.01 * (p[0] - 9.81) ** 2,
               boundary=[sg.BoundaryConstraint("end", lambda x0, xf, tf, p: xf[:2] - [10.0, 5.0])],
               p0=[9.81], p_lower=[5.0], p_upper=[15.0], parameter_names=("g",))
res = sg.solve_collocation(ocp_p, u_guess=[1.0], t_guess=2.0)
# t_f = T0 sqrt(9.80665 / g): the optimum balances -T0 sqrt(9.80665)/(2 g^1.5) + 0.02 (g - 9.81) = 0
print("g =", res.parameters, " t_f =", res.t_f, " converged:", res.converged)
gp = res.parameters[0]
dJ = -T * np.sqrt(g) / (2 * gp ** 1.5) + 0.02 * (gp - 9.81)
print(f"dJ/dg at the optimum: {dJ:.1e};  t_f against T sqrt(g0 / g): {res.t_f - T * np.sqrt(g / gp):.1e}")
assert res.converged and abs(dJ) < 1e-4

# %%
tt = np.linspace(0, col.t_f, 200)
X = col.state(tt)
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.plot(X[:, 0], X[:, 1], label="collocation")
ax.plot(cvp.verification["X"][:, 0], cvp.verification["X"][:, 1], "--", label="CVP (re-simulated)")
ax.set_xlabel("x (m)"); ax.set_ylabel("y (m)"); ax.legend(); ax.set_title("the brachistochrone")
fig.tight_layout()

# %% [markdown]
# ## What to look at
#
# * both solvers reach the cycloid's time; `converged` and the re-simulation's `agrees` say the
#   optimum was certified and checked independently;
# * the static parameter's optimum makes dJ/dg vanish: the first-order condition holds.

# %% [markdown]
# ## Exercises
#
# 1. Move the end point to (10, 2): how does the optimal time change, and does the path dip below y = 2?
# 2. Add a path constraint y >= 4 (`sg.PathConstraint`): which solver handles it with fewer iterations?
# 3. Make the start height a free initial state (`x0_lower`, `x0_upper`) with a price on it.
