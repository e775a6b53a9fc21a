"""report.html opened in headless Chromium (Debian's /usr/bin/chromium driven by
Playwright): no sideways scrolling at 1024 px, no literal Markdown, every image loaded,
formulas as MathML, every table of contents link resolves."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from flexjoint.cli import main

CHROMIUM = Path("/usr/bin/chromium")

pytestmark = [pytest.mark.slow,   # slow tier (README, Run the tests)
              pytest.mark.skipif(not CHROMIUM.exists(),
                                 reason="needs Debian's chromium at /usr/bin/chromium")]


@pytest.fixture(scope="module")
def page_info(tmp_path_factory):
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason='needs playwright: pip install "flexjoint[browser]"')
    out = tmp_path_factory.mktemp("report")
    assert main(["reproduce", "--quick", "--quiet", "--out", str(out)]) == 0
    url = (out / "report.html").resolve().as_uri()
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=str(CHROMIUM),
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"])
        try:
            page = browser.new_page(viewport={"width": 1024, "height": 800})
            page.goto(url, wait_until="load")
            info = page.evaluate("""() => ({
                scrollWidth: document.scrollingElement.scrollWidth,
                innerWidth: window.innerWidth,
                text: document.body.innerText,
                images: Array.from(document.images).map(i => ({
                    w: i.naturalWidth, complete: i.complete,
                    shown: i.getBoundingClientRect().width})),
                math: document.querySelectorAll('math').length,
                anchors: Array.from(document.querySelectorAll('a[href^="#"]')).map(
                    a => a.getAttribute('href')),
                ids: Array.from(document.querySelectorAll('[id]')).map(e => e.id),
                h2: Array.from(document.querySelectorAll('h2')).map(h => h.textContent),
            })""")
        finally:
            browser.close()
    return info


def test_page_does_not_scroll_sideways_at_1024px(page_info):
    assert page_info["innerWidth"] == 1024
    assert page_info["scrollWidth"] <= page_info["innerWidth"], page_info["scrollWidth"]


def test_no_literal_markdown_in_the_text(page_info):
    text = page_info["text"]
    assert "**" not in text
    assert "`" not in text
    assert not re.search(r"\[[^\]\n]+\]\([^)\n]+\)", text)
    assert "$" not in text  # every formula was converted


def test_every_image_loaded_and_fits(page_info):
    imgs = page_info["images"]
    assert len(imgs) >= 11
    for im in imgs:
        assert im["complete"] and im["w"] > 0, im
        assert im["shown"] <= page_info["innerWidth"]


def test_formulas_are_mathml_and_toc_resolves(page_info):
    assert page_info["math"] >= 3
    ids = set(page_info["ids"])
    assert page_info["anchors"] and all(a[1:] in ids for a in page_info["anchors"])
    for section in ("Contents", "Claims", "Beyond the paper", "Paper errata"):
        assert any(section in h for h in page_info["h2"]), section
