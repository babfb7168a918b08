# %% [markdown]
# # Swapping QP backends
#
# The same SQP run with every installed qpsolvers backend. Every QP answer is checked by our
# own KKT residuals before the SQP uses it; a failed check is retried (OSQP: unpolished, tighter)
# and then handed to a fallback backend, and each attempt is recorded.

# %% [markdown]
# ## What this notebook teaches
#
# This notebook teaches the QP layer: one problem statement (`QPProblem`) solved by any qpsolvers backend, every
# answer checked against its own KKT residuals, and what a backend's tolerances do to the SQP.

# %%
import time
import sqpglide as sg
import matplotlib.pyplot as plt
from sqpglide.problems import get
from sqpglide.qp import available

p = get("hs071")
rows = []
for backend in available():
    t0 = time.perf_counter()
    r = sg.minimize(**p.kwargs(), qp_solver=backend, options={"qp_fallback": False})
    qp_time = sum(rec["qp_time"] for rec in r.history)
    rows.append(
        (backend, r.success, r.nit, round(qp_time * 1e3, 1), abs(r.fun - p.f_opt), r.kkt["stationarity"])
    )
print(f"{'backend':10s} {'ok':>5s} {'nit':>4s} {'QP ms':>8s} {'|f - f*|':>10s} {'stationarity':>13s}")
for b, ok, nit, ms, err, st in rows:
    print(f"{b:10s} {ok!s:>5s} {nit:4d} {ms:8.1f} {err:10.2e} {st:13.2e}")

# %% [markdown]
# Tolerance settings matter: with OSQP's own defaults (eps 1e-3) the QP answers fail our check
# and the SQP falls back; the shipped settings ask OSQP for 1e-10 with polishing.

# %%
loose = sg.minimize(**p.kwargs(), qp_solver="osqp",
                    options={"qp_settings": {"eps_abs": 1e-3, "eps_rel": 1e-3, "polishing": False}})
statuses = [rec["qp_status"] for rec in loose.history]
print(loose.message, "| QP statuses:", sorted(set(statuses)))

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.bar([r[0] for r in rows], [max(r[3], 1e-3) for r in rows])
ax.set_yscale("log"); ax.set_ylabel("QP time over the run (ms)"); ax.set_title("HS 71 by backend")
fig.tight_layout()

# %% [markdown]
# ## What to look at
#
# * every backend reaches the same optimum: the check makes the answers interchangeable;
# * the QP time differs by backend, the iteration counts hardly;
# * with loose OSQP tolerances the answers fail the check and the SQP reports it.

# %% [markdown]
# ## Exercises
#
# 1. Add `options={"qp_fallback": True}` to the loose OSQP run: which backend answers instead?
# 2. Try the same loop on `get("hs014")`: which backends need a retry?
# 3. Time each backend on a larger problem (a CVP NLP from notebook 06): which one scales best?
