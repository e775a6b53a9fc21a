"""
Monte Carlo robustness (small)
==============================

The fixed-time and finite-time controllers of the paper tracking the paper's plan while the
plant's stiffness, inertias and gravity term are off by up to ±20 % and random disturbance
torques act. A real study uses ≥ 1,000 samples (``flexjoint montecarlo``); 48 are enough to
see the shape of the distributions.
"""

# %%
# Running the study
# -----------------
# Every sample is a function of the seed, so the same call gives the same numbers.
import matplotlib.pyplot as plt
import numpy as np

import flexjoint as fj

config = fj.MonteCarloConfig(n_samples=48, spread=0.2, t_end=5.0, chunk_size=48)
result = fj.run_montecarlo(config, seed=7)
summary = result.summary()
for name in result.controllers:
    res = summary[name]["residual_rad"]
    print(f"{name:12s} residual vibration median {np.degrees(res['p50']):.4f} deg, "
          f"95th percentile {np.degrees(res['p95']):.4f} deg")

# %%
# Distributions
# -------------
# The residual link vibration after the plan ends is about the same for both controllers:
# they act on the motor, and the vibration comes from the plan being tuned for the nominal
# plant and from the disturbances. The peak motor torque is not: the finite-time controller
# chatters and needs an order of magnitude more (note the logarithmic axis).
fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), layout="constrained")
res = {c: np.degrees(result.metric(c, "residual_rad")) for c in result.controllers}
tau = {c: result.metric(c, "peak_torque_Nm") for c in result.controllers}
res_bins = np.histogram_bin_edges(np.concatenate(list(res.values())), bins=15)
all_tau = np.concatenate(list(tau.values()))
tau_bins = np.geomspace(all_tau.min(), all_tau.max(), 30)
for name in result.controllers:
    axes[0].hist(res[name], bins=res_bins, alpha=0.6, label=name)
    axes[1].hist(tau[name], bins=tau_bins, alpha=0.6, label=name)
axes[0].set(xlabel="residual vibration [deg]", ylabel="samples")
axes[1].set(xlabel="peak motor torque [N·m]", xscale="log")
axes[1].legend(fontsize=9, loc="upper center")

# %%
# Which parameter matters
# -----------------------
# The residual of the fixed-time loop against the sampled stiffness K: the plan is tuned for
# the nominal ω = √(K/J_l) with K = 120 N·m/rad; the largest residuals come with the softest
# joints, and the spread at a given K comes from the other parameters and the disturbances.
fig, ax = plt.subplots(figsize=(6, 3.2), layout="constrained")
ax.scatter(result.samples["K"], res["fixed-time"], s=12)
ax.axvline(120.0, color="0.5", ls=":", lw=1)
ax.set(xlabel="sampled stiffness K [N·m/rad]", ylabel="residual vibration [deg]")
