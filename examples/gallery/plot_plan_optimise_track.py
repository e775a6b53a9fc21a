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
# Where the optimum lies: the residual over (ε6, t_f)
# ---------------------------------------------------
# The closed form :func:`flexjoint.hotp_residual` gives the residual amplitude per unit move
# for every (ε6, t_f) of the paper's search box. Long, slow plans leave less vibration; on top
# of that trend the residual has deep valleys, and its exact zeros lie on the quintic
# (ε6 = 0) at t_f = 2.976 s and 4.697 s. The PSO optimum (white cross) sits in one of them.
eps6 = np.linspace(0.0, 1.0, 201)
t_f = np.linspace(1.0, 5.0, 401)
E6, TF = np.meshgrid(eps6, t_f, indexing="ij")
A = fj.hotp_residual(E6, TF, params.omega)
fig, ax = plt.subplots(figsize=(7, 3.6), layout="constrained")
mesh = ax.pcolormesh(TF, E6, np.log10(np.maximum(A, 1e-8)), cmap="viridis", shading="auto")
fig.colorbar(mesh, ax=ax, label="log10 residual per unit move")
ax.plot(best.t_f, best.eps6, "wx", ms=10, mew=2)
ax.set(xlabel="plan duration t_f [s]", ylabel="ε6 [-]")

# %%
# Closed-loop tracking
# --------------------
# The fixed-time NTSMC (gains with ξ < 1/e, as the paper's proof requires) makes the motor
# track the plan plus the eq. 18 gravity term (Mgl/K)·sin η of the measured link angle,
# which turns the link dynamics into the linear oscillator the plan was optimised for.
# Started on the plan, the motor follows it (the reference is hidden under the motor angle)
# and the link arrives without vibration. Started at rest at 0 rad, 5° off the plan's start
# (the paper's §4.2 reading), the controller removes the error within its settling-time
# bound T_s = 1 s, but the fast correction at t ≈ 0 excites the undamped link, which keeps
# ringing after the plan ends.
ctrl = fj.FixedTimeNTSMC(alpha=0.6, xi=0.35, T_e=0.3, T_s=1.0, alpha_s=0.1)
# The controller is digital: sampled at 2 kHz (its default ``sample_time=5e-4`` s), the
# torque held between samples; ``solver="auto"`` simulates exactly that.
runs = {x0: fj.simulate(params, ctrl, plan, t_span=(0.0, 6.0), initial_condition=x0,
                        feedforward="measured")
        for x0 in ("on_reference", "rest_at_zero")}
for x0, run in runs.items():
    m = fj.metrics.tracking_metrics(run, tol=1e-3)
    conv = m["convergence_time_s"]
    print(f"{x0:13s}: |e1| < 1e-3 rad after {conv:.3f} s, peak motor torque "
          f"{m['peak_motor_torque_Nm']:.1f} N·m, residual link vibration "
          f"{np.degrees(m['residual_vibration_amplitude_rad']):.2e} deg")

run = runs["on_reference"]
fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(7, 7), sharex=True, layout="constrained")
ax1.plot(run.t, np.degrees(run.reference[0]), "k--", lw=1, label="motor reference")
ax1.plot(run.t, np.degrees(run.x[:, 2]), label="motor angle θ")
ax1.plot(run.t, np.degrees(run.x[:, 0]), label="link angle η", alpha=0.8)
ax1.set(ylabel="angle [deg]", title="started on the plan")
ax1.legend(loc="lower right", fontsize=9)
for x0, run in runs.items():
    ax2.plot(run.t, np.degrees(run.E), label=f"x0 = {x0}")
    ax3.plot(run.t, run.tau, label=f"x0 = {x0}")
ax2.axvline(plan.t_f, color="0.5", ls=":", lw=1)
ax2.set(ylabel="E = η − θ [deg]", ylim=(-9, 6))
ax2.annotate("plan ends", (plan.t_f, -9), xytext=(-4, 4), textcoords="offset points",
             fontsize=9, color="0.3", ha="right")
ax2.legend(loc="upper center", fontsize=9, ncol=2)
ax3.set(xlabel="time t [s]", ylabel="motor torque [N·m]", ylim=(-60, 60))
peak = runs["rest_at_zero"].tau.max()
ax3.annotate(f"x0 = rest_at_zero starts at {peak:.0f} N·m", (0.0, 60), xytext=(8, -12),
             textcoords="offset points", fontsize=9)
