"""Self-contained HTML report of a reproduction run (claims table, figures, errata).

Presentation layer, built on maintained libraries:

* the page is the Jinja2 template ``flexjoint/presentation/templates/report.html.j2``
  (package data; autoescaping on, so every string from the data is escaped);
* the errata (``flexjoint/data/paper-errata.md``) are rendered by markdown-it-py
  (CommonMark + tables) with mdit-py-plugins' dollar math;
* math in one way everywhere (formulas of the errata, headings, captions, tables, prose):
  inline SVG from matplotlib's mathtext (:mod:`flexjoint.presentation.formulas`, which
  says why not MathML);
* the page is short: a table of contents, then one collapsible ``<details>`` per section
  and per figure (following a link of the contents opens the section);
* every figure is embedded as a base64 ``data:`` URI; no script, no stylesheet link and no
  external URL, so the page opens offline. Links of the Markdown become their text (the
  target in parentheses), only in-page anchors stay links.

The page does not scroll sideways at 1024 px: wide tables scroll inside their own box,
images shrink to the column (``tests/test_report_browser.py`` checks it in Chromium).
"""

from __future__ import annotations

import base64
import functools
import html
import importlib.resources
import io
import math
import platform
import re
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["render_report", "errata_markdown", "markdown_to_html", "versions",
           "claims_markdown", "figure_caption", "beyond_studies", "readable"]

_VERDICT_CLASS = {"reproduced": "ok", "differs": "diff", "cannot be checked": "na"}

_CSS = """
*{box-sizing:border-box}
body{font-family:"DejaVu Sans",system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;
max-width:980px;margin:1.5em auto;padding:0 1em;color:#222;line-height:1.5;
overflow-wrap:break-word}
h1{font-size:1.55em;line-height:1.25}h2{font-size:1.3em;margin:0}h3{font-size:1.08em;margin:0}
.lead{font-size:1.05em}strong.ok{color:#1d6b1d}strong.diff{color:#9a5200}strong.na{color:#555}
nav.toc{background:#f7f7f9;border:1px solid #ddd;padding:.3em 1em .6em;margin:1em 0}
nav.toc h2{border:0;margin:.4em 0;font-size:1.1em}nav.toc ol{margin:.2em 0;padding-left:1.4em}
nav.toc li{margin:.1em 0}
[id]{scroll-margin-top:3.2em}div.anchor{height:0}
details.sec{border-top:1px solid #ccc;margin-top:1.2em;padding-top:.3em}
details>summary{cursor:pointer;list-style-position:outside;margin-left:1.1em;padding:.25em 0}
details>summary>h2,details>summary>h3{display:inline}
details.fig{margin:.5em 0 .5em .4em;border-left:3px solid #e3e3e8;padding-left:.6em}
details[open]>summary{margin-bottom:.4em}
details.recorded{border-left-color:#8a6d1f;background:#fcfaf2}
.rec-tag{display:inline-block;font-size:.72em;font-weight:600;letter-spacing:.04em;
text-transform:uppercase;color:#fff;background:#8a6d1f;border-radius:3px;padding:0 .4em;
vertical-align:.15em}
p.rec-note{border:1px solid #d9c78f;background:#fff7dd;padding:.4em .6em;font-size:.92em}
p.rec-note code{white-space:normal;overflow-wrap:anywhere}
.scroll{max-width:100%;overflow-x:auto;margin:.8em 0}
table{border-collapse:collapse;font-size:.88em}
th,td{border:1px solid #ccc;padding:.3em .45em;vertical-align:top;text-align:left}
th{background:#f3f3f3}
table.claims{width:100%;table-layout:fixed}
table.claims col.c-id{width:3.2em}table.claims col.c-claim{width:22%}
table.claims col.c-paper{width:10%}table.claims col.c-fj{width:27%}
table.claims col.c-v{width:6.8em}table.claims col.c-notes{width:auto}
table.claims td{overflow-wrap:anywhere}
tr.ok td.v{background:#e3f6e3}tr.diff td.v{background:#fde8cf}tr.na td.v{background:#eee}
td.v{font-weight:600}.where{color:#666;font-size:.92em}
table.data td,table.data th{white-space:nowrap}
table.kv td{overflow-wrap:anywhere}
@media (max-width:820px){
 table.claims,table.claims tbody,table.claims td{display:block;width:100%}
 table.claims tr{display:flex;flex-wrap:wrap}table.claims td{order:2}
 table.claims td.cid{order:0}table.claims td.v{order:1}
 table.claims colgroup,table.claims thead{display:none}
 table.claims tr{border:1px solid #ccc;margin:0 0 .7em}
 table.claims td{border:0;border-top:1px solid #eee;padding:.2em .5em}
 table.claims td::before{content:attr(data-label) ": ";font-size:.85em;color:#666;
 font-weight:600}
 table.claims td.cid,table.claims td.v{display:inline-block;width:auto;border:0;
 font-weight:700}
 table.claims td.cid::before,table.claims td.v::before{content:""}
 table.data td,table.data th{white-space:normal}
}
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}
figcaption{font-size:.93em;color:#333;max-width:52em}figcaption .prov{display:block;
color:#777;font-size:.9em;margin-top:.3em;overflow-wrap:anywhere}
code,pre{background:#f6f6f6;font-size:.9em}pre{padding:.6em;overflow-x:auto}
.small{font-size:.85em;color:#555}
svg.math,svg.mathd{fill:currentColor;overflow:visible}
.mathblock{display:block;overflow-x:auto;max-width:100%;text-align:center;margin:.5em 0}
"""


# --------------------------------------------------------------------------- Markdown
def errata_markdown() -> str:
    """The errata file shipped with the package (``flexjoint/data/paper-errata.md``)."""
    return (importlib.resources.files("flexjoint") / "data" / "paper-errata.md").read_text(
        encoding="utf-8")


def _math(env: Mapping[str, Any], latex: str, display: bool) -> str:
    """LaTeX -> inline SVG (:class:`flexjoint.presentation.formulas.SvgMath` of ``env``)."""
    from flexjoint.presentation.formulas import SvgMath

    sm = env.get("svgmath")
    if sm is None:  # a standalone rendering: the symbols go right before the formula
        sm = SvgMath(prefix="x")
        out = sm.inline(latex, display=display)
        return sm.defs() + out
    return sm.inline(latex, display=display)


def _text_html(text: str, env: Mapping[str, Any] | None = None) -> str:
    """Escape plain text; its formulas (``T_s``, ``x^{...}``, ``ε6``) become math."""
    from flexjoint.presentation.formulas import prose_pieces

    return "".join(_math(env or {}, p, False) if is_math else html.escape(p, quote=False)
                   for is_math, p in prose_pieces(text))


def _slug(text: str, used: set[str]) -> str:
    base = re.sub(r"[^0-9a-z]+", "-", text.lower()).strip("-")[:48] or "section"
    slug, k = base, 2
    while slug in used:
        slug, k = f"{base}-{k}", k + 1
    used.add(slug)
    return slug


