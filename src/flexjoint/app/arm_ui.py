"""The app's Arm tab: planar2 tracking a joint-space move, as ``flexjoint arm track`` runs it.

Stick-figure animation (a Player scrubs the frames; the link deflection q − θ is drawn
exaggerated by a factor), joint torques, link deflections and the held-motor mode
frequencies along the path; the verdict numbers are those of ``arm track``
(:mod:`flexjoint.app.arm_model`).
"""

from __future__ import annotations

import html
import math
from typing import Any

import numpy as np
import panel as pn
from bokeh.models import ColumnDataSource, Span
from bokeh.plotting import figure

from flexjoint.app import arm_model as A

__all__ = ["ArmApp"]

_R2D = 180.0 / math.pi
_FRAME_DT = 0.02  # s of simulated time per animation frame


def _label_key() -> str:
    return "label" if "label" in pn.widgets.Select.param else "name"


class ArmApp:
    """Settings, verdict and plots of the planar2 arm."""

    def __init__(self, settings: dict[str, Any] | None = None):
        init = {**A.ARM_DEFAULTS, **(settings or {})}
        lk = _label_key()
        self.widgets: dict[str, pn.widgets.Widget] = {}
        labels = {"start1_deg": "start q1 [deg]", "start2_deg": "start q2 [deg]",
                  "goal1_deg": "goal q1 [deg]", "goal2_deg": "goal q2 [deg]",
                  "tf": "t_f [s]", "duration": "duration [s]", "plan": "plan",
                  "feedforward": "motor reference (feed-forward)", "controller": "controller"}
        for name, label in labels.items():
            common = {lk: label, "css_classes": [f"fj-arm-{name}"], "width": 260}
            if name in A._CHOICES:
                w = pn.widgets.Select(options=list(A._CHOICES[name]), value=init[name], **common)
            else:
                w = pn.widgets.FloatInput(value=float(init[name]), format="0.[0000]", **common)
            w.param.watch(self._on_change, "value")
            self.widgets[name] = w
        self.exaggerate = pn.widgets.EditableFloatSlider(
            start=1.0, end=20.0, step=1.0, value=5.0, width=260,
            css_classes=["fj-arm-exaggerate"], **{lk: "deflection drawn × (exaggeration)"})
        self.exaggerate.param.watch(lambda *_: self._draw_frame(), "value")
        self.player = pn.widgets.Player(start=0, end=1, value=0, interval=40, width=290,
                                        loop_policy="loop", css_classes=["fj-arm-player"])
        self.player.param.watch(lambda *_: self._draw_frame(), "value")
        self.error = pn.pane.HTML("", visible=False, css_classes=["fj-arm-error"],
                                  sizing_mode="stretch_width")
        self.verdict = pn.pane.HTML("", css_classes=["fj-arm-verdict"], min_width=420)
        self.out: A.ArmOutcome | None = None
        self._build_plots()
        self.update()

    def _build_plots(self) -> None:
        self.stick = ColumnDataSource(dict(x=[], y=[]))
        self.stick_ref = ColumnDataSource(dict(x=[], y=[]))
        fs = figure(width=380, height=380, x_range=(-1.0, 1.0), y_range=(-1.0, 1.0),
                    match_aspect=True, title="planar2 (gravity ↓): link, reference dashed",
                    tools="pan,wheel_zoom,reset,save")
        fs.line("x", "y", source=self.stick_ref, line_dash="dashed", color="gray",
                line_width=2, legend_label="plan q_d")
        fs.line("x", "y", source=self.stick, color="#ff7f0e", line_width=5,
                legend_label="links (deflection ×k)")
        fs.scatter("x", "y", source=self.stick, size=10, color="#1f77b4")
        fs.legend.location = "bottom_left"
        fs.legend.label_text_font_size = "9pt"
        self.ts = ColumnDataSource(dict(t=[], tau1=[], tau2=[], d1=[], d2=[]))
        self.ms = ColumnDataSource(dict(t=[], f1=[], f2=[]))
        ft = figure(width=420, height=190, title="motor torques [N·m]",
                    tools="pan,box_zoom,reset,save")
        ft.line("t", "tau1", source=self.ts, color="#1f77b4", legend_label="joint 1")
        ft.line("t", "tau2", source=self.ts, color="#ff7f0e", legend_label="joint 2")
        fd = figure(width=420, height=190, title="link deflection q − θ [deg]",
                    x_range=ft.x_range, tools="pan,box_zoom,reset,save")
        fd.line("t", "d1", source=self.ts, color="#1f77b4", legend_label="joint 1")
        fd.line("t", "d2", source=self.ts, color="#ff7f0e", legend_label="joint 2")
        fm = figure(width=420, height=190, title="held-motor mode frequencies [Hz]",
                    x_range=ft.x_range, tools="pan,box_zoom,reset,save")
        fm.line("t", "f1", source=self.ms, color="#2ca02c", legend_label="mode 1")
        fm.line("t", "f2", source=self.ms, color="#d62728", legend_label="mode 2")
        fm.scatter("t", "f1", source=self.ms, color="#2ca02c", size=4)
        fm.scatter("t", "f2", source=self.ms, color="#d62728", size=4)
        fm.xaxis.axis_label = "time t [s]"
        self.cursors = []
        for f in (ft, fd, fm):
            # legends beside the plots: inside, the mode legend hid mode 2 (≈ 11-12 Hz)
            f.legend.label_text_font_size = "8pt"
            f.legend.border_line_alpha = 0
            f.legend.padding = 2
            f.add_layout(f.legend[0], "right")
            f.width = 500
            f.xaxis.axis_label = "time t [s]"
            sp = Span(location=0.0, dimension="height", line_color="red", line_width=1)
            f.add_layout(sp)
            self.cursors.append(sp)
        self.plots = pn.Row(pn.pane.Bokeh(fs), pn.Column(pn.pane.Bokeh(ft), pn.pane.Bokeh(fd),
                                                         pn.pane.Bokeh(fm)),
                            css_classes=["fj-arm-plots"])

    def settings(self) -> dict[str, Any]:
        return {k: w.value for k, w in self.widgets.items()}

    def _on_change(self, *events) -> None:
        self.update()

    def update(self) -> A.ArmOutcome:
        try:
            out = A.evaluate_arm(self.settings())
        except Exception as exc:  # noqa: BLE001 - the app never shows a traceback
            out = A.ArmOutcome(settings=self.settings(),
                               errors={"_": f"internal error: {type(exc).__name__}: {exc}"})
        if not out.ok:
            msg = "; ".join(f"{k}: {v}" if k != "_" else v for k, v in out.errors.items())
            self.error.object = (
                "<div class='fj-msg' style='background:#f8d7da;color:#721c24;padding:4px 8px;"
                f"border-radius:4px;font-size:12px'>{html.escape(msg)} (the plots show the "
                "last valid settings)</div>")
            self.error.visible = True
            return out
        self.error.visible = False
        self.out = out
        deg = (out.q - out.theta) * _R2D
        self.ts.data = dict(t=out.t, tau1=out.tau[:, 0], tau2=out.tau[:, 1], d1=deg[:, 0],
                            d2=deg[:, 1])
        self.ms.data = dict(t=out.modes_t, f1=out.modes_hz[:, 0], f2=out.modes_hz[:, 1])
        self._frames = np.unique(np.searchsorted(
            out.t, np.arange(out.t[0], out.t[-1] + 1e-12, _FRAME_DT)).clip(0, out.t.size - 1))
        self.player.end = max(1, len(self._frames) - 1)
        if self.out is out and not getattr(self, "_shown_once", False):
            # first view: the frame in the middle of the move (the arm visibly on its way)
            self._shown_once = True
            mid = int(np.searchsorted(out.t[self._frames], 0.5 * out.settings["tf"]))
            self.player.value = min(mid, self.player.end)
        self._draw_frame()
        n = out.numbers
        conv = ", ".join("never" if c is None else f"{c:.4g} s" for c in
                         n["convergence_time_s"])
        rows = [
            ("convergence time per joint (|e1| < 1e-3 rad)",
             f"<span class='fj-arm-convergence' data-value='{n['convergence_time_s']}'>"
             f"{conv}</span>"),
            ("residual vibration after t_f (max over joints)",
             f"<span class='fj-arm-residual' data-value='{n['residual_vibration_rad']!r}'>"
             f"{n['residual_vibration_rad']:.4g} rad</span>"),
            ("peak motor torque per joint", ", ".join(
                f"{v:.4g} N·m" for v in n["peak_motor_torque_Nm"])),
            ("held-motor modes at start → goal", f"{out.modes_hz[0, 0]:.3g}, "
             f"{out.modes_hz[0, 1]:.3g} Hz → {out.modes_hz[-1, 0]:.3g}, "
             f"{out.modes_hz[-1, 1]:.3g} Hz"),
            ("solver", html.escape(str(n["solver"]))),
        ]
        body = "".join(f"<tr><td style='padding-right:12px'>{html.escape(k)}</td>"
                       f"<td style='font-weight:600'>{v}</td></tr>" for k, v in rows)
        self.verdict.object = (
            "<div style='font-size:13px'><b>Verdict</b> (as <code>flexjoint arm track "
            "--robot planar2</code>)" f"<table>{body}</table></div>")
        return out

    def _draw_frame(self) -> None:
        out = self.out
        if out is None:
            return
        k = int(self._frames[min(int(self.player.value), len(self._frames) - 1)])
        links = out.arm.links
        q = A.drawn_angles(out.q[k], out.theta[k], float(self.exaggerate.value))
        p = A.forward_kinematics(q, links.l1, links.l2)
        pr = A.forward_kinematics(out.q_ref[k], links.l1, links.l2)
        self.stick.data = dict(x=p[:, 0], y=p[:, 1])
        self.stick_ref.data = dict(x=pr[:, 0], y=pr[:, 1])
        for c in self.cursors:
            c.location = float(out.t[k])

    def panel(self) -> pn.viewable.Viewable:
        side = pn.Column(pn.pane.HTML("<b>planar2 arm</b> (two links in a vertical plane; "
                                      "per-joint law on the motor side)"),
                         *self.widgets.values(), self.exaggerate, width=300)
        main = pn.Column(self.error, self.verdict, self.player, self.plots)
        return pn.Row(side, main, css_classes=["fj-arm"])
