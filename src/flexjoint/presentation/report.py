"""Self-contained HTML report of a reproduction run (claims table, figures, errata).

Presentation layer. :func:`render_report` builds one HTML page with every figure embedded
as a base64 ``data:`` URI, no script, no stylesheet link and no external URL in any
``src``/``href`` attribute, so it opens offline. The errata section is the package data
file ``flexjoint/data/paper-errata.md`` (read with :mod:`importlib.resources`), rendered by
a small Markdown subset converter (headings, lists, code, emphasis; links shown as text).
"""

from __future__ import annotations

import base64
import html
import importlib.resources
import platform
import re
from collections.abc import Mapping
from typing import Any

__all__ = ["render_report", "errata_markdown", "markdown_to_html", "versions",
           "claims_markdown"]

_VERDICT_CLASS = {"reproduced": "ok", "differs": "diff", "cannot be checked": "na"}

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1200px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;width:100%;font-size:.9em}
th,td{border:1px solid #ccc;padding:.35em .5em;vertical-align:top;text-align:left}
th{background:#f3f3f3}tr.ok td.v{background:#e3f6e3}tr.diff td.v{background:#fde8cf}
tr.na td.v{background:#eee}td.v{font-weight:600;white-space:nowrap}
figure{margin:1.5em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.9em;color:#555}code,pre{background:#f6f6f6;font-size:.9em}
pre{padding:.6em;overflow-x:auto}.small{font-size:.85em;color:#555}
"""


def errata_markdown() -> str:
    """The errata file shipped with the package (``flexjoint/data/paper-errata.md``)."""
    return (importlib.resources.files("flexjoint") / "data" / "paper-errata.md").read_text(
        encoding="utf-8")


def _inline(text: str) -> str:
    """Escape and apply inline Markdown: `code`, **bold**, *italic*, [text](url) -> text."""
    out = []
    for i, part in enumerate(re.split(r"(`[^`]*`)", text)):
        if i % 2:
            out.append(f"<code>{html.escape(part[1:-1])}</code>")
            continue
        part = re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r"\1 (\2)", part)
        part = html.escape(part)
        part = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", part)
        part = re.sub(r"(?<![\w*])\*([^*\s][^*]*)\*(?!\w)", r"<em>\1</em>", part)
        out.append(part)
    return "".join(out)


def _table_cells(line: str) -> list[str]:
    line = line.strip()
    if line.startswith("|"):
        line = line[1:]
    if line.endswith("|") and not line.endswith("\\|"):
        line = line[:-1]
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)]


_TABLE_SEP = re.compile(r"^\s*\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")


def markdown_to_html(md: str, *, heading_offset: int = 1) -> str:
    """Convert a Markdown subset to HTML: headings, paragraphs, lists, fenced code, pipe
    tables, inline code/bold/italic. Links become plain text; raw HTML is escaped."""
    lines = md.splitlines()
    out: list[str] = []
    para: list[str] = []
    list_tag: str | None = None
    in_code = False
    code: list[str] = []

    def flush_para():
        if para:
            out.append("<p>" + _inline(" ".join(para)) + "</p>")
            para.clear()

    def close_list():
        nonlocal list_tag
        if list_tag:
            out.append(f"</{list_tag}>")
            list_tag = None

    i = 0
    while i < len(lines):
        line = lines[i]
        i += 1
        if line.strip().startswith("```"):
            if in_code:
                out.append("<pre><code>" + html.escape("\n".join(code)) + "</code></pre>")
                code.clear()
                in_code = False
            else:
                flush_para()
                close_list()
                in_code = True
            continue
        if in_code:
            code.append(line)
            continue
        if (line.lstrip().startswith("|") and i < len(lines)
                and _TABLE_SEP.match(lines[i])):
            flush_para()
            close_list()
            head = _table_cells(line)
            rows = []
            i += 1
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                rows.append(_table_cells(lines[i]))
                i += 1
            out.append("<table><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head)
                       + "</tr>" + "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>"
                                                            for c in r) + "</tr>"
                                           for r in rows) + "</table>")
            continue
        m = re.match(r"^(#{1,6})\s+(.*)$", line)
        if m:
            flush_para()
            close_list()
            level = min(len(m.group(1)) + heading_offset, 6)
            out.append(f"<h{level}>{_inline(m.group(2))}</h{level}>")
            continue
        m = re.match(r"^\s*([-*]|\d+\.)\s+(.*)$", line)
        if m:
            flush_para()
            tag = "ol" if m.group(1)[0].isdigit() else "ul"
            if list_tag != tag:
                close_list()
                out.append(f"<{tag}>")
                list_tag = tag
            out.append(f"<li>{_inline(m.group(2))}</li>")
            continue
        if not line.strip():
            flush_para()
            close_list()
            continue
        if list_tag and line.startswith("  "):
            out[-1] = out[-1][:-5] + " " + _inline(line.strip()) + "</li>"
            continue
        close_list()
        para.append(line.strip())
    if in_code:
        out.append("<pre><code>" + html.escape("\n".join(code)) + "</code></pre>")
    flush_para()
    close_list()
    return "\n".join(out)


def versions() -> dict[str, str]:
    """Versions of Python, flexjoint and the numerical stack, and the platform."""
    from importlib.metadata import PackageNotFoundError, version

    from flexjoint._version import __version__

    out = {"flexjoint": __version__, "python": platform.python_version(),
           "platform": platform.platform()}
    for pkg in ("numpy", "scipy", "matplotlib", "numba"):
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


def _table(rows: list[tuple[str, Any]]) -> str:
    body = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"
                   for k, v in rows)
    return f"<table>{body}</table>"


def _cell(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list) and len(v) > 8:
        return f"[{len(v)} values]"
    return str(v)


def _render_beyond(d: Mapping[str, Any], level: int = 3) -> str:
    """Generic rendering of the JSON-ready 'beyond the paper' summary: scalars as a
    key/value table, lists of records as tables, nested mappings as subsections."""
    scalars = [(k, v) for k, v in d.items() if not isinstance(v, (dict, list))
               or (isinstance(v, list) and not (v and isinstance(v[0], dict)))]
    parts = [_table([(k, _cell(v)) for k, v in scalars])] if scalars else []
    for k, v in d.items():
        if isinstance(v, list) and v and isinstance(v[0], dict):
            cols = list(dict.fromkeys(c for row in v for c in row))
            head = "".join(f"<th>{html.escape(str(c))}</th>" for c in cols)
            body = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(row.get(c, '')))}</td>"
                                            for c in cols) + "</tr>" for row in v)
            parts.append(f"<h{level}>{html.escape(str(k))}</h{level}>"
                         f"<table><tr>{head}</tr>{body}</table>")
        elif isinstance(v, dict):
            parts.append(f"<h{level}>{html.escape(str(k))}</h{level}>"
                         + _render_beyond(v, min(level + 1, 6)))
    return "\n".join(parts)


def render_report(data, images: Mapping[str, bytes], *, files: Mapping[str, list[str]],
                  run_time_s: float, versions_info: Mapping[str, str] | None = None,
                  beyond: Mapping[str, Any] | None = None,
                  stage_times_s: Mapping[str, float] | None = None) -> str:
    """The HTML page of a reproduction run.

    Parameters
    ----------
    data : ReproductionData
        Result of :func:`flexjoint.experiments.reproduction.run_reproduction`.
    images : mapping key -> PNG bytes
        One rendered figure per ``data.figures`` key (embedded as base64).
    files : mapping key -> list of file names
        Figure and CSV files written for each figure (listed under the figure).
    run_time_s : float
        Wall time of the whole run [s].
    versions_info : mapping, optional
        Output of :func:`versions` (computed if omitted).
    stage_times_s : mapping, optional
        Wall time per stage of the command (compute, figures, beyond) [s].
    beyond : mapping, optional
        Optional JSON-ready "beyond the paper" summary (rendered generically); a mapping
        with an ``"error"`` key is shown as "not available".
    """
    cfg = data.config
    vers = dict(versions_info or versions())
    n_ok = sum(c.verdict == "reproduced" for c in data.claims)
    n_diff = sum(c.verdict == "differs" for c in data.claims)
    n_na = sum(c.verdict == "cannot be checked" for c in data.claims)
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        "<title>flexjoint reproduction report</title>", f"<style>{_CSS}</style></head><body>",
        "<h1>flexjoint reproduction of Guan et al. (PSO-optimised HOTP + fixed-time NTSMC)</h1>",
        f"<p>{len(data.claims)} quantitative claims: <strong>{n_ok} reproduced</strong>, "
        f"<strong>{n_diff} differ</strong>, <strong>{n_na} cannot be checked</strong>. "
        f"Run time {run_time_s:.1f} s{' (quick mode: coarse grids)' if cfg.quick else ''}, "
        f"seed {cfg.seed}.</p>",
        "<h2 id='claims'>Claims: paper vs flexjoint</h2>",
        "<table><tr><th>id</th><th>where</th><th>claim</th><th>paper</th><th>flexjoint</th>"
        "<th>verdict</th><th>why / notes</th></tr>",
    ]
    for c in data.claims:
        cls = _VERDICT_CLASS.get(c.verdict, "na")
        parts.append(
            f"<tr class='{cls}'><td>{html.escape(c.id)}</td><td>{html.escape(c.where)}</td>"
            f"<td>{html.escape(c.claim)}</td><td>{html.escape(c.paper)}</td>"
            f"<td>{html.escape(c.flexjoint)}</td><td class='v'>{html.escape(c.verdict)}</td>"
            f"<td>{html.escape(c.detail)}</td></tr>")
    parts.append("</table>")
    parts.append(
        "<p class='small'>Millimetre values of the paper are link-tip displacements, but the "
        "paper gives no link length. flexjoint measures link angles; re-run with "
        "<code>flexjoint reproduce --link-length M</code> to convert them (arc length "
        "L·angle).</p>")
    parts.append("<h2 id='figures'>Figures</h2>")
    for key, fd in data.figures.items():
        b64 = base64.b64encode(images[key]).decode("ascii")
        listed = ", ".join(files.get(key, []))
        parts.append(
            f"<figure id='{html.escape(key)}'><img alt='{html.escape(fd.title)}' "
            f"src='data:image/png;base64,{b64}'><figcaption>{html.escape(fd.paper_ref)}: "
            f"{html.escape(fd.title)}. {html.escape(str(fd.meta.get('note', '')))} "
            f"Source: {html.escape(data.sources.get(key, ''))}. "
            f"Files: {html.escape(listed)}</figcaption></figure>")
    if beyond:
        parts.append("<h2 id='beyond'>Beyond the paper</h2>")
        if "error" in beyond:
            parts.append(f"<p><strong>Not available:</strong> {html.escape(str(beyond['error']))}"
                         "</p>")
        else:
            parts.append("<p>Extensions of flexjoint (flexjoint.experiments.beyond."
                         "beyond_summary); see docs/beyond.md and <code>flexjoint compare"
                         "</code> / <code>flexjoint montecarlo</code>.</p>")
            parts.append(_render_beyond(beyond))
    parts.append("<h2 id='errata'>Paper errata (docs/paper-errata.md)</h2>")
    parts.append(markdown_to_html(errata_markdown(), heading_offset=2))
    parts.append("<h2 id='config'>Configuration</h2>")
    parts.append(_table([(k, v) for k, v in cfg.to_dict().items()]
                        + [(f"plant {k}", v) for k, v in data.params.to_dict().items()]))
    parts.append("<h2 id='provenance'>Seed, versions, sources and run time</h2>")
    ic = data.summary.get("integrator_check", {})
    checks = []
    if ic:
        diff = ic.get("max_abs_difference_s")
        checks.append((f"integrator cross-check (Figs. 9-12): max |Δ convergence time|, "
                       f"{ic.get('primary')} vs {ic.get('other')}",
                       "a run converged with one integrator only" if diff is None
                       else f"{diff:.4f} s"))
    checks.append(("tracking time step", f"{data.summary.get('tracking_dt_s', cfg.dt_s):g} s"))
    parts.append(_table([("seed", cfg.seed)] + checks + list(vers.items())
                        + [(f"source: {k}", v) for k, v in data.sources.items()]
                        + [(f"time: {k}", f"{v:.2f} s") for k, v in data.timings_s.items()]
                        + [(f"stage: {k}", f"{v:.2f} s")
                           for k, v in (stage_times_s or {}).items()]
                        + [("total wall time", f"{run_time_s:.2f} s")]))
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
