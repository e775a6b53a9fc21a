"""
Input shapers for a damped joint
================================

Zero-vibration (ZV), zero-vibration-and-derivative (ZVD), extra-insensitive (EI), two-hump EI
and specified-insensitivity (SI) shapers designed for a joint with damping ratio ζ = 0.2,
and how much residual vibration each leaves when the real frequency differs from the design
frequency.
"""

# %%
# Designing the shapers
# ---------------------
# Every designer takes the design frequency ω [rad/s] and damping ratio ζ; EI-type shapers
# take the tolerated residual ``vtol`` (5 %), the SI shaper a whole frequency band.
import math

import matplotlib.pyplot as plt
import numpy as np

import flexjoint as fj

omega, zeta = 2 * math.pi * 0.62, 0.2
shapers = {
    "ZV": fj.zv_shaper(omega, zeta),
    "ZVD": fj.zvd_shaper(omega, zeta),
    "EI (5 %)": fj.ei_shaper(omega, zeta, vtol=0.05),
    "two-hump EI (5 %)": fj.two_hump_ei_shaper(omega, zeta, vtol=0.05),
    "SI, ω·[0.6, 1.4]": fj.si_shaper((0.6 * omega, 1.4 * omega), zeta, vtol=0.05),
}
for name, sh in shapers.items():
    print(f"{name:18s} {len(sh.amplitudes):2d} impulses, {sh.duration:.3f} s")

# %%
# Sensitivity curves
# ------------------
# :meth:`flexjoint.Shaper.percentage_vibration` is Singer and Seering's residual ratio V:
# the vibration left by the shaped step relative to an unshaped step. Longer shapers buy a
# wider band of low vibration; the SI shaper holds V ≤ 5 % over the whole band it was given.
ratio = np.linspace(0.4, 1.8, 701)
fig, ax = plt.subplots(figsize=(8, 3.8), layout="constrained")
styles = ["-", "--", "-", "-.", "-"]
for (name, sh), ls in zip(shapers.items(), styles, strict=True):
    ax.plot(ratio, 100 * sh.percentage_vibration(ratio * omega, zeta), ls, label=name)
ax.axhline(5, color="0.5", lw=0.8, ls=":")
ax.axvspan(0.6, 1.4, color="0.9", zorder=0)
ax.set(xlabel="actual / design frequency [-]", ylabel="residual vibration V [%]",
       ylim=(0, 40))
fig.legend(loc="outside right upper", fontsize=9)

# %%
# Impulse trains
# --------------
# The impulses sum to 1 and are all positive, so a shaped reference never overshoots its
# target; with damping the last impulses are smaller than the first ones (the vibration they
# cancel has decayed). Robustness costs time: from half a damped period (ZV) to about one and
# a half (two-hump EI).
fig, axes = plt.subplots(1, len(shapers), figsize=(9, 2.4), sharex=True, sharey=True,
                         layout="constrained")
for ax, (name, sh) in zip(axes, shapers.items(), strict=True):
    ax.stem(sh.times, sh.amplitudes, basefmt=" ")
    ax.set_title(name, fontsize=9)
    ax.set_xlabel("t [s]")
axes[0].set_ylabel("amplitude A_i")
