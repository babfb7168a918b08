# %% [markdown]
# # Range guidance with sliding-mode control (thesis Ch. 5)
#
# The guidance command (5.8-5.10) asks for the constant flight-path angle that joins the release
# point to the intended range; an integral-action SMC (5.14-5.25) or a PID SMC (5.33) turns the
# pitch command into elevator deflections, saturated to [0, 6] deg.

# %% [markdown]
# ## What this notebook teaches
#
# This notebook teaches closed-loop range guidance (Ch. 5): the glide-path command (5.8-5.10) tracked by an
# integral-action sliding-mode controller (5.14-5.25) or a PID sliding-mode controller (5.33),
# and the metrics of Tables 5.3-5.4 (5.34-5.35).

# %%
import numpy as np
import matplotlib.pyplot as plt
from sqpglide.guidance import glide_path_angle, simulate_guidance

print("commanded flight-path angle for 110 km:", np.rad2deg(glide_path_angle(110e3, 10e3)), "deg")
runs = {c: simulate_guidance(110e3, c) for c in ("ia-smc", "pid-smc")}
for c, r in runs.items():
    s = r.summary()
    print(
        f"{c}: terminal error {s['terminal_error_m']:.1f} m, "
        f"RMSE {s['RMSE']:.3f} deg, ISV {s['ISV']:.0f} deg^2 s"
    )

# %%
fig, ax = plt.subplots(1, 3, figsize=(13, 3.5))
for c, r in runs.items():
    ax[0].plot(r.t, np.rad2deg(r.x[:, 3] - r.x[:, 1]), label=c)
    ax[1].plot(r.t, np.rad2deg(r.de), label=c)
    ax[2].plot(r.t, r.surface, label=c)
for a, t in zip(ax, ("flight-path angle (deg)", "elevator (deg)", "sliding surface")):
    a.set_title(t)
    a.set_xlabel("t (s)")
    a.legend()
    a.set_xlim(0, 100 if t != "flight-path angle (deg)" else None)
fig.tight_layout()

# %% [markdown]
# The reconstructed airframe cannot glide to the thesis' 120 and 125 km: the elevator saturates
# and the vehicle lands short (see docs/reproduction.md for the reachable band).

# %%
far = simulate_guidance(125e3, "ia-smc")
print(
    f"125 km asked: {far.R_h / 1e3:.2f} km reached, saturated "
    f"{100 * far.saturated_fraction:.0f} % of the time"
)

# %% [markdown]
# ## What to look at
#
# * both controllers settle the flight-path angle within the first minute;
# * the sliding surface reaches zero and stays there: the sliding mode;
# * for 125 km the elevator saturates: the reference airframe cannot glide that far.

# %% [markdown]
# ## Exercises
#
# 1. Find the longest intended range the reference airframe reaches within 100 m (the reachable band).
# 2. Repeat on the airframe `thesis_polar_k0089`: which controller lands closer at 120 km?
# 3. Perturb the mass by 10 % (see `studies/guidance_monte_carlo.py`): which controller is more robust?
