"""Panel user interface of ``flexjoint app`` (widgets, Bokeh plots, export, URL state).

The numbers come from :mod:`flexjoint.app.model`; this module only lays out widgets, turns
their values into a settings mapping, and shows the outcome. The interactive plots are
Bokeh figures whose data sources are replaced on each update (the browser redraws them),
so a change costs one simulation plus one data transfer; "Save figure" renders the same
panels with matplotlib (:class:`flexjoint.app.figures.Dashboard`) as a PNG.
"""

from __future__ import annotations

import html
import io
import json
import math
import time
from typing import Any

import numpy as np
import panel as pn
from bokeh.layouts import gridplot
from bokeh.models import (
    ColorBar,
    ColumnDataSource,
    LinearColorMapper,
    PrintfTickFormatter,
    Span,
)
from bokeh.palettes import Viridis256
from bokeh.plotting import figure

from flexjoint.app import model as M

__all__ = ["SingleJointApp", "create"]

_R2D = 180.0 / math.pi
_PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c")

#: which settings matter for which choice (the others are hidden)
_VISIBLE_WHEN = {
    "shaper": ("plan", ("shaped",)),
    "eps6": ("plan", ("hotp", "shaped")),
    "d_amp": ("disturbance", ("step", "sinusoid")),
    "d_time": ("disturbance", ("step",)),
    "d_freq": ("disturbance", ("sinusoid",)),
}


_BOX = ("<div class='fj-msg' style='background:{bg};color:{fg};border:1px solid {bd};"
        "border-radius:4px;padding:4px 8px;font-size:12px;white-space:normal'>{text}</div>")


def _box(text: str, kind: str = "error") -> str:
    """A message box; the text sits in ``.fj-msg`` (what the browser test reads)."""
    bg, fg, bd = (("#f8d7da", "#721c24", "#f5c6cb") if kind == "error"
                  else ("#fff3cd", "#856404", "#ffeeba"))
    return _BOX.format(bg=bg, fg=fg, bd=bd, text=text)


def _fmt(v: float | None, unit: str = "", digits: int = 6) -> str:
    if v is None:
        return "never"
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"


def _number(cls: str, value: float | None, text: str) -> str:
    """A span the browser test reads: exact value in ``data-value``, rounded text shown."""
    dv = "none" if value is None else repr(float(value))
    return f'<span class="{cls}" data-value="{dv}">{html.escape(text)}</span>'


