# %% [markdown]
# # Swapping QP backends
#
# The same SQP run with every installed qpsolvers backend. Every QP answer is checked by our
# own KKT residuals before the SQP uses it; a failed check is retried (OSQP: unpolished, tighter)
# and then handed to a fallback backend, and each attempt is recorded.

# %%
import time
import sqpglide as sg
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