@functools.lru_cache(maxsize=1)
def _parser():
    from markdown_it import MarkdownIt
    from mdit_py_plugins.dollarmath import dollarmath_plugin

    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    md.use(dollarmath_plugin, allow_space=True, allow_digits=True, double_inline=True)

    def math_inline(self, tokens, idx, options, env):
        return _math(env, tokens[idx].content, False)

    def math_block(self, tokens, idx, options, env):
        return f'<div class="mathblock">{_math(env, tokens[idx].content.strip(), True)}</div>\n'

    def text(self, tokens, idx, options, env):
        return _text_html(tokens[idx].content, env)

    def link_open(self, tokens, idx, options, env):
        href = tokens[idx].attrGet("href") or ""
        if href.startswith("#"):
            return f'<a href="{html.escape(href)}">'
        env.setdefault("_links", []).append(href)
        return '<span class="link">'

    def link_close(self, tokens, idx, options, env):
        links = env.get("_links")
        if links:
            href = links.pop()
            return f'</span> <span class="url">({html.escape(href)})</span>'
        return "</a>"

    def heading_open(self, tokens, idx, options, env):
        tok = tokens[idx]
        level = min(int(tok.tag[1]) + env.get("offset", 0), 6)
        title = tokens[idx + 1].content if idx + 1 < len(tokens) else ""
        slug = _slug(title, env.setdefault("_ids", set()))
        env.setdefault("headings", []).append((level, slug, title))
        return f'<h{level} id="{slug}">'

    def heading_close(self, tokens, idx, options, env):
        level = min(int(tokens[idx].tag[1]) + env.get("offset", 0), 6)
        return f"</h{level}>\n"

    def table_open(self, tokens, idx, options, env):
        return '<div class="scroll"><table>\n'

    def table_close(self, tokens, idx, options, env):
        return "</table></div>\n"

    for name, fn in (("math_inline", math_inline), ("math_block", math_block),
                     ("math_inline_double", math_block), ("text", text),
                     ("link_open", link_open), ("link_close", link_close),
                     ("heading_open", heading_open), ("heading_close", heading_close),
                     ("table_open", table_open), ("table_close", table_close)):
        md.add_render_rule(name, fn)
    return md


def markdown_to_html(md: str, *, heading_offset: int = 1, headings: list | None = None,
                     svgmath=None) -> str:
    """Render Markdown (CommonMark + pipe tables + ``$`` math) to HTML with markdown-it-py.

    Raw HTML is escaped; headings are shifted down by ``heading_offset`` levels and get
    ids (appended to ``headings`` as ``(level, id, title)`` if a list is given); external
    links become their text with the target in parentheses; ``$...$`` and ``$$...$$``
    formulas, and the notation of the prose (``T_s``, ``ε6``), become inline SVG
    (:mod:`flexjoint.presentation.formulas`; pass ``svgmath`` to collect the symbols of a
    whole page, else each formula carries its own).
    """
    env: dict[str, Any] = {"offset": int(heading_offset), "svgmath": svgmath}
    out = _parser().render(md, env)
    if headings is not None:
        headings.extend(env.get("headings", []))
    return out


