"""Figures of the paper, regenerated from :class:`~flexjoint.experiments.reproduction.FigureData`.

Presentation layer: every function returns a :class:`matplotlib.figure.Figure` built
directly (no pyplot, no global backend state, safe in tests and threads); the caller
saves it. Axes carry units; angles are shown in degrees, as in the paper.

Readability rules every figure follows (the report shows them at about their own size,
``FIGURE_WIDTH_IN`` × ``figure_bytes``' 110 dpi ≈ the report's column):

* legends sit outside the axes (above or beside the panels), never on the data;
* no text is smaller than :data:`MIN_FONT_PT` (checked by :func:`smallest_font_pt`);
* symbols as in the paper (ε6, η, ϑ, e1, e2, s, τ); no matplotlib offset text;
* a signal that chatters (the finite-time control once e1 ≈ 0) is drawn as its min-max
  envelope per time bin, with a zoomed inset of the raw signal.

``FIGURE_FUNCTIONS`` maps each figure key of
:data:`flexjoint.experiments.reproduction.FIGURE_KEYS` to its function;
:func:`make_figure` dispatches and :func:`figure_bytes` renders to PNG/SVG/PDF bytes.
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable

import numpy as np
from matplotlib.figure import Figure

from flexjoint.errors import InvalidParameterError

__all__ = [
    "FIGURE_FUNCTIONS",
    "FIGURE_WIDTH_IN",
    "MIN_FONT_PT",
    "make_figure",
    "figure_bytes",
    "smallest_font_pt",
    "min_max_envelope",
    "plot_fe1",
    "plot_fe1_derivative",
    "plot_plans",
    "plot_pso_residual",
    "plot_tracking",
    "plot_fixed_time_property",
]

_FORMATS = ("png", "svg", "pdf")
#: width of a full-width figure [in] (≈ the report's 940 px column at 110 dpi)
FIGURE_WIDTH_IN = 8.5
#: smallest font size used in any figure [pt]
MIN_FONT_PT = 9.0
_FS = MIN_FONT_PT
_FIXED = dict(color="C0", lw=1.4, zorder=4)
_FINITE = dict(color="C1", lw=1.1, ls="--", zorder=3)


def _cols(fd, table: str = ""):
    return fd.tables[table]


def _series(cols: dict, prefix: str):
    """(label, column) pairs whose name starts with ``prefix``, in insertion order."""
    return [(name[len(prefix):], col) for name, col in cols.items() if name.startswith(prefix)]


def _symbols(text: str) -> str:
    """Curve labels with the paper's symbols (CSV names keep ASCII)."""
    return text.replace("eps6", "ε6").replace("eta0", "η0")


def _degree_axis(ax) -> None:
    """Secondary top axis in degrees for an axis in radians (f_e1 is defined in rad)."""
    sec = ax.secondary_xaxis("top", functions=(np.degrees, np.radians))
    sec.set_xlabel("e1 [deg]", fontsize=_FS)
    sec.tick_params(labelsize=_FS)


def _all_axes(fig: Figure):
    """Every axes of ``fig`` including insets and secondary axes."""
    out = []
    stack = list(fig.axes)
    while stack:
        ax = stack.pop()
        out.append(ax)
        stack.extend(getattr(ax, "child_axes", []))
    return out


def _no_offset(ax) -> None:
    """Plain tick labels: no '1e-7 + 2.63e2' offset or scientific multiplier text."""
    from matplotlib.ticker import ScalarFormatter

    for axis in (ax.xaxis, ax.yaxis):
        fmt = axis.get_major_formatter()
        if isinstance(fmt, ScalarFormatter):
            fmt.set_useOffset(False)


