"""Figures of the "beyond the paper" studies (presentation layer; matplotlib imported lazily).

Each function takes the plain dicts of :mod:`flexjoint.experiments.beyond` /
:meth:`flexjoint.studies.montecarlo.MonteCarloResult.histograms` and returns a matplotlib Figure.
"""

from __future__ import annotations

from typing import Any

__all__ = ["sensitivity_figure", "torque_figure", "montecarlo_figure", "save_figure",
           "is_constant", "SENSITIVITY_GROUPS"]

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


#: planner families of the sensitivity figure's small multiples (one panel each)
SENSITIVITY_GROUPS = (
    ("polynomial plans", ("hotp-paper", "hotp-best", "quintic", "cubic", "flatness")),
    ("input-shaped steps", ("zv-step", "zvd-step", "ei-step")),
    ("input-shaped plans (same t_f)", ("zv-quintic", "zvd-quintic", "ei-quintic", "zvd-cubic")),
    ("residual-cancelling families", ("zero-residual-7", "robust-9", "minimax-9")),
)
_FS = 9


def _no_offset(ax) -> None:
    from matplotlib.ticker import ScalarFormatter

    for axis in (ax.xaxis, ax.yaxis):
        fmt = axis.get_major_formatter()
        if isinstance(fmt, ScalarFormatter):
            fmt.set_useOffset(False)
            fmt.set_scientific(False)


def sensitivity_figure(data: dict[str, Any]):
    """Normalised residual vs frequency error (log scale): small multiples, one panel per
    planner family (at most five curves each), the quintic in grey in every panel."""
    import numpy as np

    plt = _plt()
    curves = data["residual_normalised"]
    groups = [(title, [n for n in names if n in curves]) for title, names in SENSITIVITY_GROUPS]
    known = {n for _, names in groups for n in names}
    rest = [n for n in curves if n not in known]
    if rest:
        groups.append(("other planners", rest))
    groups = [g for g in groups if g[1]]
    ncol = 2
    nrow = (len(groups) + 1) // 2
    fig, axes = plt.subplots(nrow, ncol, figsize=(8.5, 3.6 * nrow + 0.6), sharey=True,
                             constrained_layout=True, squeeze=False)
    d = 100 * np.asarray(data["frequency_error"])
    styles = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)))
    for ax, (title, names) in zip(axes.ravel(), groups, strict=False):
        if "quintic" in curves and "quintic" not in names:
            ax.semilogy(d, np.maximum(np.asarray(curves["quintic"]), 1e-8), color="0.6",
                        lw=2.5, alpha=0.6, label="quintic (reference)")
        for k, name in enumerate(names):
            y = np.maximum(np.asarray(curves[name]), 1e-8)
            ax.semilogy(d, y, color=f"C{k}", linestyle=styles[k % len(styles)], lw=1.4,
                        label=name)
        ax.set_title(title, fontsize=_FS + 1, loc="left")
        ax.set_ylim(1e-6, 1.0)
        ax.axvline(0.0, color="k", lw=0.6, alpha=0.5)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=_FS, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3,
                  frameon=False)
        ax.tick_params(labelsize=_FS)
    for ax in axes.ravel()[len(groups):]:
        ax.set_visible(False)
    for ax in axes.ravel():
        ax.set_xlabel("frequency error (ω − ω₀)/ω₀ [%]", fontsize=_FS)
    for ax in axes[:, 0]:
        ax.set_ylabel("residual per unit move [rad/rad]", fontsize=_FS)
    fig.suptitle(f"Sensitivity to a frequency error, t_f = {data['t_f_s']:g} s "
                 f"(ω₀ = {data['omega_rad_s']:.4g} rad/s): lower and flatter is more robust",
                 fontsize=_FS + 1)
    return fig


