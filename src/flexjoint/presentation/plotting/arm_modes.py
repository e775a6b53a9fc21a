"""Figures of the arm modes and of the modal residual estimate (issue 12).

Inputs are the dicts of :mod:`flexjoint.experiments.arm_modes`; each function returns a
matplotlib Figure (imported lazily). Angles in degrees (labelled), frequencies in Hz.
"""

from __future__ import annotations

from typing import Any

__all__ = ["path_modes_figure", "modal_accuracy_figure"]


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def path_modes_figure(study: dict[str, Any]):
    """Held-motor frequencies along the move (top) and the joint angles (bottom)."""
    import numpy as np

    plt = _plt()
    t = np.asarray(study["t"])
    f = np.asarray(study["frequencies_hz"])
    q = np.asarray(study["q"])
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True, constrained_layout=True)
    for k in range(f.shape[1]):
        var = 100.0 * float(np.asarray(study["variation"])[k])
        axes[0].plot(t, f[:, k], f"C{k}", label=f"mode {k + 1}, motors held "
                                                f"({var:.1f} % change)")
    lf = study.get("loop_frequencies_hz")
    if lf is not None:
        lf = np.asarray(lf)
        for k in range(lf.shape[1]):
            axes[0].plot(t, lf[:, k], f"C{k}", ls="--",
                         label=f"mode {k + 1}, in the {study.get('loop', 'motor PD')} loop")
    axes[0].set_ylabel("link-mode frequency [Hz]")
    axes[0].set_yscale("log")
    from matplotlib.ticker import ScalarFormatter

    axes[0].yaxis.set_major_formatter(ScalarFormatter())
    axes[0].yaxis.set_minor_formatter(ScalarFormatter())
    axes[0].legend(fontsize=8)
    for j in range(q.shape[1]):
        axes[1].plot(t, np.degrees(q[:, j]), f"C{j}", ls="--", label=f"q{j + 1}")
    axes[1].set_ylabel("link angle [deg]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"{study['robot']}: modes along the quintic {tuple(study['start_deg'])}° → "
                 f"{tuple(study['goal_deg'])}° in {study['t_f']:g} s")
    return fig


def modal_accuracy_figure(sweep: dict[str, Any]):
    """Residual vs move size (left) and the estimates' relative error (right)."""
    import numpy as np

    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    styles = {"adiabatic": "-", "frozen": "--", "linear": ":", "ideal_adiabatic": "-."}
    names = {"ideal_adiabatic": "ideal-motor adiabatic"}
    loop = sweep.get("controller", "fixed-time") == "pd-feedforward"
    styles = {k: v for k, v in styles.items()
              if k in sweep.get("estimates", ("adiabatic", "frozen", "linear"))}
    for i, fam in enumerate(dict.fromkeys(r["family"] for r in sweep["rows"])):
        rows = [r for r in sweep["rows"] if r["family"] == fam]
        d = np.array([r["move_deg"] for r in rows])
        sim = np.array([r["simulated_rad"] for r in rows])
        axes[0].loglog(d, sim, f"C{i}o", label=f"{fam}: simulation")
        for m, ls in styles.items():
            est = np.array([r[f"{m}_rad"] for r in rows])
            label = names.get(m, f"in the loop, {m}" if loop else m)
            axes[0].loglog(d, est, f"C{i}", ls=ls, lw=1, label=f"{fam}: modal {label}")
            axes[1].semilogx(d, 100.0 * (est / sim - 1.0), f"C{i}", ls=ls, marker=".",
                             label=f"{fam}: {label}")
    axes[1].axhspan(-10, 10, color="0.9", zorder=0, label="±10 % target")
    axes[0].set_xlabel("move per joint [deg]")
    axes[0].set_ylabel("residual amplitude [rad]")
    axes[1].set_xlabel("move per joint [deg]")
    axes[1].set_ylabel("modal estimate − simulation [% of simulation]")
    axes[1].set_ylim(*((-100, 30) if loop else (-60, 320)))
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    dirn = sweep["direction"]
    ctrl = sweep.get("controller", "fixed-time")
    fig.suptitle(f"{sweep['robot']}: modal residual estimate vs nonlinear simulation "
                 f"({ctrl} loop), moves d·({dirn[0]:g}, {dirn[1]:g}) from rest at 0, "
                 f"t_f = {sweep['t_f']:g} s")
    return fig