def _finish(fig: Figure, title: str) -> Figure:
    """Minimum font sizes everywhere, no offset text.

    ``title`` is not drawn (the report and the docs give each figure its heading; a
    suptitle repeated it): it is kept as the figure's label (``fig.get_label()``), which
    :func:`figure_bytes` writes into the PNG/SVG/PDF metadata as the title."""
    from flexjoint.presentation.formulas import mathify

    fig.set_label(title)
    mathify(fig)
    for ax in _all_axes(fig):
        ax.tick_params(labelsize=_FS)
        for lab in (ax.xaxis.label, ax.yaxis.label):
            lab.set_fontsize(max(_FS, lab.get_fontsize()))
        ax.title.set_fontsize(max(_FS, ax.title.get_fontsize()))
        _no_offset(ax)
        for t in ax.texts:
            t.set_fontsize(max(_FS, t.get_fontsize()))
    for leg in fig.legends + [a.get_legend() for a in _all_axes(fig) if a.get_legend()]:
        for t in leg.get_texts():
            t.set_fontsize(max(_FS, t.get_fontsize()))
    return fig


def smallest_font_pt(fig: Figure) -> float:
    """Smallest font size [pt] of any visible text of ``fig`` (after drawing it)."""
    from matplotlib.text import Text

    fig.canvas.draw()  # creates the tick labels
    sizes = [t.get_fontsize() for t in fig.findobj(Text)
             if t.get_visible() and t.get_text().strip()]
    return float(min(sizes)) if sizes else math.inf


def _legend_top(fig: Figure, handles=None, labels=None, ncol: int = 3,
                where: str = "outside lower center") -> None:
    """One figure legend below the panels, outside every axes (the suptitle is above)."""
    if handles is None:
        handles, labels = [], []
        for ax in fig.axes:
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                if lab not in labels and not lab.startswith("_"):
                    handles.append(h)
                    labels.append(lab)
    fig.legend(handles, labels, loc=where, ncol=ncol, fontsize=_FS, frameon=False)


def _legend_right(ax, **kw) -> None:
    """Legend beside the axes (outside, on the right)."""
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=_FS, frameon=False,
              **kw)


def min_max_envelope(t, y, bin_s: float):
    """Per time bin of ``bin_s`` seconds: (bin centres, min, max) of ``y``.

    Shows a chattering signal as the band it fills instead of a solid block of lines.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 2:
        return t, y, y
    step = max(1, int(round(bin_s / max(float(np.median(np.diff(t))), 1e-15))))
    n = t.size // step * step
    tb = t[:n].reshape(-1, step)
    yb = y[:n].reshape(-1, step)
    tc, lo, hi = tb.mean(axis=1), yb.min(axis=1), yb.max(axis=1)
    if n < t.size:  # tail bin
        tc = np.append(tc, t[n:].mean())
        lo = np.append(lo, y[n:].min())
        hi = np.append(hi, y[n:].max())
    return tc, lo, hi


def _chatter_start(t, y, bin_s: float, flips: float = 0.3) -> float | None:
    """First time after which ``y`` chatters in every bin of ``bin_s`` seconds (its first
    difference changes sign at >= ``flips`` of the samples); ``None`` if it never does."""
    t = np.asarray(t, dtype=float)
    dy = np.diff(np.asarray(y, dtype=float))
    flip = np.concatenate([[False], np.sign(dy[1:]) * np.sign(dy[:-1]) < 0, [False]])
    step = max(2, int(round(bin_s / max(float(np.median(np.diff(t))), 1e-15))))
    n = flip.size // step * step
    if n == 0:
        return None
    rate = flip[:n].reshape(-1, step).mean(axis=1)
    bad = rate >= flips
    if not bad[-1]:
        return None
    quiet = np.nonzero(~bad)[0]
    k = quiet[-1] + 1 if quiet.size else 0
    return float(t[k * step])


def _free_box(ax, series, width: float, height: float, *, top: float = 0.98,
              exclude=()):
    """The axes-fraction box (x0, y0, w, h) from a grid of candidates that covers the fewest
    data points of ``series`` (list of (t, y) pairs) and none of the ``exclude`` boxes; the
    axis limits must be final. Returns (box, number of points covered)."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    pts = [((np.asarray(t) - x0) / (x1 - x0), (np.asarray(y) - y0) / (y1 - y0))
           for t, y in series]
    best, score = None, math.inf
    for by in np.linspace(top - height, 0.03, 5):
        for bx in np.linspace(0.03, 0.97 - width, 5):
            if any(bx < ex + ew and ex < bx + width and by < ey + eh and ey < by + height
                   for ex, ey, ew, eh in exclude):
                continue
            n = sum(int(np.sum((px > bx - 0.01) & (px < bx + width + 0.01)
                               & (py > by - 0.01) & (py < by + height + 0.01)))
                    for px, py in pts)
            if n < score:
                best, score = (float(bx), float(by), width, height), n
    return best, score


