"""Figures of parameter sweeps (presentation layer; matplotlib imported lazily).

:func:`sweep_figure` draws one metric of a sweep table against the swept options: a
heat map over the first two grid axes (mean over the other axes and replicates), a line
(mean with min-max band) for one numeric grid axis — one line per value of the categorical
grid axes (e.g. ``controller.kind``) —, or a scatter against the first random axis.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["sweep_figure"]

_LABELS = {
    "residual_vibration_amplitude_rad": ("residual vibration amplitude [mrad]", 1e3),
    "convergence_time_s": ("convergence time [s]", 1.0),
    "reaching_time_s": ("reaching time [s]", 1.0),
    "peak_motor_torque_Nm": ("peak motor torque [N·m]", 1.0),
    "peak_control_input": ("peak control input [rad/s²]", 1.0),
    "iae": ("IAE [rad·s]", 1.0),
    "chattering_index": ("chattering index [rad/s²]", 1.0),
    "residual_vibration_mean_rad": ("residual vibration mean [mrad]", 1e3),
    "residual_vibration_rad": ("residual vibration (largest joint) [rad]", 1.0),
    # the per-run metrics of simulate(..., reduce=) (flexjoint.simulation.reduce.METRICS)
    "residual_rad": ("residual vibration after $t_f$ [mrad]", 1e3),
    "peak_torque_Nm": ("peak motor torque [N·m]", 1.0),
    "max_error_rad": ("peak tracking error |e1| [mrad]", 1e3),
    "iae_rad_s": ("IAE of e1 [rad·s]", 1.0),
    "chattering_Nm": ("RMS torque increment after $t_f$ [N·m]", 1.0),
}


def _concept(key: str):
    """The vocabulary concept of a swept key (``"plant.J_l"`` or ``"Jl"``), or None."""
    from flexjoint import vocabulary

    for lookup in (vocabulary.by_sweep, vocabulary.by_toml):
        try:
            return lookup(key)
        except KeyError:
            pass
    return None


def _short(key: str) -> str:
    """The key as the reader typed it (``--grid Jl=...``), not the internal ``plant.J_l``."""
    c = _concept(key)
    return c.sweep_key if c is not None and c.sweep_key else key


def _axis_label(key: str, units: Mapping[str, str]) -> str:
    """``"link inertia Jl [kg·m²]"``: the concept's meaning, its sweep key and its unit."""
    c = _concept(key)
    u = units.get(key, "") or (c.unit if c is not None else "")
    text = _short(key)
    if c is not None and c.help:
        text = f"{c.help.split(' (')[0]} {text}"
    return f"{text} [{u}]" if u else text


def sweep_figure(table: Mapping[str, np.ndarray], metric: str, *,
                 grid: Sequence[tuple[str, Sequence[Any]]], random: Sequence[str],
                 samples: int, columns: Mapping[str, str], units: Mapping[str, str],
                 title: str = ""):
    """Figure of ``metric`` over the sweep (see the module docstring).

    ``table`` holds the run columns (``columns[key]`` is the column of option ``key``),
    in run order (grid point ``i // samples``).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    label, scale = _LABELS.get(metric, (metric, 1.0))
    v = scale * np.asarray(table[metric], dtype=float)
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    numeric = [(k, vals) for k, vals in grid
               if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in vals)]
    if len(numeric) >= 2:
        (kx, vx), (ky, vy) = numeric[0], numeric[1]
        shape = [len(vals) for _, vals in grid]
        per_point = v.reshape(-1, samples)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(per_point, axis=1)
        arr = mean.reshape(shape)
        ix = [k for k, _ in grid].index(kx)
        iy = [k for k, _ in grid].index(ky)
        other = tuple(i for i in range(len(shape)) if i not in (ix, iy))
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)      # all-NaN slices
            img = np.nanmean(arr, axis=other) if other else arr
        if ix > iy:
            img = img.T
        mesh = ax.pcolormesh(np.asarray(vx, float), np.asarray(vy, float), img.T,
                             shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_xlabel(_axis_label(kx, units))
        ax.set_ylabel(_axis_label(ky, units))
        what = f"over {_short(kx)} × {_short(ky)}" + (
            " (mean over " + ", ".join(_short(grid[i][0]) for i in other) + ")" if other else "")
    elif len(numeric) == 1:
        kx, vx = numeric[0]
        x = np.asarray(table[columns[kx]], dtype=float)
        xs = np.asarray(vx, dtype=float)
        # categorical grid axes (controller.kind, ...) get a line each instead of a pooled mean
        cats = [k for k, _ in grid if k != kx]
        keys = (list(zip(*[np.asarray(table[columns[k]]).tolist() for k in cats], strict=True))
                if cats else [()] * v.size)
        for combo in dict.fromkeys(keys):
            sel = np.array([kk == combo for kk in keys], dtype=bool)
            groups = [v[sel & (x == xv)] for xv in xs]
            with np.errstate(all="ignore"):
                mean = np.array([np.nanmean(g) if np.isfinite(g).any() else np.nan
                                 for g in groups])
                lo = np.array([np.nanmin(g) if np.isfinite(g).any() else np.nan for g in groups])
                hi = np.array([np.nanmax(g) if np.isfinite(g).any() else np.nan for g in groups])
            name = ", ".join(f"{_short(k)}={c}" for k, c in zip(cats, combo, strict=True)) or "mean"
            line, = ax.plot(xs, mean, "o-", label=name if cats else "mean")
            if samples > 1:
                ax.fill_between(xs, lo, hi, alpha=0.25, color=line.get_color(),
                                label="min–max over replicates" if not cats else None)
        if samples > 1 or cats:
            ax.legend()
        ok = v[np.isfinite(v)]
        if ok.size and ok.min() > 0 and ok.max() / ok.min() > 1e3:
            ax.set_yscale("log")            # e.g. residuals from 1e-11 to 1e-2 rad
        ax.set_xlabel(_axis_label(kx, units))
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        what = f"versus {_short(kx)}" + (", one line per " + ", ".join(map(_short, cats))
                                         if cats else "")
    else:
        key = random[0] if random else grid[0][0]
        x = np.asarray(table[columns[key]])
        if x.dtype.kind not in "fiub":
            cats = sorted(set(x.tolist()))
            x = np.array([cats.index(c) for c in x.tolist()], float)
            ax.set_xticks(range(len(cats)), cats)
        ax.plot(x, v, ".", alpha=0.6)
        ax.set_xlabel(_axis_label(key, units))
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        what = f"of every run versus {_short(key)}"
    ax.set_title(_headline(label, what, samples, random) + (f"\n{title}" if title else ""),
                 fontsize=10)
    return fig


def _headline(label: str, what: str, samples: int, random) -> str:
    """What the figure shows, e.g. 'residual vibration amplitude over controller.Ts ×
    plant.K (mean of 2 samples of random plant.J_l)'; the caller's title (the run
    count) goes below it."""
    name = label.split(" [")[0]
    avg = ""
    if samples > 1 and not what.startswith("of every"):
        avg = f"mean of {samples} samples" + (
            f" of random {', '.join(map(_short, random))}" if random else " (replicates)")
    return f"{name} {what}" + (f" ({avg})" if avg else "")
