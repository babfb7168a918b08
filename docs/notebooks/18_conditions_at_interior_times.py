# %% [markdown]
# # Conditions at interior times: flying through waypoints
#
# Boundary conditions fix the state at the ends of the flight. Many problems also ask something of
# the state at given instants in between: a waypoint to pass, a measurement to match, a bound that
# holds at one time only. `sg.OCP` states them as `InteriorConstraint`s on the states at its
# `interior_times`. Both transcriptions make each such time a mesh point (collocation) or a shooting
# node (CVP), so the state there is a variable of the NLP and the condition one more row.

# %% [markdown]
# ## What this notebook teaches
#
# How a condition at an interior time is stated and solved; what it does to the optimality
# conditions (Pontryagin: the costate jumps there, by the condition's multiplier); and how an
# inequality at an interior time becomes active or not, as a path constraint does on an arc.

# %%
import matplotlib.pyplot as plt
import numpy as np

import sqpglide as sg
from sqpglide.problems.waypoints import TIMES, VALUES, waypoints_ocp, waypoints_optimum

ocp = sg.OCP(dynamics=lambda x, u, t: np.stack([x[..., 1], u[..., 0]], axis=-1), x0=[0.0, 0.0],
             final_time=2.0, u_lower=[-100.0], u_upper=[100.0], objective=lambda xf, tf: 0.0,
             running_cost=lambda x, u, t: u[..., 0] ** 2,
             boundary=[sg.BoundaryConstraint("end", lambda x0, xf, tf: xf - np.array([0.2, 0.0]))],
             interior_times=TIMES,
             interior=[sg.InteriorConstraint("waypoints", lambda X: X[:, 0], lower=VALUES, upper=VALUES)])
col = sg.solve_collocation(ocp)
cvp = sg.solve_cvp(ocp, 21)
ref = waypoints_optimum("eq")
print(f"collocation {col.objective:.10f} (converged {col.converged}, verified {col.verified})")
print(f"CVP         {cvp.objective:.10f} (certificate {cvp.nlp.certificate})")
print(f"spline      {ref['objective']:.10f}")

# %% [markdown]
# The double integrator x'' = u from rest at 0 to rest at 0.2 in 2 s, through x(0.7) = 1 and
# x(1.4) = -0.3, spending the least energy, the integral of u^2. By Holladay's theorem the answer
# is the clamped cubic spline through the five points: SciPy's spline is an independent reference.
#
# ## The control is continuous, the costate of x is not
#
# Pontryagin's principle with a condition on x(t_j): the Hamiltonian is u^2 + lambda_x v +
# lambda_v u, so u = -lambda_v / 2, and lambda_x' = 0, lambda_v' = -lambda_x. At t_j the condition
# adds its multiplier to lambda_x, which jumps; lambda_v only changes its slope. So u is
# continuous and piecewise linear, with a kink at each waypoint: x is a cubic on each piece,
# twice continuously differentiable.

# %%
t = np.linspace(0.0, 2.0, 801)
fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
ax[0].plot(t, col.state(t)[:, 0], label="collocation")
ax[0].plot(t, ref["spline"](t), "k--", lw=1, label="clamped spline")
ax[0].plot(TIMES, VALUES, "ro", label="waypoints")
ax[0].set_xlabel("t"); ax[0].set_ylabel("x"); ax[0].legend(fontsize=8)
ax[1].plot(t, col.control(t)[:, 0], label="u, collocation")
ax[1].plot(t, cvp.control(t)[:, 0], ":", label="u, CVP (linear, the t_j among its nodes)")
ax[1].plot(t, ref["spline"](t, 2), "k--", lw=1, label="x'' of the spline")
for tj in TIMES:
    ax[1].axvline(tj, color="0.8", lw=0.8)
ax[1].set_xlabel("t"); ax[1].legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Inequalities at interior times
#
# With `lower=VALUES, upper=inf` the flight must stay *above* the waypoints at those instants. The
# unconstrained minimum-energy flight to the end (a single cubic) passes far below the first
# waypoint, so that one becomes active; the second is then met with room to spare, and the optimum
# is the spline through the first waypoint alone. Below the waypoints it is the other way round.

# %%
for side in ("above", "below"):
    res = sg.solve_collocation(waypoints_ocp(side))
    best = waypoints_optimum(side)
    x = res.state(np.asarray(TIMES))[:, 0]
    print(f"{side}: energy {res.objective:.8f} (spline through waypoints {best['active']}: "
          f"{best['objective']:.8f}); x(t_j) = {np.round(x, 6).tolist()} against {list(VALUES)}")

# %% [markdown]
# ## Exercises
#
# 1. Move the second waypoint (change `VALUES`) until both are active from above. How does the
#    energy change, and which multiplier does the collocation's result carry for each row?
# 2. Put the waypoints on the velocity (`X[:, 1]`). Which costate jumps now, and is u still
#    continuous?
# 3. Replace the conditions by an interior cost `interior_cost=lambda X: w * np.sum((X[:, 0] -
#    VALUES) ** 2)` and let w grow: the optimum approaches the spline, as a penalty approaches its
#    constraint.