class SingleJointApp:
    """The single-joint tab: settings on the left, verdict and plots on the right.

    Parameters
    ----------
    settings : mapping, optional
        Initial settings (field -> value); defaults: the paper's section 4.2 case.
    sync_url : bool
        Mirror every setting in the URL query (``pn.state.location``) when served.
    """

    def __init__(self, settings: dict[str, Any] | None = None, *, sync_url: bool = True):
        init, init_errors = M.coerce(settings or {})
        self.widgets: dict[str, pn.widgets.Widget] = {}
        self.error_panes: dict[str, pn.pane.HTML] = {}
        for name, spec in M.FIELDS.items():
            self.widgets[name] = self._widget(spec, init[name])
            self.error_panes[name] = pn.pane.HTML(
                "", visible=False, margin=(0, 5, 5, 5), width=260,
                css_classes=[f"fj-error-{name}", "fj-field-error"])
        self.global_error = pn.pane.HTML("", visible=False, css_classes=["fj-error-global"],
                                         sizing_mode="stretch_width")
        self.warnings = pn.pane.HTML("", visible=False, css_classes=["fj-warnings"],
                                     sizing_mode="stretch_width")
        self.verdict = pn.pane.HTML("", css_classes=["fj-verdict"], min_width=420)
        self.status = pn.pane.HTML("", css_classes=["fj-status"],
                                   styles={"color": "#555", "font-size": "12px"})
        self.export_note = pn.pane.HTML("", css_classes=["fj-export-note"],
                                        styles={"font-size": "12px"}, width=440)
        self.last_good: M.Outcome | None = None
        self.last_outcome: M.Outcome | None = None
        self.last_latency_s: float | None = None
        self._build_plots()
        self.save_toml = pn.widgets.FileDownload(
            callback=self._toml_bytes, filename="flexjoint-app.toml", label="Save as TOML",
            css_classes=["fj-save-toml"], width=200, embed=False)
        self.save_png = pn.widgets.FileDownload(
            callback=self._png_bytes, filename="flexjoint-app.png", label="Save figure (PNG)",
            css_classes=["fj-save-png"], width=200, embed=False)
        for w in self.widgets.values():
            w.param.watch(self._on_change, self._event_param(w))
        url_errors = self._sync_url() if sync_url else {}
        self.update()
        notices = {**init_errors, **url_errors}
        if notices:
            self._show_errors({**(self.last_outcome.errors if self.last_outcome else {}),
                               **notices})

    # --------------------------------------------------------------- widgets
    @staticmethod
    def _event_param(w) -> str:
        return "value_throttled" if isinstance(w, pn.widgets.EditableFloatSlider) else "value"

    @staticmethod
    def _widget(spec: M.FieldSpec, value):
        label = f"{spec.label} [{spec.unit}]" if spec.unit else spec.label
        # Panel >= 1.9 calls it 'label' ('name' is deprecated there)
        key = "label" if "label" in pn.widgets.Select.param else "name"
        common = dict(css_classes=[f"fj-{spec.name}"], width=260,
                      margin=(2, 5, 0, 5), **{key: label})
        if spec.kind == "choice":
            # shown in the command line's spelling (flexjoint.vocabulary: fixed-time,
            # rest-at-zero); the value stays the model's identifier
            options = {str(c).replace("_", "-"): c for c in spec.choices}
            return pn.widgets.Select(options=options, value=value, **common)
        if spec.kind == "bool":
            return pn.widgets.Checkbox(value=bool(value), **common)
        if spec.slider:
            lo, hi = spec.lo, spec.hi
            w = pn.widgets.EditableFloatSlider(
                start=min(lo, value), end=max(hi, value), step=spec.step, value=value,
                format="0.[0000000]", **common)
            # Panel gives the number box a quarter of the width (65 px): ε6 = 0.0042126
            # ran under the spinner arrows; 120 px shows 9 digits beside them
            edit = getattr(w, "_value_edit", None)
            if edit is not None:
                edit.width = 120
            return w
        return pn.widgets.FloatInput(value=value, format="0.[0000000]", **common)

    def settings(self) -> dict[str, Any]:
        """The current widget values as a settings mapping.

        Numbers are rounded to 12 significant digits (a slider step of 0.05 gives 1.2, not
        1.2000000000000002); the simulation, the verdict and the export all use this mapping.
        """
        out = {}
        for name, w in self.widgets.items():
            v = w.value
            if isinstance(v, float) and math.isfinite(v):
                v = float(f"{v:.12g}")
            out[name] = v
        return out

    def set(self, **values) -> None:
        """Set widgets programmatically and update once."""
        self._muted = True
        try:
            for name, v in values.items():
                self.widgets[name].value = v
        finally:
            self._muted = False
        self.update()

    def _sync_url(self) -> dict[str, str]:
        """Apply the URL query (validated like any input); later updates write it back.

        Returns the messages for query entries that could not be applied (shown at their
        fields instead of being dropped silently)."""
        loc = getattr(pn.state, "location", None)
        if loc is None:
            return {}
        self._location = loc
        query = dict(getattr(loc, "query_params", {}) or {})
        settings, errors = M.from_query(query)
        self._muted = True
        try:
            for name in query:
                if name in M.FIELDS and name not in errors:
                    self.widgets[name].value = settings[name]
        finally:
            self._muted = False
        return {k: (f"URL setting {k}={query[k]!r} ignored: {v}" if k in query else v)
                for k, v in errors.items()}

    _location = None

    def _write_url(self, settings: dict[str, Any]) -> None:
        """The URL query := the settings that differ from the defaults (a shareable link)."""
        if self._location is None:
            return
        from urllib.parse import urlencode

        q = urlencode(M.to_query(settings))
        search = f"?{q}" if q else ""
        if self._location.search != search:
            self._location.search = search

    # --------------------------------------------------------------- plots
    def _build_plots(self) -> None:
        self.src = ColumnDataSource(dict(t=[], ref=[], motor=[], link=[], E=[], e1=[],
                                         tau=[], s=[]))
        tools = "pan,box_zoom,wheel_zoom,reset,save"
        w, h = 430, 215
        fa = figure(width=w, height=h, tools=tools, title="(a) motor and link angle [deg]")
        fa.line("t", "ref", source=self.src, color="black", line_dash="dashed",
                legend_label="reference ϑ̃")
        fa.line("t", "motor", source=self.src, color=_PALETTE[0], line_width=2,
                legend_label="motor ϑ")
        fa.line("t", "link", source=self.src, color=_PALETTE[1], line_width=2,
                legend_label="link η")
        fa.legend.location = "bottom_right"
        fa.legend.label_text_font_size = "9pt"
        figs = [fa]
        for key, title in (("E", "(b) residual vibration E = η − ϑ [deg]"),
                           ("e1", "(c) tracking error e1 = ϑ̃ − ϑ [deg]"),
                           ("tau", "(d) motor torque τ_m [N·m]"),
                           ("s", "(e) sliding variable s [rad/s]")):
            f = figure(width=w, height=h, tools=tools, title=title, x_range=fa.x_range)
            f.line("t", key, source=self.src, color=_PALETTE[0], line_width=1.5)
            figs.append(f)
        self.tf_spans = []
        for f in figs:
            sp = Span(location=0.0, dimension="height", line_color="gray", line_dash="dotted")
            f.add_layout(sp)
            self.tf_spans.append(sp)
        for f in figs:
            f.xaxis.axis_label = "time t [s]"
            # three significant digits ("0.003", "250"), not Bokeh's "3.000e−3" for small s
            f.yaxis.formatter = PrintfTickFormatter(format="%.3g")
        self.img_src = ColumnDataSource(dict(image=[np.zeros((2, 2))], x=[-0.1], y=[0.5],
                                             dw=[0.2], dh=[4.5]))
        self.pt_src = ColumnDataSource(dict(x=[], y=[]))
        self.mapper = LinearColorMapper(palette=Viridis256, low=-4, high=1)
        fl = figure(width=w, height=h, tools=tools, x_range=(-1.0, 1.0), y_range=(0.5, 5.0),
                    title="(f) HOTP residual, true plant (closed form), log10 deg")
        fl.image(image="image", x="x", y="y", dw="dw", dh="dh", source=self.img_src,
                 color_mapper=self.mapper)
        fl.scatter("x", "y", source=self.pt_src, size=12, fill_color=None, line_color="red",
                   line_width=3, legend_label="current (ε6, t_f)")
        # the legend goes below the map (inside, it covered the residual landscape)
        fl.legend.label_text_font_size = "9pt"
        fl.legend.orientation = "horizontal"
        fl.legend.border_line_alpha = 0
        fl.legend.padding = 2
        fl.add_layout(fl.legend[0], "below")
        fl.xaxis.axis_label = "ε6 [-]"
        fl.yaxis.axis_label = "t_f [s]"
        fl.add_layout(ColorBar(color_mapper=self.mapper, width=8), "right")
        self.landscape_fig = fl
        self._landscape_key = None
        figs.append(fl)
        grid = gridplot([figs[0:2], figs[2:4], figs[4:6]], toolbar_location="right")
        self.plots = pn.Column(pn.pane.Bokeh(grid), css_classes=["fj-plots"])

    def _draw(self, out: M.Outcome) -> None:
        res, s = out.result, out.settings
        f32 = np.float32  # display only (half the bytes to the browser); numbers use float64
        self.src.data = {k: np.asarray(v, dtype=f32) for k, v in dict(
            t=res.t, ref=res.reference[0] * _R2D, motor=res.motor_angle * _R2D,
            link=res.link_angle * _R2D, E=res.E * _R2D, e1=res.e1 * _R2D, tau=res.tau,
            s=res.s).items()}
        for sp in self.tf_spans:
            sp.location = float(out.reference.t_f)
        omega = out.plant.omega
        move = math.radians(s["etaf_deg"] - s["eta0_deg"])
        (lo, hi), (tlo, thi) = M.landscape_bounds(s)
        key = (omega, move, lo, hi, tlo, thi)
        if key != self._landscape_key:
            e, tt, amp = M.landscape(omega, move, eps6_range=(lo, hi), tf_range=(tlo, thi),
                                     n=121)
            z = np.log10(np.maximum(amp * _R2D, 1e-6))
            self.img_src.data = dict(image=[z], x=[lo], y=[tlo], dw=[hi - lo], dh=[thi - tlo])
            self.mapper.high = max(1.0, float(np.max(z)))
            self.landscape_fig.x_range.start, self.landscape_fig.x_range.end = lo, hi
            self.landscape_fig.y_range.start, self.landscape_fig.y_range.end = tlo, thi
            self._landscape_key = key
        on_map = s["plan"] in ("hotp", "quintic")
        eps = 0.0 if s["plan"] == "quintic" else s["eps6"]
        self.pt_src.data = dict(x=[eps] if on_map else [], y=[s["tf"]] if on_map else [])

    # --------------------------------------------------------------- updates
    _muted = False

    #: plans the compiled kernels cannot run (numpy RK4: seconds per change)
    _SLOW_PLANS = ("flatness", "shaped")
    _pending = False

    def _on_change(self, *events) -> None:
        if self._muted:
            return
        doc = getattr(pn.state, "curdoc", None)
        if (self.widgets["plan"].value in self._SLOW_PLANS and doc is not None
                and getattr(doc, "session_context", None) is not None):
            # show that it is computing first: the patch goes out before the next tick runs
            if not self._pending:
                self._pending = True
                self.plots.loading = True
                self.status.object = html.escape(
                    "computing… (this plan runs on the numpy RK4: seconds per change)")
                doc.add_next_tick_callback(self._deferred_update)
            return
        self.update()

    def _deferred_update(self) -> None:
        self._pending = False
        try:
            self.update()
        finally:
            self.plots.loading = False

    def _show_errors(self, errors: dict[str, str]) -> None:
        for name, pane in self.error_panes.items():
            msg = errors.get(name)
            pane.object = _box(html.escape(msg)) if msg else ""
            pane.visible = bool(msg)
        g = errors.get("_")
        shown = [n for n in errors if n in self.error_panes]
        if shown and not g:
            g = ("invalid input in " + ", ".join(M.FIELDS[n].label for n in shown)
                 + " (see the message at the field); the plots show the last valid settings")
        self.global_error.object = _box(html.escape(g)) if g else ""
        self.global_error.visible = bool(g)

    def _update_visibility(self, s: dict[str, Any]) -> None:
        ctrl = s.get("controller", "fixed_time")
        for name, spec in M.FIELDS.items():
            vis = True
            if spec.group in ("fixed_time", "finite_time"):
                vis = spec.group == ctrl
            elif name in _VISIBLE_WHEN:
                key, allowed = _VISIBLE_WHEN[name]
                vis = s.get(key) in allowed
            self.widgets[name].visible = vis
            if not vis:
                self.error_panes[name].visible = False
        cards = getattr(self, "cards", {})
        for g in ("fixed_time", "finite_time"):
            if g in cards:
                cards[g].visible = g == ctrl

    def update(self) -> M.Outcome:
        """Re-simulate from the widgets and refresh verdict, plots and export note."""
        t0 = time.perf_counter()
        raw = self.settings()
        try:
            out = M.evaluate(raw)
        except Exception as exc:  # noqa: BLE001 - the app never shows a traceback
            out = M.Outcome(settings=raw, errors={"_": f"internal error: "
                                                       f"{type(exc).__name__}: {exc}"})
        self.last_outcome = out
        self._update_visibility(out.settings)
        hidden = {n for n, w in self.widgets.items() if not w.visible}
        self._show_errors({k: v for k, v in out.errors.items() if k not in hidden}
                          if set(out.errors) - hidden else out.errors)
        self.warnings.object = _box("<br>".join(html.escape(w) for w in out.warnings),
                                    "warning") if out.warnings else ""
        self.warnings.visible = bool(out.warnings)
        if out.ok:
            with pn.io.hold():
                self._draw(out)
                self.last_good = out
                self._show_verdict(out)
            self._update_export_note(out.settings)
            self._write_url(out.settings)
        self.last_latency_s = time.perf_counter() - t0
        if out.ok:
            integrator = out.result.metadata["integrator"]
            hint = "" if integrator.endswith("compiled") else (
                "; the compiled kernels take polynomial plans only, so this plan runs on "
                "the slower numpy RK4, whose cost is proportional to duration/dt")
            self.status.object = html.escape(
                f"updated in {1e3 * self.last_latency_s:.0f} ms (simulation "
                f"{1e3 * out.timings_s['simulate']:.0f} ms on {integrator}, "
                f"dt = {out.result.metadata['dt_s']:g} s{hint})")
        else:
            self.status.object = "not updated: fix the highlighted input"
        return out

    def _show_verdict(self, out: M.Outcome) -> None:
        m = out.metrics
        amp = m["residual_vibration_amplitude_rad"]
        ct = m["convergence_time_s"]
        rt = m["reaching_time_s"]
        tau = m["peak_motor_torque_Nm"]
        rows = [
            ("residual vibration after t_f (amplitude of E)",
             _number("fj-residual", amp, f"{amp * _R2D:.5g}° ({_fmt(amp, 'rad')})")),
            (f"convergence time (|e1| < {m['tol_rad']:g} rad)",
             _number("fj-convergence", ct, _fmt(ct, "s"))),
            ("peak motor torque |τ_m|", _number("fj-peak-torque", tau, _fmt(tau, "N·m"))),
            ("reaching time (|s| < tol)", _number("fj-reaching", rt, _fmt(rt, "s"))),
            ("mean E after t_f (static deflection)",
             _number("fj-residual-mean", m["residual_vibration_mean_rad"],
                     f"{m['residual_vibration_mean_rad'] * _R2D:.5g}°")),
            ("plan residual, closed form on the true plant (eq. 45)",
             _number("fj-plan-residual", out.plan_residual_rad,
                     f"{out.plan_residual_rad * _R2D:.5g}°")),
            ("IAE ∫|e1| dt", _number("fj-iae", m["iae"], _fmt(m["iae"], "rad·s"))),
        ]
        body = "".join(f"<tr><td style='padding-right:12px'>{html.escape(k)}</td>"
                       f"<td style='font-weight:600'>{v}</td></tr>" for k, v in rows)
        settings = html.escape(json.dumps(out.settings, sort_keys=True), quote=True)
        self.verdict.object = (
            f"<div class='fj-verdict-box' data-settings=\"{settings}\" "
            "style='font-size:13px'><b>Verdict</b> (flexjoint.metrics.tracking_metrics, "
            "as <code>flexjoint track</code>)"
            f"<table>{body}</table></div>")

    def _update_export_note(self, s: dict[str, Any]) -> None:
        try:
            _, extra, missing = M.track_config(s)
        except Exception as exc:  # noqa: BLE001
            self.export_note.object = html.escape(f"export unavailable: {exc}")
            return
        cmd = " ".join(["flexjoint track --config flexjoint-app.toml", *extra])
        note = f"replay: <code>{html.escape(cmd)}</code>"
        if missing:
            note += ("<br><span style='color:#a60'>not an exact replay: track cannot express "
                     + html.escape("; ".join(missing)) + "</span>")
        self.export_note.object = note

    # --------------------------------------------------------------- export
    def _toml_bytes(self) -> io.BytesIO:
        if self.last_good is None:  # nothing valid yet: say so instead of exporting defaults
            errs = "; ".join((self.last_outcome.errors if self.last_outcome else {}).values())
            return io.BytesIO(("# flexjoint app: nothing to export, the settings are invalid: "
                               f"{errs}\n").encode())
        try:
            text = M.track_toml(self.last_good.settings)
        except Exception as exc:  # noqa: BLE001 - a download never shows a traceback
            text = f"# flexjoint app: export failed: {type(exc).__name__}: {exc}\n"
        return io.BytesIO(text.encode("utf-8"))

    def _png_bytes(self) -> io.BytesIO:
        from flexjoint.app.figures import Dashboard

        d = Dashboard(dpi=100)
        if self.last_good is not None:
            d.update(self.last_good)
        return io.BytesIO(d.png())

    # --------------------------------------------------------------- layout
    def panel(self) -> pn.viewable.Viewable:
        groups = {}
        for name, spec in M.FIELDS.items():
            groups.setdefault(spec.group, []).extend(
                [self.widgets[name], self.error_panes[name]])
        # the gains start folded, so that the Plant settings are above the fold (900 px)
        self.cards = {g: pn.Card(*items, title=M.GROUPS[g], width=290,
                                 collapsed=g in ("fixed_time", "finite_time"),
                                 margin=(3, 3), css_classes=[f"fj-card-{g}"])
                      for g, items in groups.items()}
        self._update_visibility(self.last_outcome.settings if self.last_outcome else {})
        order = ["plan", "controller", "plant", "fixed_time", "finite_time"]
        cards = ([self.cards[g] for g in order if g in self.cards]
                 + [c for g, c in self.cards.items() if g not in order])
        sidebar = pn.Column(*cards, width=300, scroll=True, height=880)
        head = pn.Row(self.verdict, pn.Column(self.save_toml, self.save_png, self.export_note))
        main = pn.Column(self.global_error, self.warnings, head, self.status, self.plots)
        return pn.Row(sidebar, main, css_classes=["fj-single-joint"])