def _note(ax, text: str, series, *, width: float = 0.6, height: float = 0.3,
          exclude=()) -> tuple:
    """Explanatory text in the emptiest part of the panel (never on the curves)."""
    box, _ = _free_box(ax, series, width, height, exclude=exclude)
    ax.text(box[0], box[1] + box[3], text, transform=ax.transAxes, va="top", ha="left",
            fontsize=_FS, color="0.25", zorder=7,
            bbox=dict(boxstyle="round,pad=0.25", fc="white", ec="0.8", alpha=0.9))
    return box


# ----------------------------------------------------------------------------- Figs. 3, 4
def plot_fe1(fd) -> Figure:
    """Fig. 3: f_e1 versus e1 (corrected C¹ eq. 50, and eq. 50 as printed)."""
    c = _cols(fd)
    fig = Figure(figsize=(6.5, 4.6), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(c["e1_rad"], c["fe1_corrected"], label="f_e1, C¹-corrected eq. 50 (used)")
    ax.plot(c["e1_rad"], c["fe1_literal_eq50"], "--", label="eq. 50 as printed (jumps at ±ξ)")
    xi = fd.meta.get("xi")
    if xi is not None:
        for x in (-xi, xi):
            ax.axvline(x, color="0.5", lw=0.8, ls=":", label="±ξ" if x > 0 else None)
    ax.set_xlabel("e1 [rad]")
    _degree_axis(ax)
    ax.set_ylabel("f_e1 [rad^(1−α)]")
    ax.grid(True, alpha=0.3)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=3,
               fontsize=_FS, frameon=False)
    return _finish(fig, f"{fd.paper_ref}: {fd.title} (α = {fd.meta['alpha']}, ξ = {xi})")


def plot_fe1_derivative(fd) -> Figure:
    """Fig. 4: ∂f_e1/∂e1 (ḟ_e1 = (∂f_e1/∂e1)·e2, eq. 51), corrected and as printed."""
    c = _cols(fd)
    fig = Figure(figsize=(6.5, 4.6), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(c["e1_rad"], c["dfe1_de1_corrected"], label="C¹-corrected (used)")
    if "dfe1_de1_literal_eq51" in c:
        ax.plot(c["e1_rad"], c["dfe1_de1_literal_eq51"], "--",
                label="eq. 50/51 as printed (slope jumps at ±ξ)")
    ax.set_xlabel("e1 [rad]")
    _degree_axis(ax)
    ax.set_ylabel("∂f_e1/∂e1 [rad^(−α)]")
    ax.grid(True, alpha=0.3)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=2,
               fontsize=_FS, frameon=False)
    return _finish(fig, f"{fd.paper_ref}: {fd.title}")


