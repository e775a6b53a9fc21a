"""report.html opened in headless Chromium (Debian's /usr/bin/chromium driven by
Playwright): no sideways scrolling at 1024 or 700 px, the claims table's verdicts visible
at 700 px, a short page (collapsible sections, every contents link opens its section),
every image loaded, math in one way (inline SVG, no MathML, no ASCII notation left in
the prose), readable labels instead of keys, recorded sections marked, one run time."""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path

import pytest

from flexjoint.cli import main

CHROMIUM = Path("/usr/bin/chromium")

pytestmark = [pytest.mark.slow,   # slow tier (README, Run the tests)
              pytest.mark.skipif(not CHROMIUM.exists(),
                                 reason="needs Debian's chromium at /usr/bin/chromium")]

_INFO = """() => {
  const vis = el => { const r = el.getBoundingClientRect(); return r.width > 0 && r.height > 0; };
  return {
    scrollWidth: document.scrollingElement.scrollWidth,
    scrollHeight: document.scrollingElement.scrollHeight,
    innerWidth: window.innerWidth,
    images: Array.from(document.images).map(i => ({
        w: i.naturalWidth, complete: i.complete, shown: i.getBoundingClientRect().width})),
    mathml: document.querySelectorAll('math').length,
    svgmath: document.querySelectorAll('svg.math, svg.mathd').length,
    svgmath_shown: Array.from(document.querySelectorAll('svg.math')).filter(vis).length,
    uses: Array.from(document.querySelectorAll('svg use')).map(u => u.getAttribute('href')),
    anchors: Array.from(document.querySelectorAll('a[href^="#"]')).map(
        a => a.getAttribute('href')),
    ids: Array.from(document.querySelectorAll('[id]')).map(e => e.id),
    h2: Array.from(document.querySelectorAll('h2')).map(h => h.textContent),
    verdicts: Array.from(document.querySelectorAll('table.claims td.v')).map(td => {
        const r = td.getBoundingClientRect(); return {left: r.left, right: r.right,
        width: r.width, text: td.textContent}; }),
    lead: document.querySelector('p.lead').textContent,
    recorded: Array.from(document.querySelectorAll('details.recorded')).map(
        d => (d.querySelector('p.rec-note') || {textContent: ''}).textContent),
  };
}"""

_OPEN_ALL_TEXT = """() => {
  document.querySelectorAll('details').forEach(d => d.open = true);
  const c = document.body.cloneNode(true);
  c.querySelectorAll('code, pre, svg').forEach(e => e.remove());
  document.body.appendChild(c); const t = c.innerText; c.remove();
  return {text: t, height: document.scrollingElement.scrollHeight};
}"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason='needs playwright: pip install "flexjoint[browser]"')
    out = tmp_path_factory.mktemp("report")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    url = (out / "report.html").resolve().as_uri()
    info = {"stdout": buf.getvalue(), "out": out}
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=str(CHROMIUM),
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"])
        try:
            for width in (1024, 700):
                page = browser.new_page(viewport={"width": width, "height": 800})
                page.goto(url, wait_until="load")
                info[width] = page.evaluate(_INFO)
                if width == 1024:
                    # following a contents link opens the (closed) section of a figure
                    page.click('nav.toc a[href="#fig09_track_eta5_ts1"]')
                    info["fig9_shown"] = page.evaluate(
                        "document.querySelector('#fig09_track_eta5_ts1 img')"
                        ".getBoundingClientRect().width")
                    info["all"] = page.evaluate(_OPEN_ALL_TEXT)
                page.close()
        finally:
            browser.close()
    return info


@pytest.mark.parametrize("width", [1024, 700])
def test_page_does_not_scroll_sideways(report, width):
    info = report[width]
    assert info["innerWidth"] == width
    assert info["scrollWidth"] <= info["innerWidth"], info["scrollWidth"]


def test_claims_verdicts_are_visible_at_700px(report):
    """Issue 24: at 700 px the claims table clipped its verdict column."""
    info = report[700]
    assert len(info["verdicts"]) >= 20
    for v in info["verdicts"]:
        assert v["width"] > 20 and 0 <= v["left"] and v["right"] <= info["innerWidth"], v


def test_page_is_short_and_contents_links_open_their_section(report):
    """Issue 24: the page was a 36,000 px scroll; now every section is collapsible and
    only the claims are open at first."""
    assert report[1024]["scrollHeight"] < 9000, report[1024]["scrollHeight"]
    assert report["all"]["height"] > 3 * report[1024]["scrollHeight"]  # all of it is there
    assert report["fig9_shown"] > 500
    ids = set(report[1024]["ids"])
    assert report[1024]["anchors"] and all(a[1:] in ids for a in report[1024]["anchors"])
    for section in ("Contents", "Claims", "Beyond the paper", "Paper errata"):
        assert any(section in h for h in report[1024]["h2"]), section


def test_no_literal_markdown_or_ascii_math_in_the_text(report):
    text = report["all"]["text"]
    assert "**" not in text and "`" not in text and "$" not in text
    assert not re.search(r"\[[^\]\n]+\]\([^)\n]+\)", text)
    # the notation became math (code names such as time_bounds stay, in <code> or text)
    for ascii_math in ("T_s", "f_e1", "t_f", "J_m", "rad^(", "p_id", "^{"):
        assert ascii_math not in text, ascii_math
    # readable labels instead of keys
    for key in ("compute_s", "omega_sgn", "stiffness_minus20", "stiffness minus20",
                "figures_and_csv_s", "time: total"):
        assert key not in text, key


def test_math_is_one_way_inline_svg(report):
    info = report[1024]
    assert info["mathml"] == 0
    assert info["svgmath"] >= 50 and info["svgmath_shown"] >= 10
    ids = set(info["ids"])
    assert info["uses"] and all(u[1:] in ids for u in info["uses"])


def test_every_image_loaded_and_fits(report):
    imgs = report[1024]["images"]
    assert len(imgs) >= 11
    for im in imgs:
        assert im["complete"] and im["w"] > 0, im
        assert im["shown"] <= report[1024]["innerWidth"]


def test_recorded_sections_say_when_and_how(report):
    rec = report[1024]["recorded"]
    assert rec, "the shipped arm comparisons are marked as recorded"
    for note in rec:
        assert re.search(r"Recorded on \d{4}-\d{2}-\d{2} with", note), note
        assert "flexjoint" in note or "record_arm_compare" in note


def test_one_run_time(report):
    """Issue 24: the command, the page's header and the provenance table showed three
    different run times; now one measured number."""
    printed = float(re.search(r"\(([\d.]+) s\); claims", report["stdout"]).group(1))
    header = float(re.search(r"Run time ([\d.]+) s", report[1024]["lead"]).group(1))
    timings = json.loads((report["out"] / "timings.json").read_text())
    assert printed == header == round(timings["run_time_s"], 1)
    stages = dict(timings["stage_times_s"])
    # with worker processes the paper's figures are drawn beside the main path (their time
    # overlaps it); the main path's stages add up to at most the one run time
    beside = stages.pop("figures_and_csv_s", 0.0) if timings["parallel_workers"] else 0.0
    assert sum(stages.values()) <= timings["run_time_s"] + 1e-6
    assert beside <= timings["run_time_s"] + 1e-6