def torque_figure(data: dict[str, Any]):
    """Peak ideal motor torque vs duration, one curve per planner (colour × line style)."""
    import numpy as np

    plt = _plt()
    fig, ax = plt.subplots(figsize=(8.5, 4.5), constrained_layout=True)
    t = np.asarray(data["t_f_s"])
    for name, vals in data["peak_torque_Nm"].items():
        y = np.array([np.nan if v is None else v for v in vals], dtype=float)
        c, ls = _STYLES.get(name, (None, "-"))
        ax.semilogy(t, y, color=c, linestyle=ls, marker="o", ms=3, label=name)
    ax.set_xlabel("duration t_f [s]", fontsize=_FS)
    ax.set_ylabel("peak |τ_m| [N·m]", fontsize=_FS)
    ax.set_title("Peak ideal motor torque vs duration", fontsize=_FS + 1)
    ax.grid(True, which="both", alpha=0.3)
    ax.tick_params(labelsize=_FS)
    ax.legend(fontsize=_FS, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    return fig


_LABELS = {"residual_rad": "residual vibration [rad]",
           "convergence_time_s": "convergence time [s]",
           "peak_torque_Nm": "peak |τ_m| [N·m]", "max_error_rad": "max |e1| [rad]",
           "iae_rad_s": "IAE ∫|e1| dt [rad·s]",
           "chattering_Nm": "chattering: RMS Δτ after t_f [N·m]"}


def is_constant(hist: dict[str, list[float]], rtol: float = 1e-6) -> bool:
    """Whether a histogram ``{edges, counts}`` holds one value (all samples equal, to a
    relative width ``rtol`` of the range)."""
    edges = hist["edges"]
    lo, hi = float(edges[0]), float(edges[-1])
    return hi - lo <= rtol * max(abs(lo), abs(hi), 1e-300) or hi - lo <= 1e-300 or (
        sum(1 for c in hist["counts"] if c) == 1 and hi - lo <= 1e-9 * max(1.0, abs(lo)))


def _distinct_formatter():
    """Tick labels with the fewest significant digits (>= 3) that keep them distinct."""
    from matplotlib.ticker import Formatter

    class _Distinct(Formatter):
        def __call__(self, x, pos=None):
            return f"{x:.3g}"

        def format_ticks(self, values):
            for digits in range(3, 12):
                labels = [f"{v:.{digits}g}" for v in values]
                if len(set(labels)) == len(labels):
                    return labels
            return labels

    return _Distinct()


def montecarlo_figure(histograms: dict[str, dict[str, dict[str, list[float]]]], *,
                      title: str = "", notes: dict[str, str] | None = None):
    """Histograms: one row per controller, one panel per metric (own bins).

    The histograms are the precomputed ``{edges, counts}`` (one ``Axes.stairs`` artist per
    panel). A metric whose samples are all equal is drawn as one bar at that value with the
    value written in the panel (no empty panel); tick labels never use an offset and have
    as many digits as it takes to tell them apart. ``notes`` maps a metric name to a
    sentence shown in its constant panels (why it is constant).

    Built on :class:`matplotlib.figure.Figure` with a fixed layout: no pyplot import and no
    layout solver (the figure of a fresh ``flexjoint montecarlo --out`` process is part of
    its wall time).
    """
    import numpy as np
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    metrics = sorted({m for c in histograms.values() for m in c},
                     key=lambda m: list(_LABELS).index(m) if m in _LABELS else len(_LABELS))
    ncol = max(1, len(metrics))
    nrow = max(1, len(histograms))
    w, h = max(8.5, 2.4 * ncol), 2.3 * nrow + 0.6
    fig = Figure(figsize=(w, h))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    top = 1.0 - (0.45 if title else 0.15) / h
    fig.subplots_adjust(left=0.75 / w, right=1.0 - 0.45 / w, bottom=0.5 / h, top=top,
                        wspace=0.3, hspace=0.45)
    for i, (ctrl, hs) in enumerate(histograms.items()):
        for k, (ax, m) in enumerate(zip(axes[i], metrics, strict=False)):
            ax.tick_params(labelsize=_FS)
            if m in hs:
                edges = np.asarray(hs[m]["edges"], dtype=float)
                counts = np.asarray(hs[m]["counts"])
                n = int(counts.sum())
                if is_constant(hs[m]):
                    v = float(edges[0])
                    width = max(abs(v), 1.0) * 0.05
                    ax.bar([v], [n], width=width, color=f"C{i}", alpha=0.6)
                    ax.set_xlim(v - 10 * width, v + 10 * width)
                    text = f"all {n} samples\n= {v:.6g}"
                    if notes and m in notes:
                        text += "\n" + notes[m]
                    ax.text(0.5, 0.55, text, transform=ax.transAxes, ha="center",
                            va="center", fontsize=_FS,
                            bbox=dict(boxstyle="round", fc="white", ec="0.7"))
                else:
                    ax.stairs(counts, edges, color=f"C{i}", fill=True, alpha=0.6)
            else:
                ax.text(0.5, 0.5, "no finite values", transform=ax.transAxes, ha="center",
                        va="center", fontsize=_FS)
            ax.xaxis.set_major_locator(MaxNLocator(3))
            ax.xaxis.set_major_formatter(_distinct_formatter())
            _no_offset(ax)
            ax.set_xlabel(_LABELS.get(m, m), fontsize=_FS)
            if k == 0:
                ax.set_ylabel(f"{ctrl}: samples", fontsize=_FS)
    if title:
        fig.suptitle(title, fontsize=_FS + 1)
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
    if getattr(fig.canvas, "manager", None) is not None:    # a pyplot figure: release it
        import matplotlib.pyplot as plt

        plt.close(fig)