# ----------------------------------------------------------------------------- Figs. 5-7
def plot_plans(fd) -> Figure:
    """Figs. 5-7: angle, velocity and acceleration of planned trajectories (3 panels).

    Columns ``t_s_<label>`` give each curve's own time grid; ``angle_deg_<label>``,
    ``velocity_deg_s_<label>``, ``acceleration_deg_s2_<label>`` its samples. Each curve is
    drawn with the rest before t = 0 and after t_f, so that a jump of the acceleration at
    the start or end of the motion (the cubic spline's, Fig. 7) shows as a vertical step.
    """
    c = _cols(fd)
    fig = Figure(figsize=(FIGURE_WIDTH_IN, 3.9), layout="constrained")
    axes = fig.subplots(1, 3)
    specs = (("angle_deg_", "angle [deg]", "(a) angle"),
             ("velocity_deg_s_", "velocity [deg/s]", "(b) velocity"),
             ("acceleration_deg_s2_", "acceleration [deg/s²]", "(c) acceleration"))
    names = fd.meta.get("labels")
    t_end = max(float(np.max(c[k])) for k in c if k.startswith("t_s_"))
    pad = 0.1 * t_end
    jumps = []
    for ax, (prefix, ylabel, title) in zip(axes, specs, strict=True):
        series = _series(c, prefix)
        shown = names if names and len(names) == len(series) else [
            lab.replace("_", " ") for lab, _ in series]
        for k, ((label, col), text) in enumerate(zip(series, shown, strict=True)):
            t = np.asarray(c["t_s_" + label])
            y = np.asarray(col)
            rest0 = y[0] if prefix == "angle_deg_" else 0.0
            rest1 = y[-1] if prefix == "angle_deg_" else 0.0
            tt = np.concatenate([[t[0] - pad, t[0]], t, [t[-1], t_end + pad]])
            yy = np.concatenate([[rest0, rest0], y, [rest1, rest1]])
            ax.plot(tt, yy, color=f"C{k}", label=_symbols(text), lw=1.3)
            if prefix == "acceleration_deg_s2_" and abs(y[0]) > 1e-9 * max(1.0, np.abs(y).max()):
                jumps.append((t[0], y[0], _symbols(text), f"C{k}"))
        ax.axvline(0.0, color="0.5", lw=0.8, ls=":",
                   label="t = 0: the motion starts (at rest before)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.set_xlim(-pad, t_end + pad)
    for t0, a0, text, col in jumps[:1]:
        ax = axes[2]
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi + 0.35 * (hi - lo))
        ax.annotate(f"{text.split(' [')[0]}:\njumps 0 → {a0:.3g} deg/s²\nat t = 0 "
                    "(infinite jerk)",
                    xy=(t0, a0), xytext=(0.3, 0.97), textcoords="axes fraction", va="top",
                    fontsize=_FS, color=col,
                    arrowprops=dict(arrowstyle="->", color=col, lw=1.0))
    _legend_top(fig, ncol=min(3, len(axes[0].lines)))
    return _finish(fig, f"{fd.paper_ref}: {fd.title}")


# ----------------------------------------------------------------------------- Fig. 8
def _legend_label(column: str) -> str:
    """CSV column suffix -> legend text ('Table_2_t_f_0.56_s_eps6_1' -> 'Table 2 t_f = 0.56 s
    ε6 = 1')."""
    text = column.replace("_", " ")
    text = text.replace("t f ", "t_f = ").replace("eps6 ", "ε6 = ")
    return text.replace(" s ε6", " s, ε6")


def plot_pso_residual(fd) -> Figure:
    """Fig. 8: (a) PSO convergence, (b) Table 2 residuals, (c) HOTP vs cubic residual.

    The optimum found here is an exact zero of the residual, so its curve is a flat line at
    0: it is drawn black, dashed and on top, so no other curve hides it.
    """
    fig = Figure(figsize=(FIGURE_WIDTH_IN, 9.0), layout="constrained")
    axes = fig.subplots(3, 1)
    p = fd.tables["pso"]
    axes[0].semilogy(p["iteration"], np.maximum(p["best_normalised_amplitude"], 1e-16), "o-",
                     ms=3, label="best A of the swarm")
    axes[0].set_xlabel("PSO iteration")
    axes[0].set_ylabel("best residual A per\nunit move [–]")
    axes[0].set_title(f"(a) PSO history: optimum ε6 = {fd.meta['eps6_opt']:.4g}, "
                      f"t_f = {fd.meta['t_f_opt_s']:.4f} s (the residual falls to ≈ 0: an "
                      "exact zero)", loc="left")
    _legend_right(axes[0])
    titles = {"b": "(b) residual link vibration for the Table 2 parameters",
              "c": "(c) HOTP vs cubic spline at the paper's t_f = 2.928 s"}
    for ax, table, letter in ((axes[1], "table2", "b"), (axes[2], "hotp_vs_cubic", "c")):
        c = fd.tables[table]
        k = 1
        for label, col in _series(c, "deviation_deg_"):
            text = _legend_label(label)
            if "optimum this work" in text:
                ax.plot(c["t_after_tf_s"], col, color="k", ls=(0, (4, 2)), lw=1.8, zorder=6,
                        label="HOTP optimum, this work (≈ 0)")
            else:
                ax.plot(c["t_after_tf_s"], col, color=f"C{k}", lw=1.1, label=text)
                k += 1
        ax.set_xlabel("t − t_f [s]")
        ax.set_ylabel("η − ηf [deg]")
        if letter == "b":  # 9° and 0.07° oscillations in one panel
            ax.set_yscale("symlog", linthresh=0.02, linscale=0.6)
            # decades only from 0.1 on: 0.01 and -0.01 sit 0.6 decade-widths from 0 and
            # their labels would overlap the 0 label
            from matplotlib.ticker import FixedLocator, NullLocator

            lim = float(np.nanmax(np.abs(np.concatenate(
                [np.asarray(col, float) for _, col in _series(c, "deviation_deg_")]))))
            dec = [10.0 ** k for k in range(-1, int(math.ceil(math.log10(max(lim, 0.1)))) + 1)]
            ax.yaxis.set_major_locator(FixedLocator([-d for d in dec[::-1]] + [0.0] + dec))
            ax.yaxis.set_minor_locator(NullLocator())
            ax.set_ylabel("η − ηf [deg] (symlog:\nlinear within ±0.02°)")
        ax.set_title(titles[letter], loc="left")
        _legend_right(ax)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return _finish(fig, f"{fd.paper_ref}: {fd.title}")


