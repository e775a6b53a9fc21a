"""Figures of the digital-controller study (:mod:`flexjoint.studies.digital`): one per axis.

Each figure shows the four metrics (convergence time, residual vibration, peak torque,
chattering index) along one axis of the grid, with the other axes at the baseline (2 kHz,
1-sample delay, 17 bit, friction off) and one line per sensing mode; dashed: the continuous
loop, grey: the acceptance band (±10 % or the study's absolute floor; chattering is not
judged).
"""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["plot_digital_study", "BASELINE"]

#: the other axes' values in a figure of one axis
BASELINE = {"rate_hz": 2000.0, "delay": 1, "bits": 17, "sensing": "full", "friction": "off"}

_METRICS = (("convergence_time_s", "convergence time"),
            ("residual_vibration_amplitude_rad", "residual vibration"),
            ("peak_motor_torque_Nm", "peak torque"),
            ("chattering_index", "chattering index"))
_UNIT = {"convergence_time_s": "s", "residual_vibration_amplitude_rad": "rad",
         "peak_motor_torque_Nm": "N·m", "chattering_index": "rad/s²"}
_AXIS_LABEL = {"rate_hz": "sample rate [kHz]", "delay": "computation delay [samples]",
               "bits": "encoder resolution [bit]", "sensing": "sensing",
               "friction": "motor friction"}


def plot_digital_study(study, out_dir, prefix: str = "digital") -> list[Path]:
    """Write ``<prefix>_<axis>.png`` for every axis with more than one value into
    ``out_dir``; returns the paths."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    s = study.settings
    cont = study.continuous
    paths = []
    for axis in ("rate_hz", "delay", "bits", "sensing", "friction"):
        values = list(s[axis])
        if len(values) < 2:
            continue
        fixed = {k: v for k, v in BASELINE.items() if k != axis and k != "sensing"}
        fixed = {k: (v if v in s[k] else s[k][0]) for k, v in fixed.items()}
        fig, axes = plt.subplots(1, 4, figsize=(15, 3.8), constrained_layout=True)
        lines = (["full", "motor+observer"] if axis != "sensing" else [None])
        lines = [x for x in lines if x is None or x in s["sensing"]]
        for ax, (key, title) in zip(axes, _METRICS, strict=True):
            for sensing in lines:
                xs, ys = [], []
                for i, v in enumerate(values):
                    sel = {**fixed, axis: v}
                    if sensing is not None:
                        sel["sensing"] = sensing
                    try:
                        row = study.find(**sel)
                    except ValueError:
                        continue
                    xs.append(v / 1e3 if axis == "rate_hz" else (
                        i if isinstance(v, str) else v))
                    v = row[key]
                    ys.append(math.nan if v is None else v)
                ax.plot(xs, ys, "o-", label=sensing or "at baseline")
            c = cont[key]
            if c is not None:
                ax.axhline(c, color="k", ls="--", lw=0.8, label="continuous")
            if key != "chattering_index" and c is not None:
                half = max(s["tolerance"] * abs(c), s.get("abs_floor", {}).get(key, 0.0))
                ax.axhspan(c - half, c + half, color="0.85", zorder=0)
            vals = [v for line in ax.get_lines() for v in line.get_ydata()
                    if math.isfinite(v) and v > 0]
            if vals and (key == "chattering_index" or max(vals) > 20 * min(vals)):
                ax.set_yscale("log")
            if axis == "rate_hz":
                ax.set_xscale("log")
                ax.set_xticks([v / 1e3 for v in values], [f"{v / 1e3:g}" for v in values])
                ax.minorticks_off()
            if isinstance(values[0], str):
                ax.set_xticks(range(len(values)), values)
            elif axis != "rate_hz":
                ax.set_xticks(values, [f"{v:g}" for v in values])
            ax.set_xlabel(_AXIS_LABEL[axis])
            ax.set_ylabel(f"{title} [{_UNIT[key]}]")
            ax.set_title(title)
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        fixed_txt = ", ".join(
            f"{k.replace('_hz', '')} {v / 1e3:g} kHz" if k == "rate_hz" else f"{k} {v}"
            for k, v in fixed.items())
        fig.suptitle(f"{s['scenario']}\nmetrics vs {_AXIS_LABEL[axis]} ({fixed_txt}); "
                     f"dashed: continuous loop, grey: the acceptance band", fontsize=10)
        p = out / f"{prefix}_{axis.replace('_hz', '')}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
