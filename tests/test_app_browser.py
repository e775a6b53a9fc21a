"""``flexjoint app`` in a real browser: Debian's chromium driven by Playwright (no mocks).

One server (``python -m flexjoint app --no-browser`` on a free port, in a subprocess) and
one headless chromium for the module. The displayed numbers are compared with an
independent computation through the public library (``fj.simulate`` +
``fj.metrics.tracking_metrics``, the calls ``flexjoint track`` makes), the exported TOML is
replayed with the CLI, and bad input must show the library's own message.
"""

from __future__ import annotations

import io
import json
import math
import os
import socket
import subprocess
import sys
import time
import urllib.request
import warnings
from pathlib import Path
from urllib.parse import parse_qs, urlparse

import pytest

CHROMIUM = "/usr/bin/chromium"
if not os.path.exists(CHROMIUM):
    pytest.skip(f"{CHROMIUM} is missing (Debian package 'chromium'; .ci/run installs it)",
                allow_module_level=True)

pytest.importorskip("panel", reason='the app extra is missing: pip install "flexjoint[app]"')
sync_api = pytest.importorskip("playwright.sync_api",
                               reason='pip install "flexjoint[browser]"')

import flexjoint as fj  # noqa: E402
from flexjoint.errors import DoubtfulSettingWarning  # noqa: E402

pytestmark = pytest.mark.slow  # slow tier (README, Run the tests)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    port = _free_port()
    log = tmp_path_factory.mktemp("app") / "server.log"
    logf = open(log, "w", encoding="utf-8")  # noqa: SIM115 - closed at teardown
    proc = subprocess.Popen(
        [sys.executable, "-m", "flexjoint", "app", "--port", str(port), "--no-browser"],
        stdout=logf, stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}/"
    deadline = time.monotonic() + 90
    while True:  # wait for the port, then load one page (a page is a whole session)
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                pass
            with urllib.request.urlopen(url, timeout=60) as r:
                assert r.status == 200
            break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            logf.close()
            pytest.fail(f"the app server did not start within 90 s: {log.read_text()}")
        time.sleep(0.3)
    yield url
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    logf.close()


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-dev-shm-usage"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(browser, server):
    """One page for the module (a page load is a whole server session: seconds on 2 busy
    cores); each test reads the state it starts from instead of assuming defaults."""
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
    pg = ctx.new_page()
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    _load(pg, server)
    yield pg
    ctx.close()
    assert not errors, errors