# ----------------------------------------------------------------------------- Figs. 9-12
def _chatter_panel(ax, t, fixed, finite, *, bin_s: float, zoom_s: float,
                   skip_s: float = 0.0):
    """Fixed-time curve, finite-time min-max envelope, raw zoom inset where it chatters.

    The y-limits are those of the data (no room is added for the inset); the inset goes
    into the emptiest box of the panel and carries its own label (time window) inside it,
    with no connector lines (they would cross the neighbouring panels). ``skip_s`` > 0
    scales the y axis to the data after the first ``skip_s`` seconds (the catch-up peak
    at t = 0 then runs off the top and is quoted in a note). Returns the inset's box
    (axes fraction, with its right tick labels) or ``None``."""
    tc, lo, hi = min_max_envelope(t, finite, bin_s)
    ax.fill_between(tc, lo, hi, color="C1", alpha=0.35, lw=0, zorder=2,
                    label=f"finite-time: min-max band per {1000 * bin_s:g} ms")
    ax.plot(tc, 0.5 * (lo + hi), **_FINITE, label="finite-time NTSMC")
    ax.plot(t, fixed, **_FIXED, label="fixed-time NTSMC")
    ax.set_xlim(t[0], t[-1])
    if skip_s > 0:
        ys = np.concatenate([fixed[t >= t[0] + skip_s], lo[tc >= t[0] + skip_s],
                             hi[tc >= t[0] + skip_s]])
        ys = ys[np.isfinite(ys)]
        if ys.size:
            pad = 0.08 * max(float(ys.max() - ys.min()), 1e-12)
            ax.set_ylim(float(ys.min()) - pad, float(ys.max()) + pad)
    start = _chatter_start(t, finite, 0.01)
    if start is None:
        return None
    series = [(t, fixed), (tc, lo), (tc, hi)]
    w, h = 0.4, 0.3
    box, n = _free_box(ax, series, w, h, top=0.97)
    if n > 0:  # no empty box: make a little room above the data (never more than 35 %)
        y_lo, y_hi = ax.get_ylim()
        ax.set_ylim(y_lo, y_hi + 0.35 * (y_hi - y_lo))
        box, n = _free_box(ax, series, w, h, top=0.97)
    t_zoom = min(start + 0.3 * (t[-1] - start), t[-1] - zoom_s)
    m = (t >= t_zoom) & (t <= t_zoom + zoom_s)
    ins = ax.inset_axes(box)
    ins.plot(t[m], finite[m], color="C1", lw=0.8, marker=".", ms=2)
    ins.plot(t[m], fixed[m], color="C0", lw=1.0)
    ins.set_xticks([])
    ins.yaxis.tick_right()
    ins.tick_params(labelsize=_FS)
    ins.grid(True, alpha=0.3)
    from matplotlib.ticker import MaxNLocator

    y_win = np.concatenate([finite[m], fixed[m]])
    lo_i, hi_i = float(np.min(y_win)), float(np.max(y_win))
    ticks = [v for v in MaxNLocator(3).tick_values(lo_i, hi_i) if lo_i <= v <= hi_i]
    ins.set_yticks(ticks)
    span = max(hi_i - lo_i, 1e-12)
    ins.set_ylim(lo_i - 0.08 * span, hi_i + 0.55 * span)    # room for the label inside
    ins.text(0.03, 0.96, f"raw, {1000 * zoom_s:g} ms at t = {t_zoom:.2f} s",
             transform=ins.transAxes, va="top", ha="left", fontsize=_FS, color="0.2",
             bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.85))
    # the inset with its right tick labels, for placing notes around it
    return (box[0], box[1], box[2] + 0.16, box[3])


