"""Regenerate docs/img/app-*.png: screenshots of `flexjoint app` in headless chromium.

    python docs/img/app_screenshots.py   (needs the app and browser extras, /usr/bin/chromium)
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from playwright.sync_api import sync_playwright

HERE = Path(__file__).resolve().parent
VIEWS = {
    "app-default.png": "",
    "app-mismatch-disturbance.png": "?controller=finite_time&dK_pct=20.0&dJ_l_pct=-10.0"
                                    "&disturbance=step&d_amp=2.0&d_time=3.5",
    "app-shaped-on-reference.png": "?plan=shaped&shaper=zvd&initial=on_reference&duration=7.0",
}


def main() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "flexjoint", "app", "--port", str(port),
                             "--no-browser"], stdout=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}/"
    try:
        for _ in range(300):
            try:
                urllib.request.urlopen(url, timeout=60).close()
                break
            except OSError:
                time.sleep(0.3)
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", args=[
                "--no-sandbox", "--disable-gpu", "--disable-background-networking"])
            page = b.new_page(viewport={"width": 1400, "height": 960})
            for name, query in VIEWS.items():
                page.goto(url + query)
                page.wait_for_selector(".fj-residual", timeout=60000)
                page.wait_for_timeout(1500)
                page.screenshot(path=str(HERE / name))
                print("wrote", HERE / name)
            # the arm tab (built when opened)
            page.goto(url)
            page.wait_for_selector(".fj-residual", timeout=60000)
            page.get_by_text("Arm (planar2)").first.click()
            page.wait_for_selector(".fj-arm-residual", timeout=120000)
            page.wait_for_timeout(1500)
            page.screenshot(path=str(HERE / "app-arm.png"))
            print("wrote", HERE / "app-arm.png")
            # bad input: the library's message at the field, the last valid plot kept
            page.goto(url)
            page.wait_for_selector(".fj-residual", timeout=60000)
            box = page.locator(".fj-K input").first
            box.fill("-5")
            box.press("Enter")
            page.locator(".fj-error-K .fj-msg").first.wait_for(state="visible")
            page.locator(".fj-K input").first.scroll_into_view_if_needed()
            page.wait_for_timeout(800)
            page.screenshot(path=str(HERE / "app-invalid-input.png"))
            print("wrote", HERE / "app-invalid-input.png")
            b.close()
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    return 0


if __name__ == "__main__":
    sys.exit(main())
