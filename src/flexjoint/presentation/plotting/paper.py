"""Figures of the paper, regenerated from :class:`~flexjoint.experiments.reproduction.FigureData`.

Presentation layer: every function returns a :class:`matplotlib.figure.Figure` built
directly (no pyplot, no global backend state, safe in tests and threads); the caller
saves it. Axes carry units; angles are shown in degrees, as in the paper.

``FIGURE_FUNCTIONS`` maps each figure key of
:data:`flexjoint.experiments.reproduction.FIGURE_KEYS` to its function;
:func:`make_figure` dispatches and :func:`figure_bytes` renders to PNG/SVG/PDF bytes.
"""

from __future__ import annotations

import io
from collections.abc import Callable

import numpy as np
from matplotlib.figure import Figure

from flexjoint.errors import InvalidParameterError

__all__ = [
    "FIGURE_FUNCTIONS",
    "make_figure",
    "figure_bytes",
    "plot_fe1",
    "plot_fe1_derivative",
    "plot_plans",
    "plot_pso_residual",
    "plot_tracking",
    "plot_fixed_time_property",
]

_FORMATS = ("png", "svg", "pdf")


def _cols(fd, table: str = ""):
    return fd.tables[table]


def _series(cols: dict, prefix: str):
    """(label, column) pairs whose name starts with ``prefix``, in insertion order."""
    return [(name[len(prefix):], col) for name, col in cols.items() if name.startswith(prefix)]


def _degree_axis(ax) -> None:
    """Secondary top axis in degrees for an axis in radians (f_e1 is defined in rad)."""
    sec = ax.secondary_xaxis("top", functions=(np.degrees, np.radians))
    sec.set_xlabel("e1 [deg]", fontsize=8)


def _finish(fig: Figure, title: str) -> Figure:
    fig.suptitle(title, fontsize=10)
    return fig