def _peak_note(ax, t, y, unit: str, series, exclude=()) -> None:
    """Note the peak of ``y`` (the initial catch-up) in a free spot."""
    k = int(np.argmax(np.abs(y)))
    lo, hi = ax.get_ylim()
    off = "" if lo <= y[k] <= hi else ", off scale"
    _note(ax, f"peak {y[k]:.3g} {unit}\nat t = {t[k]:.3f} s{off}", series, width=0.34,
          height=0.17, exclude=exclude)


def plot_tracking(fd) -> Figure:
    """Figs. 9-12: six panels, fixed-time vs finite-time NTSMC.

    (a) motor angle with the reference, (b) E = η − ϑ, (c) e1, (d) e2, (e) control input as
    motor torque τ [N·m] (u = −τ/J_m in the title, no inverted second axis), (f) s. The finite-time
    e2 and τ chatter once e1 ≈ 0; they are drawn as min-max envelopes with a raw-signal
    inset. Notes in the emptiest part of each panel say what to look at.
    """
    c = _cols(fd)
    t = np.asarray(c["t_s"])
    meta = fd.meta
    fig = Figure(figsize=(FIGURE_WIDTH_IN, 10.5), layout="constrained")
    axes = fig.subplots(3, 2).ravel()
    a, b, c1, d, e, f = axes
    col = {k: np.asarray(v) for k, v in c.items()}
    a.plot(t, col["reference_deg"], color="k", lw=0.9, ls=":", zorder=5,
           label="optimal reference ϑ̃ (eq. 58)")
    a.plot(t, col["theta_deg_fixed"], **_FIXED, label="fixed-time NTSMC")
    a.plot(t, col["theta_deg_finite"], **_FINITE, label="finite-time NTSMC")
    a.set_ylabel("motor angle ϑ [deg]")
    a.set_title("(a) motor angle and reference", loc="left")
    for ax, key, ylabel, title in (
            (b, "E_deg_", "E = η − ϑ [deg]", "(b) residual vibration E = η − ϑ"),
            (c1, "e1_deg_", "position error e1 [deg]", "(c) position error e1 = ϑ̃ − ϑ"),
            (f, "s_rad_s_", "sliding surface s [rad/s]", "(f) sliding surface s")):
        ax.plot(t, col[key + "fixed"], **_FIXED)
        ax.plot(t, col[key + "finite"], **_FINITE)
        ax.set_ylabel(ylabel)
        ax.set_title(title, loc="left")
    for ax in axes:
        ax.set_xlim(t[0], t[-1])
    t_f = meta.get("t_f_s")
    if t_f:
        for ax in (a, b):
            ax.axvline(t_f, color="0.4", lw=0.8, ls="-.",
                       label=f"end of the plan t_f = {t_f:g} s" if ax is a else None)
    eta0 = meta.get("eta0_deg")
    pair = (t, col["theta_deg_fixed"]), (t, col["theta_deg_finite"]), (t, col["reference_deg"])
    if eta0:
        _note(a, f"plant starts at rest at 0°:\ne1(0) = η0 = {eta0:g}°", pair, width=0.5,
              height=0.2)
    w = meta.get("omega_rad_s")
    sb = [(t, col["E_deg_fixed"]), (t, col["E_deg_finite"])]
    lo_b, hi_b = b.get_ylim()
    b.set_ylim(lo_b, hi_b + 0.45 * (hi_b - lo_b))
    if w:
        _note(b, f"the undamped link rings at ω = {w:.3g} rad/s\n(period "
                 f"{2 * math.pi / w:.2f} s), excited by the\nfast catch-up; it never decays",
              sb, width=0.75, height=0.27)
    sc = [(t, col["e1_deg_fixed"]), (t, col["e1_deg_finite"])]
    tol_deg = math.degrees(meta.get("tol_e1_rad", 1e-3))
    settle = []
    for lab in ("fixed", "finite"):
        above = np.nonzero(np.abs(col["e1_deg_" + lab]) >= tol_deg)[0]
        settle.append("not within the run" if above.size and above[-1] + 1 >= t.size
                      else f"{t[above[-1] + 1] if above.size else t[0]:.2f} s")
    _note(c1, f"|e1| < {math.radians(tol_deg):g} rad from t = {settle[0]}\n(fixed-time), "
              f"{settle[1]} (finite-time)", sc, width=0.62, height=0.2)
    bin_s = max(0.02, 20 * float(np.median(np.diff(t))))
    box = _chatter_panel(d, t, col["e2_deg_s_fixed"], col["e2_deg_s_finite"],
                         bin_s=bin_s, zoom_s=0.02)
    d.set_ylabel("velocity error e2 [deg/s]")
    d.set_title("(d) velocity error e2 = de1/dt", loc="left")
    tau_fx, tau_fn, J_m = c.get("tau_Nm_fixed"), c.get("tau_Nm_finite"), meta.get("J_m")
    if tau_fx is not None and tau_fn is not None:
        # the y axis follows the torque after the catch-up (2 % of the horizon): the
        # t = 0 peak (hundreds of N·m for a few ms) would squeeze everything else into
        # a sliver; the note quotes it
        ybox = _chatter_panel(e, t, np.asarray(tau_fx), np.asarray(tau_fn), bin_s=bin_s,
                              zoom_s=0.02, skip_s=0.02 * float(t[-1] - t[0]))
        e.set_ylabel("control input: torque τ [N·m]")
        # u = −τ/J_m is a fixed multiple of τ: a second axis for it would run downwards
        # (the minus sign); the title gives the conversion instead
        e.set_title("(e) control input: motor torque τ = −J_m·u" if J_m else
                    "(e) control input: motor torque τ", loc="left")
        se = [(t, np.asarray(tau_fx)), (t, np.asarray(tau_fn))]
        _peak_note(e, t, np.asarray(tau_fx), "N·m (fixed)", se,
                   exclude=[ybox] if ybox else ())
    else:  # data without torque columns
        _chatter_panel(e, t, col["u_rad_s2_fixed"], col["u_rad_s2_finite"], bin_s=bin_s,
                       zoom_s=0.02)
        e.set_ylabel("control input u = −τ/J_m [rad/s²]")
    sd = [(t, col["e2_deg_s_fixed"]), (t, col["e2_deg_s_finite"])]
    _peak_note(d, t, col["e2_deg_s_fixed"], "deg/s (fixed)", sd, exclude=[box] if box else ())
    T_s = meta.get("T_s_s")
    if T_s:
        f.axvline(T_s, color="tab:red", lw=0.8, ls=":", label="T_s (s = 0 guaranteed by then)")
    sf = [(t, col["s_rad_s_fixed"]), (t, col["s_rad_s_finite"])]
    _note(f, "finite-time s ≡ 0: its integral\nstate starts at 0, so s(0) = e2(0) = 0,\n"
             "and ds/dt = −κ1·tanh(15 s) − κ2·s\nkeeps it there", sf, width=0.7, height=0.36)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    for ax in axes:
        ax.set_xlabel("t [s]")
    _legend_top(fig, ncol=3)
    return _finish(fig, f"{fd.paper_ref}: {fd.title}")


