# %% [markdown]
# # The speed to fly: gliding farthest against the wind
#
# A glider that trades height for distance goes farthest over the ground when it flies the airspeed
# that maximizes its *ground* glide ratio, the distance over the ground per metre of height. In still
# air that is the best lift-to-drag airspeed. In a headwind the glider must fly faster, in a tailwind
# slower. The classic construction draws the polar (sink rate against airspeed) and the tangent to it
# from the point (-W, 0) on the airspeed axis. Here it is on the glider's own trimmed polar.

# %% [markdown]
# ## What this notebook teaches
#
# What a steady glide is in the longitudinal model (lift carries the weight's normal component, drag
# its tangential one, the pitching moment is trimmed by the elevator); how the polar follows from
# it; why the tangent from (-W, 0) maximizes the ground glide ratio; and how far the quasi-steady
# answer is from the optimal control of the whole flight.

# %%
import matplotlib.pyplot as plt
import numpy as np

import sqpglide as sg
from sqpglide.sugv.speed_to_fly import speed_to_fly, steady_glide

sc = sg.get_scenario("thesis")
p = sg.get_airframe("reference").parameter_vector(sc.g)
h = 4000.0                                   # m, about mid-glide
V = np.linspace(90.0, 260.0, 200)
polar = [steady_glide(p, h, v) for v in V]
sink = np.array([g.sink for g in polar])
ground = np.array([g.V * np.cos(g.gamma) for g in polar])
print(f"at h = {h:.0f} m: minimum sink {sink.min():.2f} m/s at V = {V[np.argmin(sink)]:.1f} m/s")

# %% [markdown]
# Each point of the polar is a trimmed steady glide: C_L = 2 m g cos(gamma) / (rho V^2 S), the
# elevator that makes C_M = 0 at that C_L, C_D from the parabolic polar with the elevator's own
# drag, and tan(gamma) = -C_D / C_L. Now the tangents: the ground glide ratio in a wind W is
# (V cos(gamma) + W) / sink, the slope of the line from (-W, 0) to the polar point; its best value
# is where that line touches the polar.

# %%
fig, ax = plt.subplots(figsize=(8, 4.5))
ax.plot(ground, -sink, "k", label="trimmed polar (h = 4 km)")
for W, color in ((-20.0, "C3"), (0.0, "C0"), (20.0, "C2")):
    s = speed_to_fly(p, h, W)
    xg = s.V * np.cos(s.gamma)
    ax.plot([-W, xg], [0.0, -s.sink], "--", color=color)
    ax.plot(xg, -s.sink, "o", color=color, label=f"W = {W:+.0f} m/s: fly {s.V:.1f} m/s, "
                                                 f"ground glide ratio {s.ratio:.2f}")
ax.set_xlim(-30, 270)
ax.set_ylim(-40, 2)
ax.axhline(0, color="0.7", lw=0.8)
ax.set_xlabel("air-relative horizontal speed V cos(gamma) (m/s)")
ax.set_ylabel("-sink rate (m/s)")
ax.legend(fontsize=8, loc="lower left")
ax.grid(alpha=0.3)
plt.show()

# %% [markdown]
# The scenario bounds the angle of attack (2.65 deg) and the elevator (0-6 deg), which limits the
# slow end of the polar; `speed_to_fly` searches only where the trimmed glide keeps them. At
# 4 km the best still-air airspeed is inside them.
#
# ## Against the optimal control of the whole flight
#
# The range problem does not fly a steady glide: the release is at 216 m/s from 10 km, the density
# changes on the way down, and the flight ends at the ground. Yet where the glide is quasi-steady
# its optimal airspeed is the speed to fly at its altitude. `python studies/wind_range.py`
# compares the collocation's optimum at mid-glide with the construction for winds from -20 to
# +20 m/s: they agree within a fraction of a per cent ([the wind page](../wind.md)).

# %%
for W in (-20.0, -10.0, 0.0, 10.0, 20.0):
    row = [speed_to_fly(p, hh, W, sc.alpha_bounds, sc.de_bounds).V for hh in (8000.0, 4000.0, 1000.0)]
    print(f"W = {W:+5.0f} m/s: speed to fly {row[0]:6.1f} / {row[1]:6.1f} / {row[2]:6.1f} m/s at 8 / 4 / 1 km")

# %% [markdown]
# ## Exercises
#
# 1. At which headwind does the speed to fly reach the release speed (216 m/s) at 8 km?
# 2. The airspeed for the best glide grows like 1/sqrt(rho) with altitude in still air. Does the
#    speed to fly in a 20 m/s headwind grow the same way? Why not?
# 3. A vertical wind (`vertical` in a `constant` component) moves the polar up or down. Add
#    `W_z = -1 m/s` (sinking air) to the construction: what does the tangent do?