# --------------------------------------------------------------------------- helpers
def versions() -> dict[str, str]:
    """Versions of Python, flexjoint and the numerical stack, and the platform."""
    from importlib.metadata import PackageNotFoundError, version

    from flexjoint._version import __version__

    out = {"flexjoint": __version__, "python": platform.python_version(),
           "platform": platform.platform()}
    for pkg in ("numpy", "scipy", "matplotlib", "numba", "jinja2", "markdown-it-py"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def claims_markdown(claims) -> str:
    """The claims table as a Markdown table (for the README, issue notes, terminals)."""
    rows = ["| id | where | claim | paper | flexjoint | verdict |",
            "|---|---|---|---|---|---|"]
    for c in claims:
        cells = [c.id, c.where, c.claim, c.paper, c.flexjoint, c.verdict]
        rows.append("| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |")
    return "\n".join(rows)


def _g(v: Any, fmt: str = ".4g", none: str = "–") -> str:
    if v is None:
        return none
    if isinstance(v, float):
        return format(v, fmt)
    return str(v)


def _s(v) -> str:
    return "not within the run" if v is None else f"{v:.3f} s"


# --------------------------------------------------------------------------- captions
def figure_caption(key: str, summary: Mapping[str, Any]) -> str:
    """What to look for in one paper figure, with the numbers of this run."""
    s = summary
    if key == "fig03_fe1":
        fe = s.get("fe1", {})
        return (f"At ±ξ = ±{_g(fe.get('xi_rad'), '.3g')} rad the printed eq. 50 (dashed) jumps "
                f"by {_g(fe.get('jump_at_xi_literal'), '.3g')}; the C¹-corrected f_e1 that "
                "flexjoint uses is continuous with a continuous slope (errata T4).")
    if key == "fig04_fe1_derivative":
        fe = s.get("fe1", {})
        return ("The printed derivative jumps at ±ξ; the corrected one is continuous. At e1 = 0 "
                f"the slope is {_g(fe.get('slope_at_0_corrected'), '.3g')} (corrected), so the "
                "sliding dynamics near zero are exponential, not finite-time (errata T5).")
    if key == "fig05_hotp_case1":
        return ("A longer duration t_f gives lower, wider velocity and acceleration peaks; every "
                "curve leaves and reaches rest with zero acceleration (no step at t = 0 or t_f).")
    if key == "fig06_hotp_case2":
        return ("The start angle η0 only scales the motion to 45°: same shapes, peaks "
                "proportional to the distance travelled.")
    if key == "fig07_hotp_vs_cubic":
        c3 = s.get("case3", {})
        jump = c3.get("cubic_acceleration_at_start_rad_s2")
        deg = "–" if jump is None else f"{math.degrees(jump):.3g} deg/s²"
        return ("Panel (c): the cubic spline's acceleration jumps from 0 to " + deg + " at "
                "t = 0 (and back at t_f): infinite jerk, which excites the flexible joint. The "
                "HOTP's acceleration starts and ends at 0 (claim S1).")
    if key == "fig08_pso_residual":
        p, hc = s.get("pso", {}), s.get("hotp_vs_cubic", {})
        return (f"(a) The swarm's best residual falls to an exact zero at ε6 = "
                f"{_g(p.get('eps6_opt'))}, t_f = {_g(p.get('t_f_opt_s'), '.4f')} s, not at the "
                "paper's (0.0039761, 2.928 s) (claim S3). (b) Of the Table 2 parameters the "
                "paper's point rings least (note the symlog scale). (c) At the same 2.928 s the "
                f"cubic rings {_g(hc.get('ratio_cubic_over_hotp'), '.3g')}× more than the "
                "paper's HOTP (paper: 90×, claim S6); the black dashed line is this run's "
                "optimum, ≈ 0.")
    if key in s.get("tracking", {}):
        r = s["tracking"][key]
        fx, fn = r["fixed"], r["finite"]
        return (f"(c) |e1| < 1e-3 rad from {_s(fx['e1_convergence_time_s'])} with the "
                f"fixed-time controller (T_s = {r['T_s_s']:g} s) and from "
                f"{_s(fn['e1_convergence_time_s'])} with the finite-time one. (b) The catch-up "
                "from e1(0) = η0 makes the undamped link ring; the ringing never decays "
                f"(amplitude {fx['residual_amplitude_E_after_tf_rad']:.3g} rad fixed-time, "
                f"{fn['residual_amplitude_E_after_tf_rad']:.3g} rad finite-time, vs "
                f"{r['planned_residual_amplitude_rad']:.3g} rad for the plan itself). (d, e) "
                "Once e1 ≈ 0 the finite-time control chatters (orange band: min-max per bin; "
                "inset: the raw signal); the fixed-time control does not. (e) Peak torque "
                f"{fx['peak_abs_tau_Nm']:.3g} N·m (fixed) vs {fn['peak_abs_tau_Nm']:.3g} N·m "
                "(finite). (f) The fixed-time s reaches 0 well before T_s.")
    if key == "fixed_time_property":
        ft = s.get("fixed_time_property", {})
        b = ft.get("bounds", {})
        return (f"The fixed-time times stay below both proven bounds "
                f"({_g(b.get('region_bound_s'), '.3f')} s for |e1| ≤ ξ, "
                f"{_g(b.get('convergence_bound_s'), '.3f')} s for |e1| < 1e-3 rad) and even "
                f"below T_s for every e1(0) up to {_g(max(ft.get('e1_0_deg') or [0]), 'g')}°; "
                "the finite-time times grow with e1(0) "
                f"({ft.get('n_not_converged_finite', 0)} runs not converged within the "
                "horizon, open squares). Fixed time means bounded, not constant (claim A3).")
    return ""


# --------------------------------------------------------------------------- beyond
def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    from flexjoint.presentation.formulas import mathify

    mathify(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _compact_png(png: bytes) -> bytes:
    """The same picture as a 256-colour palette PNG (about a third of the bytes: the
    figures are flat colours and anti-aliased lines); the pixel size, ≈ the page's
    940 px column at 110 dpi, is unchanged."""
    from PIL import Image

    im = Image.open(io.BytesIO(png)).convert("RGB")
    q = im.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    buf = io.BytesIO()
    # zlib level 6: half the CPU of ``optimize=True`` (level 9) for ~8 % more bytes
    q.save(buf, format="PNG", compress_level=6)
    out = buf.getvalue()
    return out if len(out) < len(png) else png


def embedded_png(png: bytes) -> str:
    """A figure's PNG as the page embeds it: compact palette PNG, base64 text."""
    return base64.b64encode(_compact_png(png)).decode("ascii")


_b64 = embedded_png


#: metric name -> (label, unit, scale) in the Monte Carlo table
_MC_METRICS = {"residual_rad": ("residual vibration", "rad", 1.0),
               "peak_torque_Nm": ("peak |τ_m|", "N·m", 1.0),
               "max_error_rad": ("max |e1|", "rad", 1.0),
               "convergence_time_s": ("convergence time", "s", 1.0)}


class _Sections(list):
    """The studies' list; ``progress(fraction)`` after each section (figures drawn)."""

    #: sections of a full "beyond" summary (for the fraction; more is capped at 1)
    EXPECTED = 11

    def __init__(self, progress):
        super().__init__()
        self.progress = progress

    def append(self, item) -> None:
        super().append(item)
        self.progress(min(1.0, len(self) / self.EXPECTED))

    def extend(self, items) -> None:
        for item in items:
            self.append(item)


def arm_sections(arms: Mapping[str, Any] | None,
                 vib: Mapping[str, Any] | None) -> list[dict[str, Any]]:
    """The report's multi-link arm sections (figures drawn) from the ``arms`` and
    ``arm_vibration`` entries of the "beyond" summary: what :func:`beyond_studies` ends
    with (the reproduction draws them in the worker that computed the arm studies)."""
    out: list[dict[str, Any]] = []
    if arms:
        out.append(_arms_study(arms))
    if vib:
        out.append(_arm_vibration_study(vib))
        if "error" not in vib:
            out.extend(_arm_recorded_studies(vib))
    return out


def beyond_studies(beyond: Mapping[str, Any], *,
                   progress: Callable[[float], None] | None = None,
                   arms: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """One section per study of the "beyond the paper" summary: title, a few sentences of
    interpretation computed from the numbers, a compact table and figures.
    ``progress(fraction)`` is called as each section is done (its figures drawn);
    ``arms``: :func:`arm_sections` of the summary computed beforehand (else drawn here)."""
    from flexjoint.presentation.plotting import beyond as bplot

    studies: list[dict[str, Any]] = _Sections(progress or (lambda frac: None))
    t_f = beyond.get("t_f_s", 3.0)
    move = beyond.get("move_deg", [10.0, 45.0])
    p = beyond.get("params", {})
    omega = math.sqrt(p["K"] / p["J_l"]) if "K" in p and "J_l" in p else float("nan")

    rows = beyond.get("table") or []
    if rows:
        smooth = [r for r in rows if r.get("peak_torque_Nm") is not None]
        best_band = min(smooth or rows, key=lambda r: r["residual_band10_max_normalised"])
        paper = next((r for r in rows if r["planner"] == "hotp-paper"), None)
        quintic = next((r for r in rows if r["planner"] == "quintic"), None)
        ranked = sorted(smooth, key=lambda r: r["residual_band10_max_normalised"])
        paras = [f"Every planner of the package moves the paper's plant from {move[0]:g}° to "
                 f"{move[1]:g}° in t_f = {t_f:g} s (shaped steps take only the shaper's "
                 "duration). Residuals are per unit move, from the closed form; the band "
                 "column is the worst residual for a natural frequency 10 % off its nominal "
                 f"ω₀ = {omega:.4g} rad/s, the usual robustness measure."]
        txt = (f"Most robust smooth plan: {best_band['planner']} (worst "
               f"{best_band['residual_band10_max_normalised']:.2g} in the ±10 % band")
        if quintic is not None:
            txt += f", vs {quintic['residual_band10_max_normalised']:.2g} for the quintic"
        txt += ")."
        if paper is not None and smooth:
            rank = ranked.index(paper) + 1 if paper in ranked else None
            txt += (f" The paper's HOTP optimum (its own t_f = {paper['duration_s']:g} s) has "
                    f"nominal residual {paper['residual_nominal_normalised']:.2g}"
                    + (f" and ranks {rank} of {len(ranked)} smooth plans for robustness."
                       if rank else "."))
        paras.append(txt)
        head = ["planner", "what it is", "t_f [s]", "residual at ω₀", "worst in ω₀ ± 10 %",
                "peak torque [N·m]"]
        body = [[r["planner"], r["description"], f"{r['duration_s']:.3f}",
                 f"{r['residual_nominal_normalised']:.2g}",
                 f"{r['residual_band10_max_normalised']:.2g}",
                 _g(r.get("peak_torque_Nm"), ".4g", "unbounded (step)")] for r in rows]
        studies.append({"id": "beyond-planners", "title": f"Planners compared at t_f = {t_f:g} s",
                        "paragraphs": paras, "table": {"head": head, "rows": body},
                        "figures": []})

    sens = beyond.get("sensitivity_normalised") or []
    if sens:
        keys = sorted((k for k in sens[0] if k.endswith("%")), key=lambda k: float(k[:-1]))
        data = {"frequency_error": [float(k[:-1]) / 100 for k in keys],
                "residual_normalised": {r["planner"]: [r[k] for k in keys] for r in sens},
                "t_f_s": t_f, "omega_rad_s": omega}
        fig = {"alt": "residual vs frequency error, small multiples by planner family",
               "b64": _b64(_png(bplot.sensitivity_figure(data))),
               "caption": ("A plan that cancels the residual at ω₀ has a notch at 0 %; its width "
                           "is its robustness. First-order zeros (quintic, ZV, zero-residual-7) "
                           "are narrow notches; second-order zeros (ZVD, robust-9) and the "
                           "min-max plan are flat over ±10 %. The grey curve (quintic) is the "
                           f"same in every panel. Computed at {len(keys)} frequency errors; "
                           "flexjoint compare draws it at 121.")}
        studies.append({"id": "beyond-sensitivity", "title": "Sensitivity to the natural frequency",
                        "paragraphs": ["How the residual vibration grows when the real joint "
                                       "frequency differs from the one the plan was designed "
                                       "for (stiffness or inertia error)."],
                        "table": None, "figures": [fig]})

    hl = beyond.get("hotp_limits")
    if hl:
        zeros = hl.get("quintic_zero_durations_s", [])
        exact = max(hl["max_abs_imag_quintic_rotated"], hl["max_abs_real_eps6_rotated"])
        paras = [("The HOTP's single parameter cannot help: in the closed form "
                  "A² = R_q² + ε6²·R₆² (errata) the ε6 term only adds, so the best ε6 at "
                  "any t_f is "
                  f"{hl['best_eps6_at_t_f']:g} (the quintic), and the residual is zero only at "
                  "the quintic's own zero durations t_f = "
                  + ", ".join(f"{z:.4f} s" for z in zeros) + " (for ω₀)."),
                 (f"At t_f = {hl['t_f_s']:g} s the quintic's residual is "
                  f"{hl['residual_quintic_at_t_f']:.3g} per unit move; every unit of ε6² adds "
                  f"{hl['residual_slope_per_eps6_sq_at_t_f']:.3g} to A². The decomposition is "
                  f"exact to {exact:.1g} "
                  "(the two parts are perpendicular in the complex plane).")]
        studies.append({"id": "beyond-hotp", "title": "What the HOTP's ε6 can do",
                        "paragraphs": paras, "table": None, "figures": []})

    tv = beyond.get("peak_torque_vs_duration_Nm")
    if tv:
        names = [k for k in tv[0] if k != "t_f_s"]
        data = {"t_f_s": [r["t_f_s"] for r in tv],
                "peak_torque_Nm": {n: [r.get(n) for r in tv] for n in names}}
        fig = {"alt": "peak ideal motor torque vs duration",
               "b64": _b64(_png(bplot.torque_figure(data))),
               "caption": ("Peak torque falls roughly as 1/t_f² for every plan; at equal duration "
                           "the zero-residual and robust plans need more torque than the "
                           "quintic at short t_f (they bend the motion harder), the shaped "
                           "quintic less.")}
        studies.append({"id": "beyond-torque", "title": "Peak motor torque versus duration",
                        "paragraphs": ["Ideal motor torque (nominal nonlinear plant, eq. 18 "
                                       "command) needed by each plan, for durations 1-5 s."],
                        "table": None, "figures": [fig]})

    et = beyond.get("equal_torque")
    if et:
        rows_e = sorted(et["rows"], key=lambda r: r["t_f_s"] if r["t_f_s"] is not None
                        else math.inf)
        fastest, slowest = rows_e[0], rows_e[-1]
        paras = [(f"Shortest duration of each plan whose residual is at most "
                  f"{et['tol_normalised']:g} per unit move and whose peak torque stays within "
                  f"{et['torque_limit_Nm']:.4g} N·m (the quintic's at 3 s). Fastest: "
                  f"{fastest['planner']} ({_g(fastest['t_f_s'], '.3f')} s); slowest: "
                  f"{slowest['planner']} ({_g(slowest['t_f_s'], '.3f')} s).")]
        head = ["planner", "shortest t_f [s]", "peak torque [N·m]", "residual per unit move"]
        body = [[r["planner"], _g(r["t_f_s"], ".3f"), _g(r["peak_torque_Nm"], ".4g"),
                 _g(r["residual_normalised"], ".2g")] for r in rows_e]
        studies.append({"id": "beyond-equal-torque", "title": "Same torque budget: who is fastest",
                        "paragraphs": paras, "table": {"head": head, "rows": body},
                        "figures": []})

    mc = beyond.get("montecarlo")
    if mc:
        summ = mc.get("summary", [])
        const = sorted({r["metric"] for r in summ
                        if r.get("p5") is not None and r.get("p5") == r.get("max")})
        ref = str(mc.get("reference", ""))
        m = re.match(r"HOTP\(eps6=([-\d.e]+), t_f=([-\d.e]+), start=([-\d.e]+), "
                     r"end=([-\d.e]+)\)", ref)
        if m:
            e6, tf, a0, a1 = (float(x) for x in m.groups())
            ref = (f"the HOTP ε6 = {e6:g}, t_f = {tf:g} s from {math.degrees(a0):.4g}° to "
                   f"{math.degrees(a1):.4g}° (eq. 58)")
        paras = [(f"{mc['n_samples']} closed-loop runs per controller with K, J_m, J_l, Mgl "
                  f"drawn {mc['distribution']} within ±{100 * mc['spread']:g} % (seed "
                  f"{mc['seed']}, dt = {mc['dt_s']:g} s), tracking {ref}.")]
        div = mc.get("diverged", {})
        if div:
            paras.append("Diverged runs: " + ", ".join(f"{c} {n}" for c, n in div.items())
                         + ".")
        if "convergence_time_s" in const:
            flat_rows = [r for r in summ if r["metric"] == "convergence_time_s"
                         and r.get("p5") is not None and r.get("p5") == r.get("max")]
            flat = [r["controller"] for r in flat_rows]
            rest = [r for r in summ if r["metric"] == "convergence_time_s"
                    and r["controller"] not in flat and r.get("max") is not None]
            text = (f"The runs start on the reference (x0 = {mc['x0']}), so e1 mostly stays "
                    f"inside the tolerance band: the convergence time is "
                    f"{_g(flat_rows[0]['p5'], '.3g')} s "
                    f"for every {' and every '.join(flat)} sample (left out of the table)")
            for r in rest:
                ct = mc.get("histograms", {}).get(r["controller"], {}).get("convergence_time_s")
                if ct:
                    late = int(sum(ct["counts"][1:]))
                    text += (f"; {late} of {int(sum(ct['counts']))} {r['controller']} samples "
                             f"leave the band after the start (up to {_g(r['max'], '.3g')} s)")
            paras.append(text + ". It is not a robustness measure here; max |e1| measures "
                                "the tracking quality instead.")
        by = {}
        for r in summ:
            by.setdefault(r["controller"], {})[r["metric"]] = r
        if {"fixed-time", "finite-time"} <= set(by):
            a = by["fixed-time"].get("peak_torque_Nm", {}).get("p50")
            b = by["finite-time"].get("peak_torque_Nm", {}).get("p50")
            ea = by["fixed-time"].get("max_error_rad", {}).get("p50")
            eb = by["finite-time"].get("max_error_rad", {}).get("p50")
            if None not in (a, b, ea, eb):
                paras.append(f"Median peak torque {a:.3g} N·m (fixed-time) vs {b:.3g} N·m "
                             f"(finite-time, its chattering); median max |e1| {ea:.2g} vs "
                             f"{eb:.2g} rad. The residual vibration is set by the plan and the "
                             "plant, not the controller: the two distributions coincide.")
        head = ["controller", "metric", "p5", "median", "p95", "max", "samples"]
        body = [[r["controller"], f"{_MC_METRICS.get(r['metric'], (r['metric'],))[0]} "
                 f"[{_MC_METRICS.get(r['metric'], ('', '?'))[1]}]",
                 _g(r.get("p5"), ".3g"), _g(r.get("p50"), ".3g"), _g(r.get("p95"), ".3g"),
                 _g(r.get("max"), ".3g"), _g(r.get("n_valid"))]
                for r in summ if not (r.get("p5") is not None and r.get("p5") == r.get("max")
                                      and r["metric"] in const)]
        figs = []
        if mc.get("histograms"):
            notes = {"convergence_time_s": "(runs start on\nthe reference)"}
            figs.append({"alt": "Monte Carlo histograms",
                         "b64": _b64(_png(bplot.montecarlo_figure(mc["histograms"],
                                                                  notes=notes))),
                         "caption": ("One row per controller, one panel per metric (own "
                                     "bins). Compare the peak-torque panels: the finite-time "
                                     "controller's chattering costs an order of magnitude "
                                     "more torque. A panel whose samples are all equal shows "
                                     "one bar and the value.")})
        studies.append({"id": "beyond-montecarlo", "title": "Monte Carlo robustness",
                        "paragraphs": paras, "table": {"head": head, "rows": body},
                        "figures": figs})
    studies.extend(arm_sections(beyond.get("arms"), beyond.get("arm_vibration"))
                   if arms is None else arms)
    if beyond.get("digital"):           # issue 27: the digital study's fast form, live
        from flexjoint.presentation.report_digital import digital_section

        studies.append(digital_section(beyond["digital"]))
    return list(studies)


#: how the report names the closed loop of an arm comparison
_ARM_LOOPS = {"fixed-time": "fixed-time NTSMC per joint (paper gains)",
              "finite-time": "finite-time NTSMC per joint",
              "pd-gravity": "motor PD + gravity at the goal",
              "pd-feedforward": "collocated motor PD (K_p = 10 K̂, ζ = 0.7) + the plan's nominal "
                                "feed-forward torque"}


def _arm_loop(name: str) -> str:
    return _ARM_LOOPS.get(name, str(name))


def _arm_assumption(robot: str) -> str | None:
    from flexjoint.models.arm import assumption_note

    return assumption_note(robot)


def _arm_recorded_studies(vib: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One section per further recorded comparison (other controllers, other robots)."""
    from flexjoint.experiments.arm_compare import (
        case_label,
        comparison_rows,
        result_cases,
        target_verdict,
    )
    from flexjoint.presentation.plotting import arm_plans

    out = []
    for key, rec in (vib.get("recorded") or {}).items():
        if key == "planar2" or not rec:
            continue
        mv = rec["move"]
        CASES = result_cases(rec)
        head = ["planner", "duration [s]", *(f"{case_label(c)} [rad]" for c in CASES),
                "peak |τ| [N·m]"]
        assert len(head) == 3 + len(CASES)
        body = comparison_rows(rec)
        rows = {r["name"]: r["residual_rad"] for r in rec["planners"]}
        q = rows.get("quintic") or {}
        ratios = []
        for case in CASES:
            vals = [r[case] for n, r in rows.items() if n != "quintic" and r.get(case)]
            if q.get(case) and vals:
                ratios.append(f"{case_label(case)} {q[case] / min(vals):.3g}×")
        def deg(v):
            return "(" + ", ".join(f"{float(x):g}" for x in v) + ")°"

        paras = [
            f"{mv['robot']}, {deg(mv['start_deg'])} → {deg(mv['goal_deg'])} in "
            f"{mv['t_f_s']:g} s, closed loop: {_arm_loop(rec['controller'])} (controller "
            f"'{rec['controller']}'). Residual vibration by nonlinear simulation as in the "
            "table above (half peak-to-peak over the "
            f"{mv['settle_s']:g} s after the plan; the planner and the controller keep the "
            "nominal model). Quintic residual over the best other planner's, per case: "
            + (", ".join(ratios) if ratios else "n/a") + ".",
            *([f"Assumed robot data: {note}."] if (note := _arm_assumption(mv["robot"]))
              else [])]
        opened = [(r["name"], r["open_loop_residual_rad"]) for r in rec["planners"]
                  if r.get("open_loop_residual_rad")]
        if opened:
            skipped = [r["name"] for r in rec["planners"]
                       if r.get("duration_s") is not None and not r.get("open_loop_residual_rad")]

            def ol(v):
                return "diverged" if v is None else f"{v:.2g}"

            paras.append(
                "Open loop (the nominal feed-forward torque replayed without feedback), "
                + " / ".join(case_label(c) for c in CASES) + " [rad]: "
                + "; ".join(f"{n} " + " / ".join(ol(v.get(c)) for c in CASES)
                            for n, v in opened)
                + (f" (not run for {', '.join(skipped)})" if skipped else "") + ".")
        verdict = target_verdict(rec)

        def factors(name, v=verdict, cases=CASES):
            return " / ".join(f"{v['factors'][name][c]:.3g}×" for c in cases[:3])

        paras.append(
            f"Target (one planner ≥ {verdict['nominal']:g}× below the quintic at nominal and "
            f"≥ {verdict['band']:g}× at both stiffness-band ends): "
            + ("met by " + ", ".join(f"{n} ({factors(n)})" for n in verdict["met_by"])
               if verdict["met_by"] else "not met by any planner")
            + " (" + " / ".join(case_label(c) for c in CASES[:3]) + ").")
        mins = rec.get("minimum_duration")
        if mins:
            lim = next((v.get("torque_limit_Nm") for v in mins.values()), None)
            paras.append(
                "Minimum duration with residual ≤ 1e-3 rad under the torque limit "
                + ("" if lim is None else "(" + ", ".join(f"{x:.3g}" for x in lim) + " N·m) ")
                + "in this loop: " + "; ".join(
                    f"{k} {v['duration_s']:.3g} s" if v["success"] else
                    f"{k} not run" if v.get("not_run") else f"{k} infeasible"
                    for k, v in mins.items()) + ".")
        mj = rec.get("mujoco")
        if mj and "error" not in mj:
            paras.append(
                f"MuJoCo cross-check of the best plan ({mj['plan']}, feed-forward torque "
                f"replayed open loop): {mj['residual_rad']:.3g} rad (flexjoint's own open-loop "
                f"replay {mj['flexjoint_open_loop_residual_rad']:.3g} rad).")
        figs = [{"alt": f"{mv['robot']} residual vs stiffness scale, {rec['controller']}",
                 "b64": _b64(_png(arm_plans.sensitivity_figure(rec))),
                 "caption": "Residual vibration vs the true joint stiffness (scale of the "
                            "model's) in this loop; the shaded band is ±20 %."}]
        out.append({"id": f"beyond-arm-vibration-{key}", "recorded": _recorded_note(rec),
                    "title": f"Vibration-free arm motion: {mv['robot']}, "
                             f"{rec['controller']} loop",
                    "paragraphs": paras, "table": {"head": head, "rows": body},
                    "figures": figs})
    return out


def _arm_vibration_study(vib: Mapping[str, Any]) -> dict[str, Any]:
    """The "Vibration-free arm motion" section (:func:arm_compare.arm_vibration_summary)."""
    title = "Vibration-free arm motion"
    if "error" in vib:
        return {"id": "beyond-arm-vibration", "title": title,
                "paragraphs": [f"Not available: {vib['error']}"], "table": None,
                "figures": []}
    from flexjoint.experiments.arm_compare import case_label, comparison_rows, result_cases
    from flexjoint.presentation.plotting import arm_plans

    live = vib["live"]
    rec = (vib.get("recorded") or {}).get("planar2")
    shown = rec or live
    CASES = result_cases(shown)
    head = ["planner", "duration [s]", *(f"{case_label(c)} [rad]" for c in CASES),
            "peak |τ| [N·m]"]
    assert len(head) == 3 + len(CASES)
    body = comparison_rows(shown)
    mv = shown["move"]
    paras = [
        f"Every planner of flexjoint arm compare on planar2, ({mv['start_deg'][0]:g}°, "
        f"{mv['start_deg'][1]:g}°) → ({mv['goal_deg'][0]:g}°, {mv['goal_deg'][1]:g}°) in "
        f"{mv['t_f_s']:g} s (the shaped plans fit inside it), judged by nonlinear simulation: "
        f"the residual vibration (half peak-to-peak of q − goal over the {mv['settle_s']:g} s "
        f"after the plan) in closed loop ({_arm_loop(shown['controller'])}) on the "
        "nominal arm, with the true joint stiffness −20 %/+20 % and the payload +50 % (the "
        "planner and the controller keep the nominal model). docs/arm-vibration.md describes "
        "each planner and when it fails. 'diverged': the closed loop went unstable (the "
        "fixed-time NTSMC with the paper's gains does a few per cent below the model's "
        "stiffness: 0.6 rad residual at −3 %, 10 rad at −5 %, divergence at −20 %; the "
        "uncancelled (K̂ − K)(θ − q)/B̂ acts as a negative stiffness on the motor error "
        "that its gains, sized for the paper's single link, do not beat on a "
        "stiff arm; the sections below show the collocated motor PD + feed-forward loop, "
        "which keeps every case stable)."]
    if rec is None:
        paras.append("No recorded full comparison is shipped; the table shows the live run "
                     "of the fast planners only.")
    else:
        paras.append(
            "The table was recorded with "
            + str(rec.get("recorded_with", "flexjoint arm compare --robot planar2 --goal 60 -30"))
            + (f" (flexjoint {rec['version']})" if rec.get("version") else "")
            + f" in {rec.get('wall_s', float('nan')):.0f} s (the shaped plans then ran on "
            "the numpy integrator; they now run compiled). Live re-run now (compiled "
            "backends): "
            + "; ".join(f"{r['name']} nominal {r['residual_rad']['nominal']:.3g} rad"
                        for r in live["planners"]) + " (recorded: "
            + "; ".join(f"{r['name']} {r['residual_rad']['nominal']:.3g} rad"
                        for r in rec["planners"] if r["name"] in ("quintic", "flatness"))
            + ").")
        mj = rec.get("mujoco")
        if mj and "error" not in mj:
            paras.append(
                f"MuJoCo cross-check of the best plan ({mj['plan']}): its feed-forward torque "
                f"replayed open loop in the independent MuJoCo model leaves "
                f"{mj['residual_rad']:.3g} rad (flexjoint's own open-loop replay "
                f"{mj['flexjoint_open_loop_residual_rad']:.3g} rad; largest angle difference "
                f"between the two {mj['max_abs_diff_rad']:.3g} rad: the open-loop arm is not "
                "held against gravity, so small integration differences grow).")
        mins = rec.get("minimum_duration")
        if mins:
            paras.append("Minimum duration with residual ≤ 1e-3 rad under the torque limit "
                         "(90 % of the quintic's peak at 1.5 s): " + "; ".join(
                             f"{k} {v['duration_s']:.3g} s" if v["success"] else
                             f"{k} infeasible" for k, v in mins.items()) + ".")
    figs = [{"alt": "residual vs stiffness scale per planner",
             "b64": _b64(_png(arm_plans.sensitivity_figure(shown))),
             "caption": "Residual vibration vs the true joint stiffness (scale of the model's), "
                        "closed loop; the shaded band is ±20 %. Hollow markers: diverged."},
            {"alt": "residual per planner and case",
             "b64": _b64(_png(arm_plans.residual_bars_figure(shown))),
             "caption": "The table as bars (log scale); dotted: the 1e-3 rad target."}]
    if rec is not None and any(r.get("open_loop_residual_rad") for r in rec["planners"]):
        figs.append({"alt": "open-loop residual per planner and case",
                     "b64": _b64(_png(arm_plans.residual_bars_figure(rec, open_loop=True))),
                     "caption": "Open loop (the nominal feed-forward torque replayed without "
                                "feedback): only the exact plan on the exact model comes to "
                                "rest; the others drift because nothing holds the arm."})
    return {"id": "beyond-arm-vibration", "title": title, "paragraphs": paras,
            "table": {"head": head, "rows": body}, "figures": figs,
            "recorded": _recorded_note(rec) if rec is not None else None}


def _arms_study(arms: Mapping[str, Any]) -> dict[str, Any]:
    """The "Multi-link arms" section (data of :func:flexjoint.experiments.arms.arms_summary)."""
    if "error" in arms:
        return {"id": "beyond-arms", "title": "Multi-link arms (planar2)",
                "paragraphs": [f"Not available: {arms['error']}"], "table": None,
                "figures": []}
    import numpy as np

    from flexjoint.presentation.plotting import arms as aplot

    cfg = arms["config"]
    head = ["controller", "motor reference", "torque limit [N·m]", "convergence |e1| < 1e-3 [s]",
            "residual after t_f [rad]", "peak |τ| [N·m]", "saturated"]
    body = []
    for c in arms["cases"]:
        lim = c["torque_limit_Nm"]
        body.append([c["controller"], c["reference"],
                     "none" if lim is None else ", ".join(f"{v:.3g}" for v in lim),
                     ", ".join("never" if v is None else f"{v:.3g}"
                               for v in c["convergence_time_s"]),
                     f"{c['residual_vibration_rad']:.2g}",
                     ", ".join(f"{v:.3g}" for v in c["peak_motor_torque_Nm"]),
                     "yes" if c["saturated"] else "no"])
    series = {k: {kk: np.asarray(vv) for kk, vv in v.items()} for k, v in arms["series"].items()}
    study = {"config": cfg, "cases": [c for c in arms["cases"]], "series": series,
             "plan": {k: np.asarray(v) for k, v in arms["plan"].items()}}
    figs = []
    for ref in ("exact", "static"):
        figs.append({"alt": f"planar2 joint angles, deflections and torques, {ref} reference",
                     "b64": _b64(_png(aplot.arm_tracking_figure(study, reference=ref))),
                     "caption": (f"{ref} motor reference: the link angles follow the plan "
                                 "(dashed); the deflection θ − q is the spring's share of the "
                                 "motion, the torque panel what the motors deliver.")})
    paras = [
        f"The two-link planar arm of issue 11 (rods 2/1 kg, 0.5/0.4 m, K = 200/100 N·m/rad, "
        f"B = 0.05/0.02 kg·m²) moves {tuple(cfg['start_deg'])}° → {tuple(cfg['goal_deg'])}° "
        f"along a degree-9 ({cfg['plan']}) plan in {cfg['t_f']:g} s, starting at rest on the "
        "reference, under three per-joint motor-side laws: the fixed-time and finite-time "
        "NTSMC (the paper's, per joint with φ = θ̈_ref + B⁻¹K(θ − q)) and the PD + gravity "
        "baseline (Tomei 1991). The exact motor reference (flatness: θ_d = q_d + "
        "K⁻¹(M q̈_d + c + g)) leaves no residual vibration on the nominal arm; the paper's "
        "static reading (eq. 18) leaves the dynamic deflection to ring (the joints have no "
        "damping). The limited rows clip every motor to "
        f"{cfg['limit_fraction']:.0%} of the unlimited run's peak torque: the motors lose the "
        "reference and the links swing. Computed by flexjoint.experiments.arms through "
        "flexjoint.simulate (compiled arm backends); docs/arms.md has the model and the "
        "cross-checks (pinocchio, MuJoCo)."]
    return {"id": "beyond-arms", "title": "Multi-link arms (planar2)", "paragraphs": paras,
            "table": {"head": head, "rows": body}, "figures": figs}


# --------------------------------------------------------------------------- page
@functools.lru_cache(maxsize=1)
def _environment():
    import jinja2

    return jinja2.Environment(
        loader=jinja2.PackageLoader("flexjoint.presentation", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"], default_for_string=True),
        undefined=jinja2.StrictUndefined, trim_blocks=False, lstrip_blocks=False)


#: readable labels of the configuration keys (ReproductionConfig, JointParams)
_CONFIG_LABELS = {
    "quick": "quick mode (coarse grids)", "seed": "seed of the PSO",
    "link_length_m": "link length L [m] (mm claims)", "dt_s": "tracking time step dt [s]",
    "method": "tracking integrator", "t_end_s": "tracking horizon [s]",
    "n_sweep": "initial errors in the fixed-time sweep",
    "sweep_max_deg": "largest initial error e1(0) of the sweep [deg]",
    "pso_particles": "PSO particles", "pso_iterations": "PSO iterations",
    "pso_seeds": "PSO seeds for the convergence statistics (claim S4)",
    "tol_e1_rad": "convergence tolerance on e1 [rad]",
    "tol_s": "convergence tolerance on s [rad/s]",
    "tol_e2_rad_s": "convergence tolerance on e2 [rad/s]",
    "eta_f_deg": "goal ηf of the tracking runs [deg]",
    "alpha": "fixed-time gain α", "xi": "fixed-time gain ξ [rad]",
    "T_e_s": "fixed-time gain T_e [s]", "alpha_s": "fixed-time gain α_s",
    "q1": "finite-time gain q1 (eq. 60)", "q2": "finite-time gain q2 (eq. 60)",
    "alpha1": "finite-time gain α1 (eq. 60)", "alpha2": "finite-time gain α2 (eq. 60)",
    "kappa1": "finite-time gain κ1 (eq. 60)", "kappa2": "finite-time gain κ2 (eq. 60)",
    "omega_sgn": "slope of the smoothed sign, sgn(x) ≈ tanh(ω_sgn x)",
    "K": "plant: joint stiffness K [N·m/rad]", "J_m": "plant: motor inertia J_m [kg·m²]",
    "J_l": "plant: link inertia J_l [kg·m²]", "Mgl": "plant: gravity torque Mgl [N·m]",
}
#: readable labels of the stage and computation times
_TIME_LABELS = {
    "compute_s": "paper's figures and claims: computation",
    "figures_and_csv_s": "paper's figures: drawing and CSV files (in parallel with the "
                         "next stages on >= 2 cores)",
    "beyond_s": "beyond the paper (studies, arm comparison live check)",
    "beyond_figures_s": "figures of 'beyond the paper'",
    "waiting_for_figures_s": "waiting for the paper's figures (drawn in parallel)",
    "report_s": "this page (summary, math, HTML)",
    "figs_3_4": "Figs. 3-4 (f_e1)", "figs_5_8": "Figs. 5-8 (plans, PSO)",
    "figs_9_12": "Figs. 9-12 (tracking)", "fixed_time_sweep": "fixed-time property sweep",
    "total": "all of the above",
}


def readable(key: str, labels: Mapping[str, str] | None = None) -> str:
    """A label for a data key: from ``labels`` (configuration, times) or the key with
    its scale words spelled out (``stiffness_minus20`` -> ``stiffness × 0.80``,
    ``payload_plus50`` -> ``payload × 1.50``, ``omega_sgn`` -> ``omega sgn``)."""
    if labels and key in labels:
        return labels[key]
    m = re.fullmatch(r"([a-z]+)_(minus|plus)(\d+)", key)
    if m:
        f = 1 + (-1 if m.group(2) == "minus" else 1) * int(m.group(3)) / 100
        return f"{m.group(1)} × {f:.2f}"
    m = re.fullmatch(r"([a-z]+)_x(\d+(?:\.\d+)?)", key)     # stiffness_x0.80
    if m:
        return f"{m.group(1)} × {m.group(2)}"
    return key.replace("_", " ")


def _source_label(key: str, figures: Mapping[str, Any]) -> str:
    """'fig03_fe1' -> 'Figure 3 (f_e1)'-style names for the provenance table."""
    fd = figures.get(key)
    if fd is not None:
        return f"{fd.paper_ref}: {fd.title}"
    return {"tracking": "Figs. 9-12 (tracking runs)"}.get(key, readable(key))


def _recorded_note(rec: Mapping[str, Any]) -> dict[str, str]:
    """"Recorded on DATE with COMMAND" of a shipped result (not computed by this run)."""
    return {"date": str(rec.get("recorded_on") or "an unrecorded date"),
            "command": str(rec.get("recorded_with") or "flexjoint arm compare"),
            "version": str(rec.get("version") or "?"),
            "wall": (f"{rec['wall_s'] / 60:.0f} min" if isinstance(rec.get("wall_s"),
                                                                   (int, float)) else "")}


#: stands for the run time in a page rendered with ``run_time_s=None``; the caller
#: replaces it once the run (including the page) is measured
RUN_TIME_MARK = "@@flexjoint-run-time-s@@"


def render_report(data, images: Mapping[str, bytes], *, files: Mapping[str, list[str]],
                  run_time_s: float | None, versions_info: Mapping[str, str] | None = None,
                  beyond: Mapping[str, Any] | None = None,
                  stage_times_s: Mapping[str, float] | None = None,
                  studies: list[dict[str, Any]] | None = None,
                  embedded: Mapping[str, str] | None = None) -> str:
    """The HTML page of a reproduction run.

    Parameters
    ----------
    data : ReproductionData
        Result of :func:`flexjoint.experiments.reproduction.run_reproduction`.
    images : mapping key -> PNG bytes
        One rendered figure per ``data.figures`` key (embedded as base64).
    files : mapping key -> list of file names
        Figure and CSV files written for each figure (listed under the figure).
    run_time_s : float or None
        Wall time of the whole run [s] (the one run time the page shows: the CLI prints
        the same number). ``None``: the page holds :data:`RUN_TIME_MARK` instead, for the
        caller to replace with the time measured after rendering (``"%.1f"``).
    versions_info : mapping, optional
        Output of :func:`versions` (computed if omitted).
    beyond : mapping, optional
        JSON-ready "beyond the paper" summary (one section per study, with figures); a
        mapping with an ``"error"`` key is shown as "not available".
    stage_times_s : mapping, optional
        Wall time per stage of the command (compute, figures, beyond) [s].
    studies : list, optional
        ``beyond_studies(beyond)`` computed beforehand (it draws the beyond figures, so a
        caller that measures the run time computes it first).
    embedded : mapping key -> str, optional
        :func:`embedded_png` of ``images`` computed beforehand (e.g. by the worker that
        drew the figures); missing keys are computed here.
    """
    from markupsafe import Markup

    from flexjoint.presentation.formulas import SvgMath

    sm = SvgMath()

    def m(text) -> Markup:
        return Markup(sm.prose("" if text is None else str(text)))

    cfg = data.config
    run_time = RUN_TIME_MARK if run_time_s is None else f"{run_time_s:.1f}"
    vers = dict(versions_info or versions())
    counts = {v: sum(c.verdict == v for c in data.claims) for v in _VERDICT_CLASS}
    figures = []
    for key, fd in data.figures.items():
        figures.append({
            "key": key, "heading": f"{fd.paper_ref}: {fd.title}", "alt": fd.title,
            "b64": (embedded or {}).get(key) or embedded_png(images[key]),
            "caption": figure_caption(key, data.summary) or str(fd.meta.get("note", "")),
            "source": data.sources.get(key, ""), "files": ", ".join(files.get(key, []))})
    toc = [{"id": "claims", "title": "Claims: paper vs flexjoint", "children": []},
           {"id": "figures", "title": "Figures of the paper, regenerated",
            "children": [{"id": f["key"], "title": f["heading"]} for f in figures]}]
    beyond_ctx = None
    if beyond is not None and len(beyond):
        if "error" in beyond:
            beyond_ctx = {"error": str(beyond["error"]), "intro": "", "studies": []}
        else:
            if studies is None:
                studies = beyond_studies(beyond)
            beyond_ctx = {"error": None, "studies": studies,
                          "intro": ("Extensions of flexjoint on the paper's plant "
                                    "(flexjoint.experiments.beyond.beyond_summary; "
                                    "docs/beyond.md has the full study, flexjoint compare and "
                                    "flexjoint montecarlo run it at full size).")}
            toc.append({"id": "beyond", "title": "Beyond the paper",
                        "children": [{"id": s["id"], "title": s["title"]} for s in studies]})
    headings: list = []
    md = errata_markdown()
    title = next((ln for ln in md.splitlines() if ln.startswith("# ")), "")
    if title:  # the section heading replaces the file's own title
        md = md.replace(title, "", 1)
    errata_html = markdown_to_html(md, heading_offset=1, headings=headings, svgmath=sm)
    toc.append({"id": "errata", "title": "Paper errata",
                "children": [{"id": i, "title": t} for lvl, i, t in headings if lvl == 3]})
    toc += [{"id": "config", "title": "Configuration", "children": []},
            {"id": "provenance", "title": "Seed, versions, sources and run time",
             "children": []}]
    config_rows = ([(readable(k, _CONFIG_LABELS), v) for k, v in cfg.to_dict().items()]
                   + [(readable(k, _CONFIG_LABELS), v)
                      for k, v in data.params.to_dict().items()])
    ic = data.summary.get("integrator_check", {})
    checks = []
    if ic:
        diff = ic.get("max_abs_difference_s")
        checks.append((f"integrator cross-check (Figs. 9-12): max |Δ convergence time|, "
                       f"{ic.get('primary')} vs {ic.get('other')}",
                       "a run converged with one integrator only" if diff is None
                       else f"{diff:.4f} s"))
    checks.append(("tracking time step", f"{data.summary.get('tracking_dt_s', cfg.dt_s):g} s"))
    stages = dict(stage_times_s or {})
    time_rows = [(f"stage: {readable(k, _TIME_LABELS)}", f"{v:.2f} s")
                 for k, v in stages.items()]
    time_rows += [(f"inside the first stage: {readable(k, _TIME_LABELS)}", f"{v:.2f} s")
                  for k, v in data.timings_s.items() if k != "total"]
    provenance_rows = ([("seed", cfg.seed)] + checks + list(vers.items())
                       + [(f"source: {_source_label(k, data.figures)}", v)
                          for k, v in data.sources.items()]
                       + [("run time of flexjoint reproduce (measured once; the command "
                           "prints the same number)", f"{run_time} s")] + time_rows)
    page = _environment().get_template("report.html.j2").render(
        css=_CSS, claims=data.claims, counts=counts, verdict_class=_VERDICT_CLASS,
        run_time=run_time, quick=cfg.quick, seed=cfg.seed, toc=toc, figures=figures,
        beyond=beyond_ctx, errata_html=Markup(errata_html), config_rows=config_rows,
        provenance_rows=provenance_rows, m=m)
    page = page.replace("<!--MATHDEFS-->", sm.defs(), 1)
    return page.rstrip("\n") + "\n"
