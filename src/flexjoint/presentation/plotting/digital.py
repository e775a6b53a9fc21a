"""Figures of the digital-controller study (:mod:`flexjoint.studies.digital`): one per axis.

Each figure shows the four metrics (convergence time, residual vibration, peak torque,
chattering index) as a ratio to the continuous loop's, along one axis of the grid, with the
other axes at the baseline (2 kHz, 1-sample delay, 17 bit, friction off) and one line per
sensing mode; the grey band is the ±10 % acceptance band (not for chattering, which is
not judged).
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
_AXIS_LABEL = {"rate_hz": "sample rate [kHz]", "delay": "computation delay [samples]",
               "bits": "encoder resolution [bit]", "sensing": "sensing",
               "friction": "motor friction"}


def _ratio(v, ref):
    if v is None or ref is None or not math.isfinite(v) or not ref:
        return math.nan
    return v / ref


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
                    ys.append(_ratio(row[key], cont[key]))
                ax.plot(xs, ys, "o-", label=sensing or "at baseline")
            if key != "chattering_index":
                ax.axhspan(1.0 - s["tolerance"], 1.0 + s["tolerance"], color="0.85", zorder=0)
            else:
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
            ax.set_ylabel(f"{title} / continuous")
            ax.set_title(title)
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        fixed_txt = ", ".join(
            f"{k.replace('_hz', '')} {v / 1e3:g} kHz" if k == "rate_hz" else f"{k} {v}"
            for k, v in fixed.items())
        fig.suptitle(f"{s['scenario']}: metrics vs {_AXIS_LABEL[axis]} ({fixed_txt}); "
                     f"grey: ±{s['tolerance']:.0%} of the continuous loop", fontsize=10)
        p = out / f"{prefix}_{axis.replace('_hz', '')}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
