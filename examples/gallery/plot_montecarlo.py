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
# The residual link vibration after the plan ends and the peak motor torque, per controller.
fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), layout="constrained")
for name in result.controllers:
    axes[0].hist(np.degrees(result.metric(name, "residual_rad")), bins=15, alpha=0.6,
                 label=name)
    axes[1].hist(result.metric(name, "peak_torque_Nm"), bins=15, alpha=0.6, label=name)
axes[0].set(xlabel="residual vibration [deg]", ylabel="samples")
axes[1].set(xlabel="peak motor torque [N·m]")
axes[1].legend(fontsize=9)

# %%
# Which parameter matters
# -----------------------
# The residual of the fixed-time loop against the sampled stiffness K: the plan is tuned for
# the nominal ω = √(K/J_l), so the further K is from 120 N·m/rad, the more the link rings.
fig, ax = plt.subplots(figsize=(6, 3.2), layout="constrained")
ax.scatter(result.samples["K"], np.degrees(result.metric("fixed-time", "residual_rad")), s=12)
ax.set(xlabel="sampled stiffness K [N·m/rad]", ylabel="residual vibration [deg]")
