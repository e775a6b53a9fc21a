"""
Plan, optimise, track
=====================

The paper's workflow on one flexible joint: a PSO search of the high-order trajectory
plan (HOTP) with the smallest residual vibration, then closed-loop tracking of that plan with
the fixed-time nonsingular terminal sliding-mode controller (NTSMC).
"""

# %%
# The plant and the optimal plan
# ------------------------------
# :meth:`flexjoint.JointParams.paper` is the joint of the paper (K = 120 N·m/rad,
# J_m = 10 kg·m², J_l = 8 kg·m²; natural frequency ω = √(K/J_l)). :func:`flexjoint.optimize_hotp`
# minimises the exact residual-vibration amplitude of the HOTP over (ε6, t_f) by particle
# swarm optimisation; a small swarm is enough here.
import math

import matplotlib.pyplot as plt
import numpy as np

import flexjoint as fj

params = fj.JointParams.paper()
best = fj.optimize_hotp(params, n_particles=20, iterations=40, rng=1, backend="numpy")
plan = fj.HOTP(best.eps6, best.t_f, start=math.radians(5), end=math.radians(45))
print(f"omega = {params.omega:.4f} rad/s")
print(f"optimum: eps6 = {best.eps6:.4g}, t_f = {best.t_f:.4f} s, "
      f"residual = {fj.residual_vibration(plan, params).deg:.2e} deg")

# %%
# Why the optimum matters: the residual over the plan's duration
# --------------------------------------------------------------
# The closed form :func:`flexjoint.hotp_residual` gives the residual amplitude per unit move
# for every (ε6, t_f); the quintic (ε6 = 0) has isolated zeros, the PSO lands on one of the
# zeros of the HOTP family.
t_f = np.linspace(1.0, 5.0, 801)
fig, ax = plt.subplots(figsize=(7, 3.4), layout="constrained")
for eps6 in (0.0, best.eps6, 0.02):
    ax.semilogy(t_f, [fj.hotp_residual(eps6, tf, params.omega) for tf in t_f],
                label=f"ε6 = {eps6:.4g}")
ax.axvline(best.t_f, color="0.5", ls=":", lw=1)
ax.annotate("PSO optimum", (best.t_f, 1e-6), xytext=(6, 0), textcoords="offset points",
            fontsize=9, color="0.3")
ax.set(xlabel="plan duration t_f [s]", ylabel="residual per unit move [-]",
       ylim=(1e-7, 1.0))
ax.legend(loc="upper right", fontsize=9)

# %%
# Closed-loop tracking
# --------------------
# The plant starts at rest at 0 rad, 5° away from the plan's start, and the fixed-time
# NTSMC (gains with ξ < 1/e, as the paper's proof requires) brings the motor onto the plan
# within its settling-time bound T_s = 1 s.
ctrl = fj.FixedTimeNTSMC(alpha=0.6, xi=0.35, T_e=0.3, T_s=1.0, alpha_s=0.1)
run = fj.simulate(params, ctrl, plan, t_span=(0.0, 5.0), dt=1e-3)
m = fj.metrics.tracking_metrics(run, tol=1e-3)
print(f"|e1| < 1e-3 rad after {m['convergence_time_s']:.3f} s; "
      f"peak motor torque {m['peak_motor_torque_Nm']:.1f} N·m")

fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, layout="constrained")
ax1.plot(run.t, np.degrees(run.reference[0]), "k--", lw=1, label="plan (motor reference)")
ax1.plot(run.t, np.degrees(run.x[:, 2]), label="motor angle θ")
ax1.plot(run.t, np.degrees(run.x[:, 0]), label="link angle η", alpha=0.8)
ax1.set_ylabel("angle [deg]")
ax1.legend(loc="lower right", fontsize=9)
ax2.plot(run.t, run.tau)
ax2.set(xlabel="time t [s]", ylabel="motor torque [N·m]")
