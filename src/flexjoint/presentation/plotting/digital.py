"""Figures of the digital-controller study (:mod:`flexjoint.studies.digital`): one per axis.

Each figure shows the four metrics (convergence time, residual vibration, peak torque,
chattering: the RMS torque increment after t_f, all as :mod:`flexjoint.simulation.reduce`
defines them) along one axis of the grid, with the other axes at the baseline (2 kHz,
1-sample delay, 17 bit, friction off) and one line per sensing mode; dashed: the continuous
loop, grey: the acceptance band (±10 % or the study's absolute floor; chattering is not
judged).
"""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["plot_digital_study", "digital_axis_figure", "BASELINE"]

#: the other axes' values in a figure of one axis
BASELINE = {"rate_hz": 2000.0, "delay": 1, "bits": 17, "sensing": "full", "friction": "off"}

_METRICS = (("convergence_time_s", "convergence time"),
            ("residual_rad", "residual vibration"),
            ("peak_torque_Nm", "peak torque"),
            ("chattering_Nm", "chattering (RMS Δτ after t_f)"))
_UNIT = {"convergence_time_s": "s", "residual_rad": "rad", "peak_torque_Nm": "N·m",
         "chattering_Nm": "N·m"}
_AXIS_LABEL = {"rate_hz": "sample rate [kHz]", "delay": "computation delay [samples]",
               "bits": "encoder resolution [bit]", "sensing": "sensing",
               "friction": "motor friction"}


def plot_digital_study(study, out_dir, prefix: str = "digital") -> list[Path]:
    """Write ``<prefix>_<axis>.png`` for every axis with more than one value into
    ``out_dir``; returns the paths."""
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    paths = []
    for axis in ("rate_hz", "delay", "bits", "sensing", "friction"):
        fig = digital_axis_figure(study, axis)
        if fig is None:
            continue
        p = out / f"{prefix}_{axis.replace('_hz', '')}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def digital_axis_figure(study, axis: str, *, figsize=(15, 3.8), baseline=None):
    """The four metrics along ``axis`` (module docstring) as a Figure, or None when the
    study has fewer than two values on that axis; ``baseline`` overrides values of
    :data:`BASELINE` (the other axes' values)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    s = study.settings
    cont = study.continuous
    values = list(s[axis])
    if len(values) < 2:
        return None
    fixed = {k: v for k, v in {**BASELINE, **(baseline or {})}.items()
             if k != axis and k != "sensing"}
    fixed = {k: (v if v in s[k] else s[k][0]) for k, v in fixed.items()}
    fig, axes = plt.subplots(1, 4, figsize=figsize, constrained_layout=True)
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
        c = None if c is None or not math.isfinite(c) else c
        if c is not None:
            ax.axhline(c, color="k", ls="--", lw=0.8, label="continuous")
        if key != "chattering_Nm" and c is not None:
            half = max(s["tolerance"] * abs(c), s.get("abs_floor", {}).get(key, 0.0))
            ax.axhspan(c - half, c + half, color="0.85", zorder=0)
        vals = [v for line in ax.get_lines() for v in line.get_ydata()
                if math.isfinite(v) and v > 0]
        if vals and (key == "chattering_Nm" or max(vals) > 20 * min(vals)):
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
    return fig


def plot_observer_checks(path, *, T: float = 1e-3) -> Path:
    """The observer figures of docs/digital.md: (left) the Luenberger estimation error on the
    linear plant (Mgl = 0) against ``exp(−σ t)`` of its slowest pole, for three pole sets;
    (right) the closed loop's IAE gap to the full-state loop vs the pole scale (a 0.02 rad
    initial link offset the observer must find)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import warnings

    import matplotlib.pyplot as plt
    import numpy as np

    from flexjoint.analysis.metrics import tracking_metrics
    from flexjoint.control.fixed_time import FixedTimeNTSMC
    from flexjoint.control.interface import DigitalInterface
    from flexjoint.control.observer import LuenbergerObserver
    from flexjoint.errors import DoubtfulSettingWarning
    from flexjoint.models.params import JointParams
    from flexjoint.simulation.driver import simulate
    from flexjoint.trajectories.polynomial import HOTP

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        law = FixedTimeNTSMC(T_s=1.0)
    ref = HOTP(4.2146e-3, 2.928, math.radians(5.0), math.radians(45.0))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2), constrained_layout=True)
    lin = JointParams(K=120.0, J_m=10.0, J_l=8.0, Mgl=0.0)
    x0 = np.array([0.05, 0.0, 0.0, 0.0])
    for poles in ((-10.0, -15.0, -20.0, -25.0), (-20.0, -30.0, -40.0, -50.0),
                  (-40.0, -60.0, -80.0, -100.0)):
        obs = LuenbergerObserver(poles=poles)
        c = law.with_sample_time(T).with_interface(sensing="motor+observer", observer=obs)
        r = simulate(lin, c, ref, (0.0, 0.8), model=lin, x0=x0)
        est = np.stack([r.signals["q_hat"], r.signals["theta_hat"],
                        r.signals["theta_dot_hat"]], axis=-1)
        err = np.linalg.norm(r.x[:, [0, 2, 3]] - est, axis=1)
        sigma = -max(p.real for p in obs.poles_for(lin))
        line, = a1.semilogy(r.t, err, label=f"poles {poles[0]:g} … {poles[-1]:g} rad/s")
        a1.semilogy(r.t, 0.05 * np.exp(-sigma * r.t), ls="--", color=line.get_color(), lw=0.8)
    a1.set_ylim(1e-12, 1.0)
    a1.set_xlabel("t [s]")
    a1.set_ylabel("|x − x̂| (q, θ, θ̇)")
    a1.set_title(f"Luenberger estimation error, linear plant (Mgl = 0), T = {T:g} s\n"
                 "dashed: 0.05·exp(−σt), σ = the slowest pole's rate", fontsize=10)
    a1.legend(fontsize=8)
    a1.grid(True, alpha=0.3)
    P = JointParams.paper()
    x0 = np.array([0.02, 0.0, 0.0, 0.0])
    full = tracking_metrics(simulate(P, law.with_interface(DigitalInterface()), ref, (0, 4),
                                     model=P, x0=x0, solver="digital"), ref.t_f)
    scales = (2.0, 3.0, 5.0, 8.0, 12.0, 20.0)
    for cls, name in ((LuenbergerObserver, "Luenberger"),):
        gaps = []
        for sc in scales:
            c = law.with_interface(sensing="motor+observer", observer=cls(scale=sc))
            m = tracking_metrics(simulate(P, c, ref, (0, 4), model=P, x0=x0), ref.t_f)
            gaps.append(abs(m["iae"] - full["iae"]) / full["iae"])
        a2.loglog(scales, gaps, "o-", label=name)
    a2.set_xlabel("pole scale S (poles −S·ω·(1, 1.15, 1.3, 1.45))")
    a2.set_ylabel("|IAE − IAE_full| / IAE_full")
    a2.set_title("closed loop with the observer vs the full-state loop\n"
                 "(paper plant, 2 kHz, 0.02 rad initial link offset)", fontsize=10)
    a2.grid(True, which="both", alpha=0.3)
    a2.legend(fontsize=8)
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
