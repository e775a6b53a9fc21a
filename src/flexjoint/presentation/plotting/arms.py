"""Figures of the multi-link arm study (presentation layer; matplotlib imported lazily).

Each function takes the dict of :func:`flexjoint.experiments.arms.arm_study` and returns a
matplotlib Figure. Angles are plotted in degrees (labelled), torques in N·m.
"""

from __future__ import annotations

from typing import Any

__all__ = ["arm_tracking_figure", "arm_result_figure"]

_COLORS = {"fixed-time": "C0", "finite-time": "C1", "pd-gravity": "C2"}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def arm_tracking_figure(study: dict[str, Any], *, reference: str = "exact",
                        limited: bool = False):
    """3 × 2 panels (joint 1, joint 2): link angle vs plan, link deflection q − θ, torque.

    One curve per controller for the chosen motor reference and torque-limit case. The
    study's ``deflection`` series is θ − q (motor − link); it is drawn as ``q − θ``, the
    sign of the single joint's E = η − ϑ (eq. 4), of the app and of the animation.
    """
    import numpy as np

    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True, constrained_layout=True)
    plan = study["plan"]
    for j in range(2):
        axes[0, j].plot(plan["t"], np.degrees(plan["q"][:, j]), "k--", lw=1, label="plan q_d")
    for case in study["cases"]:
        if case["reference"] != reference or case["name"].endswith("limited") != limited:
            continue
        s = study["series"][case["name"]]
        c = _COLORS.get(case["controller"])
        for j in range(2):
            axes[0, j].plot(s["t"], np.degrees(s["q"][:, j]), color=c, label=case["controller"])
            axes[1, j].plot(s["t"], -np.degrees(s["deflection"][:, j]), color=c)
            axes[2, j].plot(s["t"], s["tau"][:, j], color=c)
            if case["torque_limit_Nm"] is not None:
                lim = case["torque_limit_Nm"][j]
                axes[2, j].axhline(lim, color=c, ls=":", lw=0.8)
                axes[2, j].axhline(-lim, color=c, ls=":", lw=0.8)
    for j in range(2):
        axes[0, j].set_title(f"joint {j + 1}")
        axes[0, j].set_ylabel(f"link angle q{j + 1} [deg]")
        axes[1, j].set_ylabel(f"deflection q{j + 1} − θ{j + 1} [deg]")
        axes[2, j].set_ylabel(f"motor torque τ{j + 1} [N·m]")
        axes[2, j].set_xlabel("time [s]")
        for ax in axes[:, j]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    cfg = study["config"]
    fig.suptitle(f"planar2, {cfg['plan']} plan {tuple(cfg['start_deg'])}° → "
                 f"{tuple(cfg['goal_deg'])}° in {cfg['t_f']:g} s, {reference} motor reference"
                 + (" (torque limited)" if limited else ""))
    return fig


def arm_result_figure(t, q, q_plan, deflection, tau, *, title: str = ""):
    """3 × n panels of one arm run: link angle with the plan, deflection q − θ, torque.

    Arrays ``(N, n)`` [rad, rad, rad, N·m]; angles plotted in degrees. ``deflection`` is
    θ − q (motor − link, as the callers compute it); it is drawn as ``q − θ``, the sign of
    the single joint's E = η − ϑ (eq. 4), of the app and of the animation.
    """
    import numpy as np

    plt = _plt()
    n = q.shape[1]
    fig, axes = plt.subplots(3, n, figsize=(3.2 * n + 1, 7.5), sharex=True, squeeze=False,
                             constrained_layout=True)
    for j in range(n):
        axes[0, j].plot(t, np.degrees(q_plan[:, j]), "k--", lw=1, label="plan q_d")
        axes[0, j].plot(t, np.degrees(q[:, j]), "C0", label="q")
        axes[1, j].plot(t, -np.degrees(deflection[:, j]), "C1")
        axes[2, j].plot(t, tau[:, j], "C2")
        axes[0, j].set_title(f"joint {j + 1}")
        axes[0, j].set_ylabel("link angle [deg]")
        axes[1, j].set_ylabel("deflection q − θ [deg]")
        axes[2, j].set_ylabel("motor torque [N·m]")
        axes[2, j].set_xlabel("time [s]")
        for ax in axes[:, j]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