# ----------------------------------------------------------------------------- sweep
def plot_fixed_time_property(fd) -> Figure:
    """Convergence time versus initial error, both controllers, with the derived bound."""
    c = _cols(fd)
    x = c["e1_0_deg"]
    horizon = fd.meta["horizon_s"]
    fig = Figure(figsize=(6.8, 5.4), layout="constrained")
    ax = fig.add_subplot()
    for key, label, marker in (("t_conv_fixed_s", "fixed-time NTSMC", "o"),
                               ("t_conv_finite_s", "finite-time NTSMC", "s")):
        y = c[key]
        ok = np.isfinite(y)
        line, = ax.plot(x[ok], y[ok], marker + "-", label=label, zorder=4)
        if np.any(~ok):
            ax.plot(x[~ok], np.full((~ok).sum(), horizon), marker, mfc="none",
                    color=line.get_color(), label=f"{label}: not converged by {horizon:g} s")
    if "t_within_xi_fixed_s" in c:
        ax.plot(x, c["t_within_xi_fixed_s"], "^:", ms=4, color="0.4",
                label=f"fixed-time: time to |e1| ≤ ξ = {fd.meta.get('xi_rad', float('nan')):g} rad")
    ax.plot(x, c["bound_fixed_s"], "k--", lw=1, label="proven bound, |e1| < tol")
    if "region_bound_fixed_s" in c:
        ax.plot(x, c["region_bound_fixed_s"], "k-.", lw=1, label="proven bound, |e1| ≤ ξ")
    ax.axhline(fd.meta["T_s_s"], color="tab:red", lw=0.8, ls=":",
               label="T_s (Theorem 7's claim for |e1| ≤ ξ)")
    ax.set_xlabel("initial tracking error e1(0) [deg]")
    ax.set_ylabel(f"time to |e1| < {fd.meta['tol_e1_rad']:g} rad [s]")
    ax.grid(True, alpha=0.3)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=2,
               fontsize=_FS, frameon=False)
    return _finish(fig, f"Fixed-time property: {fd.title}")