def create(settings: dict[str, Any] | None = None, *, sync_url: bool = True):
    """The servable app (a Panel layout): ``flexjoint.app.create().servable()``.

    In Jupyter: ``pn.extension(); flexjoint.app.create()``.
    """
    app = SingleJointApp(settings, sync_url=sync_url)
    intro = pn.pane.HTML(
        "<b>flexjoint</b> — plan a rest-to-rest move of the flexible joint (eq. 2), track it "
        "with the fixed-time or finite-time NTSMC and see the residual vibration. Angles in "
        "degrees; every number is computed by the flexjoint library.",
        styles={"font-size": "13px"})
    placeholder = pn.pane.HTML(
        "The arm tab builds when opened (the first use on a machine compiles the arm "
        "kernels once, ~30 s; they are cached on disk).", css_classes=["fj-arm-placeholder"])
    tabs = pn.Tabs(("Single joint", app.panel()), ("Arm (planar2)", placeholder),
                   dynamic=False, css_classes=["fj-tabs"])
    root = pn.Column(intro, tabs, css_classes=["fj-app"])
    root._flexjoint_app = app  # the model behind the page (benchmarks, tests)
    root._flexjoint_arm = None

    def _open_arm(event) -> None:  # build the arm tab on first use
        if event.new == 1 and root._flexjoint_arm is None:
            from flexjoint.app.arm_ui import ArmApp

            root._flexjoint_arm = ArmApp()
            tabs[1] = ("Arm (planar2)", root._flexjoint_arm.panel())

    tabs.param.watch(_open_arm, "active")
    root._flexjoint_tabs = tabs
    return root
