# %% [markdown]
# # Collocation vs CVP (on the CSTR)
#
# Three direct and one indirect solution of the same problem (thesis Sec. 4.1.1.2):
#
# * CVP: nodal controls, multiple shooting, our SQP;
# * Legendre-Gauss collocation (Appendix A.2, Eqs. 7-14): states and controls at the LG points,
#   dynamics as defect constraints, solved by our dense SQP, by sequential convex programming
#   with a cvxpy subproblem built once with Parameters (BFGS curvature), and by the sparse SCP
#   (structured Jacobians, block Hessian of the Lagrangian, sparse QP) that `sqpglide reproduce`
#   uses for the SUGV comparison of Tables 4.6-4.7;
# * control vector iteration (Pontryagin, Eq. 4.26).
#
# On this strongly nonlinear problem the cvxpy SCP with BFGS curvature progresses far more slowly
# than the SQP; its status is printed below rather than hidden. With the exact block Hessian the
# sparse SCP converges in a few dozen iterations.

# %% [markdown]
# ## What this notebook teaches
#
# This notebook teaches direct collocation (Legendre-Gauss, Appendix A.2, Eqs. 7-14) against CVP and against the
# indirect solution on the CSTR, the solvers of a collocation NLP (dense SQP, cvxpy SCP, sparse
# SCP), and why path constraints need check points between the LG points.

# %%
import os
import time
import numpy as np
import matplotlib.pyplot as plt
import sqpglide as sg
from sqpglide.problems import cstr_ocp
from sqpglide.collocation import LGTranscription
from sqpglide.collocation.cvxpy_scp import scp
from sqpglide.cvp import uniform_grid
from sqpglide.cvp.solve import solve_cvp
from sqpglide.problems.pontryagin import control_vector_iteration

FAST = os.environ.get("SQPGLIDE_FAST") == "1"
ocp = cstr_ocp()
rows = []

t0 = time.perf_counter()
cvp = solve_cvp(ocp, uniform_grid(0, 0.8, 21), {"kind": "linear", "qp_solver": "osqp", "dt_max": 0.01, "sample_dt": 0.01})
rows.append(("CVP 21 nodes + SQP", cvp.nlp.fun * ocp.objective_scale, time.perf_counter() - t0))

mesh = np.linspace(0, 1, 5)
lg = LGTranscription(ocp, mesh, 5)
z0 = lg.initial_guess(u_const=[0.5])
t0 = time.perf_counter()
r_sqp = sg.minimize(**lg.nlp(), x0=z0, options={"maxiter": 300})
rows.append(("LG 4x5 + SQP", r_sqp.fun * ocp.objective_scale, time.perf_counter() - t0))
t0 = time.perf_counter()
r_scp = scp(lg, z0, maxiter=40 if FAST else 200)
rows.append(("LG 4x5 + SCP (cvxpy)", r_scp.fun * ocp.objective_scale, time.perf_counter() - t0))
print("SCP:", r_scp.message, "after", r_scp.nit, "accepted steps")
from sqpglide.collocation.scp_sparse import scp_sparse
t0 = time.perf_counter()
r_sp = scp_sparse(lg, z0)
rows.append(("LG 4x5 + sparse SCP", r_sp.fun * ocp.objective_scale, time.perf_counter() - t0))
print("sparse SCP:", r_sp.message, "after", r_sp.nit, "accepted steps; KKT", r_sp.kkt)

t0 = time.perf_counter()
cvi = control_vector_iteration(ocp, n_grid=81 if FAST else 201, tol=1e-5 if FAST else 1e-6)
rows.append(("Pontryagin CVI", cvi.cost, time.perf_counter() - t0))
for name, J, t in rows:
    print(f"{name:24s} J = {J:.6f}   ({t:.2f} s)")

# %% [markdown]
# The collocated control at the LG points against the CVP and CVI controls:

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(cvi.t, cvi.u[:, 0], label="CVI")
ax.plot(cvp.verification["t"], cvp.verification["u"][:, 0], "--", label="CVP")
for (x0, X, U, t, dt) in lg.unpack(r_sqp.x):
    ax.plot(t, U[:, 0], "ko", ms=4)
ax.set_xlabel("t"); ax.set_ylabel("u"); ax.legend()
fig.tight_layout()
print("SCP iterations:", r_scp.nit, "| SQP iterations:", r_sqp.nit)

# %% [markdown]
# ## What happens between the collocation points
#
# Eq. (14) imposes path constraints only *at* the LG points. On an arc that rides a bound the
# state and control polynomials can overshoot it in between, and a dense re-simulation sees
# that. Here the LQ problem min 1/2 int (x^2 + u^2) dt, x' = u, x(0) = 1, with the state bound
# x >= 0.7: the optimum decays onto the bound near the end and rides it. With `path_checks=True` the bound
# is imposed also at the midpoints between the LG points and at each interval's end (the
# "check points" `sqpglide reproduce` adds where the SUGV's dense check fails).

# %%
from sqpglide.ocp.problem import OCP, PathConstraint
from sqpglide.collocation.mesh import evaluate_polynomials


def lq_with_bound():
    dyn = lambda x, u, t: np.stack([u[..., 0], 0.5 * (x[..., 0] ** 2 + u[..., 0] ** 2)], axis=-1)
    return OCP(dynamics=dyn, x0=[1.0, 0.0], t_max=1.0, u_lower=[-10.0], u_upper=[10.0],
               objective=lambda xf, tf: xf[1], quadrature=(1,),
               path=(PathConstraint("x", lambda x, u, t: x[..., 0], lower=0.7),))


tt = np.linspace(0, 1, 2001)
fig, ax = plt.subplots(figsize=(7, 3.5))
for checks, style in ((False, "-"), (True, "--")):
    tr_b = LGTranscription(lq_with_bound(), np.linspace(0, 1, 6), 4, path_checks=checks)
    r_b = scp_sparse(tr_b, tr_b.initial_guess(u_const=[0.0]))
    xb = evaluate_polynomials(tr_b, r_b.x, tt)[0][:, 0]
    print(f"check points {checks!s:5s}: J = {r_b.fun:.8f}, worst dip below the bound between "
          f"LG points {max(0.0, 0.7 - xb.min()):.1e}")
    ax.plot(tt, xb - 0.7, style, label=f"check points: {checks}")
ax.axhline(0.0, color="k", lw=0.8)
ax.set_xlim(0.75, 1.0); ax.set_ylim(-1.5e-4, 3e-4); ax.set_xlabel("t"); ax.set_ylabel("x - 0.7"); ax.legend()
fig.tight_layout()

# %% [markdown]
# ## What to look at
#
# * the collocated control at the LG points lies on the CVP and CVI controls;
# * without check points the state dips below its bound between LG points; with them it does not.

# %% [markdown]
# ## Exercises
#
# 1. Use 8 intervals of 3 points instead of 4 of 5: what happens to J and to the dip?
# 2. Give the cvxpy SCP 400 iterations: does it reach the sparse SCP's optimum?
# 3. Move the state bound to 0.6: is it still active?