def plot_fe1(fd) -> Figure:
    """Fig. 3: f_e1 versus e1 (corrected C¹ eq. 50, and eq. 50 as printed)."""
    c = _cols(fd)
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(c["e1_rad"], c["fe1_corrected"], label="f_e1 (C¹-corrected eq. 50)")
    ax.plot(c["e1_rad"], c["fe1_literal_eq50"], "--", label="eq. 50 as printed")
    xi = fd.meta.get("xi")
    if xi is not None:
        for x in (-xi, xi):
            ax.axvline(x, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("e1 [rad]")
    _degree_axis(ax)
    ax.set_ylabel("f_e1 [rad^(1−α)]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, f"{fd.paper_ref}: {fd.title} (α = {fd.meta['alpha']}, ξ = {xi})")


def plot_fe1_derivative(fd) -> Figure:
    """Fig. 4: ∂f_e1/∂e1 (ḟ_e1 = (∂f_e1/∂e1)·e2, eq. 51), corrected and as printed."""
    c = _cols(fd)
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(c["e1_rad"], c["dfe1_de1_corrected"], label="C¹-corrected")
    if "dfe1_de1_literal_eq51" in c:
        ax.plot(c["e1_rad"], c["dfe1_de1_literal_eq51"], "--", label="eq. 50/51 as printed")
    ax.set_xlabel("e1 [rad]")
    _degree_axis(ax)
    ax.set_ylabel("∂f_e1/∂e1 [rad^(−α)]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, f"{fd.paper_ref}: {fd.title}")


def plot_plans(fd) -> Figure:
    """Figs. 5-7: angle, velocity and acceleration of planned trajectories (3 panels).

    Columns ``t_s_<label>`` give each curve's own time grid; ``angle_deg_<label>``,
    ``velocity_deg_s_<label>``, ``acceleration_deg_s2_<label>`` its samples.
    """
    c = _cols(fd)
    fig = Figure(figsize=(12, 3.8), layout="constrained")
    axes = fig.subplots(1, 3)
    specs = (("angle_deg_", "angle [deg]"), ("velocity_deg_s_", "velocity [deg/s]"),
             ("acceleration_deg_s2_", "acceleration [deg/s²]"))
    names = fd.meta.get("labels")
    for ax, (prefix, ylabel), letter in zip(axes, specs, "abc", strict=True):
        series = _series(c, prefix)
        shown = names if names and len(names) == len(series) else [
            lab.replace("_", " ") for lab, _ in series]
        for (label, col), text in zip(series, shown, strict=True):
            ax.plot(c["t_s_" + label], col, label=text)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(f"({letter})", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    return _finish(fig, f"{fd.paper_ref}: {fd.title}")


def _legend_label(column: str) -> str:
    """CSV column suffix -> legend text ('Table_2_t_f_0.56_s_eps6_1' -> 'Table 2 t_f = 0.56 s
    ε6 = 1')."""
    text = column.replace("_", " ")
    return text.replace("t f ", "t_f = ").replace("eps6 ", "ε6 = ")


def plot_pso_residual(fd) -> Figure:
    """Fig. 8: (a) PSO convergence, (b) Table 2 residuals, (c) HOTP vs cubic residual."""
    fig = Figure(figsize=(13, 4), layout="constrained")
    axes = fig.subplots(1, 3)
    p = fd.tables["pso"]
    axes[0].semilogy(p["iteration"], np.maximum(p["best_normalised_amplitude"], 1e-16), "o-",
                     ms=3)
    axes[0].set_xlabel("PSO iteration")
    axes[0].set_ylabel("best residual amplitude per unit move A [–]")
    axes[0].set_title(f"(a) optimum ε6 = {fd.meta['eps6_opt']:.4g}, "
                      f"t_f = {fd.meta['t_f_opt_s']:.4f} s", fontsize=9)
    for ax, table, letter in ((axes[1], "table2", "b"), (axes[2], "hotp_vs_cubic", "c")):
        c = fd.tables[table]
        for label, col in _series(c, "deviation_deg_"):
            ax.plot(c["t_after_tf_s"], col, label=_legend_label(label), lw=1)
        ax.set_xlabel("t − t_f [s]")
        ax.set_ylabel("residual vibration η − ηf [deg]")
        ax.set_title(f"({letter})", fontsize=9)
        ax.legend(fontsize=6)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return _finish(fig, f"{fd.paper_ref}: {fd.title}")


def plot_tracking(fd) -> Figure:
    """Figs. 9-12: six panels, fixed-time vs finite-time NTSMC."""
    c = _cols(fd)
    t = c["t_s"]
    fig = Figure(figsize=(12, 9), layout="constrained")
    axes = fig.subplots(3, 2).ravel()
    styles = {"fixed": dict(label="fixed-time NTSMC", lw=1.2),
              "finite": dict(label="finite-time NTSMC", lw=1.0, ls="--")}
    axes[0].plot(t, c["reference_deg"], color="k", lw=0.8, ls=":", label="optimal reference ϑ̃")
    specs = (("theta_deg_", "(a) motor angle ϑ [deg]"), ("E_deg_", "(b) residual vibration "
             "E = η − ϑ [deg]"), ("e1_deg_", "(c) position error e1 [deg]"),
             ("e2_deg_s_", "(d) velocity error e2 [deg/s]"),
             ("u_rad_s2_", "(e) control input u = −τ/J_m [rad/s²]"),
             ("s_rad_s_", "(f) sliding surface s [rad/s]"))
    for ax, (prefix, ylabel) in zip(axes, specs, strict=True):
        for lab in ("fixed", "finite"):
            ax.plot(t, c[prefix + lab], **styles[lab])
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    return _finish(fig, f"{fd.paper_ref}: {fd.title}")


def plot_fixed_time_property(fd) -> Figure:
    """Convergence time versus initial error, both controllers, with the derived bound."""
    c = _cols(fd)
    x = c["e1_0_deg"]
    horizon = fd.meta["horizon_s"]
    fig = Figure(figsize=(6.5, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for key, label, marker in (("t_conv_fixed_s", "fixed-time NTSMC", "o"),
                               ("t_conv_finite_s", "finite-time NTSMC", "s")):
        y = c[key]
        ok = np.isfinite(y)
        line, = ax.plot(x[ok], y[ok], marker + "-", label=label)
        if np.any(~ok):
            ax.plot(x[~ok], np.full((~ok).sum(), horizon), marker, mfc="none",
                    color=line.get_color(), label=f"{label}: not converged by {horizon:g} s")
    if "t_within_xi_fixed_s" in c:
        ax.plot(x, c["t_within_xi_fixed_s"], "^:", ms=4, color="0.4",
                label=f"fixed-time: time to |e1| ≤ ξ = {fd.meta.get('xi_rad', float('nan')):g} rad")
    ax.plot(x, c["bound_fixed_s"], "k--", lw=1, label="derived bound, |e1| < tol")
    if "region_bound_fixed_s" in c:
        ax.plot(x, c["region_bound_fixed_s"], "k-.", lw=1, label="derived bound, |e1| ≤ ξ")
    ax.axhline(fd.meta["T_s_s"], color="tab:red", lw=0.8, ls=":",
               label="T_s (Theorem 7's claim for |e1| ≤ ξ)")
    ax.set_xlabel("initial tracking error e1(0) [deg]")
    ax.set_ylabel(f"time to |e1| ≤ {fd.meta['tol_e1_rad']:g} rad [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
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
    with matplotlib.rc_context({"svg.hashsalt": "flexjoint"}):
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=meta[fmt])
    return buf.getvalue()
