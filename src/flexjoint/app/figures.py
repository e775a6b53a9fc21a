"""The app's figure: five time histories and the residual-vibration landscape (matplotlib).

One :class:`matplotlib.figure.Figure` (no pyplot, so sessions never share state) is built
once per browser session and updated in place (``set_data`` on the existing artists), which
keeps a redraw well under the simulation-plus-redraw budget of 300 ms. Degrees on the axes
(labelled); the library's radians are converted here.
"""

from __future__ import annotations

import io
import math

import numpy as np

__all__ = ["Dashboard"]

_R2D = 180.0 / math.pi


class Dashboard:
    """3 × 2 panels: (a) motor & link angle with the reference, (b) E = η − ϑ, (c) e1,
    (d) motor torque τ_m, (e) sliding variable s, (f) residual landscape over (ε6, t_f).

    Parameters
    ----------
    width, height : float
        Figure size [inch].
    dpi : int
        PNG resolution of :meth:`png`.
    """

    def __init__(self, width: float = 11.0, height: float = 8.2, dpi: int = 80):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.dpi = dpi
        self.fig = Figure(figsize=(width, height), dpi=dpi, layout="constrained")
        FigureCanvasAgg(self.fig)
        ax = self.fig.subplots(3, 2)
        self.axes = ax.ravel()
        a = self.axes
        (self.l_ref,) = a[0].plot([], [], "k--", lw=1.2, label="reference ϑ̃")
        (self.l_motor,) = a[0].plot([], [], lw=1.4, label="motor ϑ")
        (self.l_link,) = a[0].plot([], [], lw=1.4, label="link η")
        a[0].legend(loc="lower right", fontsize=8)
        a[0].set_ylabel("angle [deg]")
        a[0].set_title("(a) motor and link angle", fontsize=10, loc="left")
        self.lines = {}
        for axis, key, title, unit in (
                (a[1], "E", "(b) residual vibration E = η − ϑ", "[deg]"),
                (a[2], "e1", "(c) motor tracking error e1 = ϑ̃ − ϑ", "[deg]"),
                (a[3], "tau", "(d) motor torque τ_m", "[N·m]"),
                (a[4], "s", "(e) sliding variable s", "[rad/s]")):
            (self.lines[key],) = axis.plot([], [], lw=1.2)
            axis.set_title(title, fontsize=10, loc="left")
            axis.set_ylabel(unit)
        self.tf_lines = [axis.axvline(0.0, color="0.6", lw=0.8, ls=":") for axis in a[:5]]
        for axis in a[:5]:
            axis.grid(True, alpha=0.3)
        for axis in a[:5]:      # every time panel says what its x axis is
            axis.set_xlabel("time t [s]")
        # landscape
        la = a[5]
        self.image = None
        self.colorbar = None
        (self.point,) = la.plot([], [], "o", ms=9, mfc="none", mec="red", mew=2,
                                label="current (ε6, t_f)")
        la.set_xlabel("ε6 [-]")
        la.set_ylabel("t_f [s]")
        la.set_title("(f) HOTP residual amplitude, true plant, closed form [deg, log10]",
                     fontsize=10, loc="left")
        self._landscape_key = None
        self.suptitle = self.fig.suptitle("", fontsize=11)

    # ------------------------------------------------------------------ update
    def update(self, outcome) -> None:
        """Redraw from a successful :class:`~flexjoint.app.model.Outcome`."""
        from flexjoint.app.model import landscape, landscape_bounds

        res, s = outcome.result, outcome.settings
        t = res.t
        self.l_ref.set_data(t, res.reference[0] * _R2D)
        self.l_motor.set_data(t, res.motor_angle * _R2D)
        self.l_link.set_data(t, res.link_angle * _R2D)
        self.lines["E"].set_data(t, res.E * _R2D)
        self.lines["e1"].set_data(t, res.e1 * _R2D)
        self.lines["tau"].set_data(t, res.tau)
        self.lines["s"].set_data(t, res.s)
        tf = outcome.reference.t_f
        for ln in self.tf_lines:
            ln.set_xdata([tf, tf])
        for axis in self.axes[:5]:
            axis.relim()
            axis.autoscale_view()
            axis.set_xlim(t[0], t[-1])
        # landscape over (eps6, t_f) for the true plant's frequency
        omega = outcome.plant.omega
        move = math.radians(s["etaf_deg"] - s["eta0_deg"])
        (lo, hi), (tlo, thi) = landscape_bounds(s)
        key = (omega, move, lo, hi, tlo, thi)
        if key != self._landscape_key:
            e, tt, amp = landscape(omega, move, eps6_range=(lo, hi), tf_range=(tlo, thi))
            z = np.log10(np.maximum(amp * _R2D, 1e-6))
            if self.image is None:
                self.image = self.axes[5].imshow(
                    z, origin="lower", aspect="auto", extent=(lo, hi, tlo, thi),
                    cmap="viridis", vmin=-4, vmax=max(1.0, float(np.nanmax(z))),
                    interpolation="nearest")
                self.colorbar = self.fig.colorbar(self.image, ax=self.axes[5],
                                                  label="log10 amplitude [deg]")
            else:
                self.image.set_data(z)
                self.image.set_extent((lo, hi, tlo, thi))
                self.image.set_clim(-4, max(1.0, float(np.nanmax(z))))
            self.axes[5].set_xlim(lo, hi)
            self.axes[5].set_ylim(tlo, thi)
            self._landscape_key = key
        on_map = s["plan"] in ("hotp", "quintic")
        eps = 0.0 if s["plan"] == "quintic" else s["eps6"]
        self.point.set_data([eps] if on_map else [], [s["tf"]] if on_map else [])
        m = outcome.metrics
        ct = m["convergence_time_s"]
        self.suptitle.set_text(
            f"{s['plan']} plan, {s['controller'].replace('_', '-')} NTSMC, "
            f"η0 = {s['eta0_deg']:g}° → ηf = {s['etaf_deg']:g}°, t_f = {tf:.4g} s:  "
            f"residual {m['residual_vibration_amplitude_rad'] * _R2D:.4g}°, convergence "
            f"{'never' if ct is None else f'{ct:.4g} s'}, peak |τ_m| "
            f"{m['peak_motor_torque_Nm']:.4g} N·m")

    def png(self, dpi: int | None = None) -> bytes:
        """The figure as PNG bytes (deterministic: no metadata)."""
        buf = io.BytesIO()
        self.fig.savefig(buf, format="png", dpi=dpi or self.dpi, metadata={"Software": None})
        return buf.getvalue()