def _library(Ts=1.0, eps6=4.2146e-3, tf=2.928, K=120.0, dt=5e-4, duration=6.0):
    """The numbers of ``flexjoint track`` for these settings, straight from the library."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)  # the paper's xi = 0.55
        ctrl = fj.FixedTimeNTSMC(alpha=0.6, xi=0.55, T_e=0.3, T_s=Ts, alpha_s=0.1)
    ref = fj.HOTP(eps6, tf, math.radians(5.0), math.radians(45.0))
    params = fj.JointParams(K=K, J_m=10.0, J_l=8.0, Mgl=10.0)
    res = fj.simulate(params, ctrl, ref, t_span=(0.0, duration), dt=dt)  # every step kept
    return fj.metrics.tracking_metrics(res, tf, tol=1e-3)


def _shown(page) -> dict:
    """Exact values behind the verdict (data-value attributes) and the settings they are
    for, read from one verdict element in one go (no mix of two updates)."""
    box = page.locator(".fj-verdict-box").first
    raw = box.evaluate("""el => ({
        settings: el.dataset.settings,
        residual: el.querySelector('.fj-residual').dataset.value,
        convergence: el.querySelector('.fj-convergence').dataset.value,
        torque: el.querySelector('.fj-peak-torque').dataset.value})""")
    out = {k: (None if v == "none" else float(v)) for k, v in raw.items() if k != "settings"}
    out["settings"] = json.loads(raw["settings"])
    return out


def _wait_for(page, predicate, what: str, timeout: float = 20.0):
    deadline = time.monotonic() + timeout
    while True:
        shown = _shown(page)
        if predicate(shown):
            return shown
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}; page shows {shown}")
        page.wait_for_timeout(100)


def _load(page, url):
    page.goto(url)
    page.wait_for_selector(".fj-residual", timeout=30000)
    page.wait_for_timeout(500)  # let Bokeh draw the canvases


def _plot_png(page) -> bytes:
    return page.locator(".fj-plots").first.screenshot()


def _not_blank(png: bytes) -> float:
    from PIL import Image

    im = Image.open(io.BytesIO(png)).convert("L")
    hist = im.histogram()
    return 1.0 - hist[255] / sum(hist)  # fraction of pixels that are not pure white


def _expect_equal(shown, lib):
    assert shown["residual"] == lib["residual_vibration_amplitude_rad"]
    assert shown["convergence"] == lib["convergence_time_s"]
    assert shown["torque"] == lib["peak_motor_torque_Nm"]


def test_slider_updates_numbers_and_plot(page):
    first = _shown(page)
    _expect_equal(first, _library())
    before = _plot_png(page)
    assert _not_blank(before) > 0.05

    handle = page.locator(".fj-Ts .noUi-handle").first
    if not handle.is_visible():     # the gains start folded: unfold them, as a user would
        page.get_by_text("Fixed-time gains").first.click()
        handle.wait_for(state="visible", timeout=10000)
    for target in (1.05, 1.1):  # one keyboard step (0.05 s) at a time, as a user would
        handle.focus()
        page.keyboard.press("ArrowRight")
        shown = _wait_for(page, lambda s, ts=target: s["settings"]["Ts"] == ts,
                          f"T_s = {target} s in the verdict")
    assert math.isclose(float(parse_qs(urlparse(page.url).query)["Ts"][0]), 1.1)  # URL state
    lib = _library(Ts=1.1)
    _expect_equal(shown, lib)
    assert shown["convergence"] != first["convergence"]  # the change shows
    page.wait_for_timeout(400)
    after = _plot_png(page)
    assert after != before
    assert _not_blank(after) > 0.05


def test_invalid_value_shows_library_message_and_keeps_plot(page):
    before = _shown(page)
    Ts = before["settings"]["Ts"]
    box = page.locator(".fj-K input").first
    box.fill("-5")
    box.press("Enter")
    msg = page.locator(".fj-error-K .fj-msg").first
    msg.wait_for(state="visible", timeout=10000)
    with pytest.raises(fj.InvalidParameterError) as info:
        fj.JointParams(K=-5.0, J_m=10.0, J_l=8.0, Mgl=10.0)
    assert msg.inner_text().strip() == str(info.value)
    assert "Traceback" not in page.content()
    # the last valid result stays on screen
    assert _shown(page) == before
    # fixing the value recovers
    box.fill("100")
    box.press("Enter")
    shown = _wait_for(page, lambda s: s["settings"]["K"] == 100.0, "K = 100 in the verdict")
    _expect_equal(shown, _library(K=100.0, Ts=Ts))
    assert not page.locator(".fj-error-K .fj-msg").count()


def test_export_toml_replays_with_the_cli(server, page, tmp_path):
    page.goto("about:blank")
    _load(page, server + "?Ts=2.0&eps6=0.01")  # the URL query sets the view
    shown = _wait_for(page, lambda s: s["settings"]["Ts"] == 2.0, "T_s = 2 from the URL")
    assert shown["settings"]["eps6"] == 0.01
    _expect_equal(shown, _library(Ts=2.0, eps6=0.01))
    with page.expect_download() as dl:
        page.locator(".fj-save-toml button").first.click()
    path = tmp_path / "app.toml"
    dl.value.save_as(path)
    text = path.read_text(encoding="utf-8")
    assert "replay: flexjoint track --config" in text and "NOT an exact replay" not in text
    r = subprocess.run([sys.executable, "-m", "flexjoint", "track", "--config", str(path),
                        "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    cli = json.loads(r.stdout)
    assert cli["residual_vibration_amplitude_rad"] == shown["residual"]
    assert cli["convergence_time_s"] == shown["convergence"]
    assert cli["peak_motor_torque_Nm"] == shown["torque"]
    # "save figure" gives a PNG
    with page.expect_download() as dl:
        page.locator(".fj-save-png button").first.click()
    png = Path(tmp_path / "fig.png")
    dl.value.save_as(png)
    assert png.read_bytes().startswith(b"\x89PNG") and _not_blank(png.read_bytes()) > 0.05
