"""Figures of the arm planner comparison (issue 12; matplotlib imported lazily).

Each function takes the dict of :func:`flexjoint.experiments.arm_compare.compare_planners`
and returns a matplotlib Figure. Residuals in rad (log scale), stiffness as a scale factor.
"""

from __future__ import annotations

from typing import Any

__all__ = ["sensitivity_figure", "residual_bars_figure"]

_STYLE = {"quintic": ("k", "o"), "hotp-pso": ("C0", "s"), "zvd-multimode": ("C1", "^"),
          "ei-multimode": ("C4", "v"), "time-varying-shaping": ("C2", "D"),
          "flatness": ("C3", "x"), "robust-minmax": ("C5", "P")}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def sensitivity_figure(result: dict[str, Any], *, title: str | None = None):
    """Closed-loop residual vibration vs joint-stiffness scale, one curve per planner.

    Diverged runs (``None``) are left out of the curve and marked at the top of the axes.
    """
    import numpy as np

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    sens = result["sensitivity"]
    s = np.asarray(sens["stiffness_scale"], dtype=float)
    floor = 1e-12
    for name, curve in sens["residual_rad"].items():
        color, marker = _STYLE.get(name, (None, "."))
        y = np.array([np.nan if v is None else max(float(v), floor) for v in curve])
        ax.semilogy(s, y, marker=marker, color=color, lw=1.3, ms=5, label=name)
        bad = np.isnan(y)
        if np.any(bad):
            ax.plot(s[bad], np.full(bad.sum(), 1.0), marker=marker, ls="none", color=color,
                    mfc="none", ms=8)
    ax.axhline(1e-3, color="0.5", ls=":", lw=1)
    ax.text(s.min(), 1.15e-3, "1e-3 rad", color="0.4", fontsize=8, va="bottom")
    lo, hi = result["move"]["stiffness_band"]
    ax.axvspan(lo, hi, color="0.92", zorder=0)
    ax.set_xlabel("joint stiffness scale K_true / K_model [1] (shaded: the robustness band)")
    ax.set_ylabel("residual vibration [rad]")
    mv = result["move"]
    def deg(v):
        return "(" + ", ".join(f"{float(x):g}" for x in v) + ")°"

    ax.set_title(title or (f"{mv['robot']}: {deg(mv['start_deg'])} → {deg(mv['goal_deg'])}, "
                           f"t_f = {mv['t_f_s']:g} s\nclosed loop ({result['controller']}); "
                           "hollow markers at 1 rad: the simulation diverged"), fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2, loc="lower right")
    return fig


def residual_bars_figure(result: dict[str, Any], *, open_loop: bool = False):
    """Grouped bars: residual per planner for the four cases (log scale)."""
    import numpy as np

    from flexjoint.experiments.arm_compare import case_label, result_cases

    CASES = result_cases(result)
    plt = _plt()
    rows = result["planners"]
    key = "open_loop_residual_rad" if open_loop else "residual_rad"
    fig, ax = plt.subplots(figsize=(8.5, 4.2), constrained_layout=True)
    width = 0.8 / len(CASES)
    x = np.arange(len(rows))
    for i, case in enumerate(CASES):
        vals = [((r.get(key) or {}).get(case)) for r in rows]
        y = [1e-12 if v is None else max(v, 1e-12) for v in vals]
        bars = ax.bar(x + (i - 1.5) * width, y, width, label=case_label(case),
                      log=True)
        for b, v in zip(bars, vals, strict=True):
            if v is None:
                b.set_hatch("//")
                b.set_alpha(0.3)
    ax.set_xticks(x, [r["name"] for r in rows], rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("residual vibration [rad]")
    ax.axhline(1e-3, color="0.5", ls=":", lw=1)
    ax.set_title(("open loop" if open_loop else f"closed loop ({result['controller']})")
                 + " (hatched: diverged)", fontsize=10)
    # outside the axes: the bars reach both the top and the bottom of the log scale
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    return fig
