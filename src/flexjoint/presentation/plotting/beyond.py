"""Figures of the "beyond the paper" studies (presentation layer; matplotlib imported lazily).

Each function takes the plain dicts of :mod:`flexjoint.experiments.beyond` /
:meth:`flexjoint.studies.montecarlo.MonteCarloResult.histograms` and returns a matplotlib Figure.
"""

from __future__ import annotations

from typing import Any

__all__ = ["sensitivity_figure", "torque_figure", "montecarlo_figure", "save_figure"]

_STYLES = {
    "hotp-paper": ("C0", "-"), "hotp-best": ("C0", ":"), "hotp-eps6-paper": ("C0", "-"),
    "quintic": ("C1", "-"),
    "cubic": ("C2", "-"), "flatness": ("C3", "-"), "zv-step": ("C4", "--"),
    "zvd-step": ("C5", "--"), "ei-step": ("C6", "--"), "zv-quintic": ("C4", "-"),
    "zvd-quintic": ("C5", "-"), "ei-quintic": ("C6", "-"), "zvd-cubic": ("C5", "-."),
    "zero-residual-7": ("C7", "-"), "robust-9": ("C8", "-"), "minimax-9": ("C9", "-"),
}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def sensitivity_figure(data: dict[str, Any]):
    """Normalised residual vs frequency error (log scale), one curve per planner."""
    import numpy as np

    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    d = 100 * np.asarray(data["frequency_error"])
    for name, curve in data["residual_normalised"].items():
        c, ls = _STYLES.get(name, (None, "-"))
        y = np.maximum(np.asarray(curve), 1e-8)
        ax.semilogy(d, y, color=c, linestyle=ls, label=name)
    ax.set_xlabel("frequency error (ω − ω₀)/ω₀ [%]")
    ax.set_ylabel("residual amplitude per unit move [rad/rad]")
    ax.set_title(f"Sensitivity to frequency error, t_f = {data['t_f_s']:g} s "
                 f"(ω₀ = {data['omega_rad_s']:.4g} rad/s)")
    ax.set_ylim(1e-6, 1.0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    return fig


def torque_figure(data: dict[str, Any]):
    """Peak ideal motor torque vs duration, one curve per planner."""
    import numpy as np

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    t = np.asarray(data["t_f_s"])
    for name, vals in data["peak_torque_Nm"].items():
        y = np.array([np.nan if v is None else v for v in vals], dtype=float)
        c, ls = _STYLES.get(name, (None, "-"))
        ax.semilogy(t, y, color=c, linestyle=ls, marker="o", ms=3, label=name)
    ax.set_xlabel("duration t_f [s]")
    ax.set_ylabel("peak |τ_m| [N·m]")
    ax.set_title("Peak ideal motor torque vs duration")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


_LABELS = {"residual_rad": "residual vibration [rad]",
           "convergence_time_s": "convergence time [s]",
           "peak_torque_Nm": "peak |τ_m| [N·m]", "max_error_rad": "max |e1| [rad]"}


def montecarlo_figure(histograms: dict[str, dict[str, dict[str, list[float]]]], *,
                      title: str = ""):
    """Histograms: one row per controller, one panel per metric (own bins)."""
    import numpy as np

    plt = _plt()
    metrics = sorted({m for c in histograms.values() for m in c}, key=list(_LABELS).index)
    ncol = max(1, len(metrics))
    nrow = max(1, len(histograms))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.8 * nrow),
                             constrained_layout=True, squeeze=False)
    for i, (ctrl, hs) in enumerate(histograms.items()):
        for ax, m in zip(axes[i], metrics, strict=False):
            if m in hs:
                edges = np.asarray(hs[m]["edges"])
                counts = np.asarray(hs[m]["counts"])
                ax.stairs(counts, edges, color=f"C{i}", fill=True, alpha=0.6)
            ax.set_xlabel(_LABELS.get(m, m))
            ax.set_ylabel(f"{ctrl}: samples")
    if title:
        fig.suptitle(title)
    return fig


def save_figure(fig, path) -> None:
    """Write ``fig`` atomically (format from the suffix) and close it."""
    import io
    from pathlib import Path

    from flexjoint._io import atomic_write_bytes

    path = Path(path)
    buf = io.BytesIO()
    fmt = path.suffix.lstrip(".") or "png"
    meta = {"png": {"Software": None}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}
    import matplotlib

    with matplotlib.rc_context({"svg.hashsalt": "flexjoint-beyond"}):  # deterministic ids
        fig.savefig(buf, format=fmt, dpi=120, metadata=meta.get(fmt))
    atomic_write_bytes(path, buf.getvalue())
    import matplotlib.pyplot as plt

    plt.close(fig)