FIGURE_FUNCTIONS: dict[str, Callable] = {
    "fig03_fe1": plot_fe1,
    "fig04_fe1_derivative": plot_fe1_derivative,
    "fig05_hotp_case1": plot_plans,
    "fig06_hotp_case2": plot_plans,
    "fig07_hotp_vs_cubic": plot_plans,
    "fig08_pso_residual": plot_pso_residual,
    "fig09_track_eta5_ts1": plot_tracking,
    "fig10_track_eta5_ts2": plot_tracking,
    "fig11_track_eta15_ts1": plot_tracking,
    "fig12_track_eta15_ts2": plot_tracking,
    "fixed_time_property": plot_fixed_time_property,
}


def make_figure(fd) -> Figure:
    """The figure for one :class:`FigureData` (dispatch on ``fd.key``)."""
    try:
        fn = FIGURE_FUNCTIONS[fd.key]
    except KeyError:
        raise InvalidParameterError(
            f"no figure function for key {fd.key!r}; known: {', '.join(FIGURE_FUNCTIONS)}"
        ) from None
    return fn(fd)


def figure_bytes(fig: Figure, fmt: str = "png", *, dpi: int = 110) -> bytes:
    """Render ``fig`` to bytes in ``fmt`` (png, svg or pdf) without touching the disk.

    Identical figures give identical bytes (no creation date, fixed SVG id salt)."""
    if fmt not in _FORMATS:
        raise InvalidParameterError(
            f"format must be one of {', '.join(_FORMATS)}, got {fmt!r}; pick png, svg or pdf"
        )
    import matplotlib

    buf = io.BytesIO()
    # byte-identical output for identical figures: no dates, fixed SVG id salt
    meta = {"png": {"Software": None}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}
    if fig.get_label():
        meta[fmt]["Title"] = fig.get_label()
    with matplotlib.rc_context({"svg.hashsalt": "flexjoint"}):
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=meta[fmt])
    return buf.getvalue()
