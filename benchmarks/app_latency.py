"""Update latency of ``flexjoint app``: re-simulation + redraw after one change.

Usage::

    python benchmarks/app_latency.py [--repeats N] [--no-browser] [--json out.json]

Two measurements (target: <= 300 ms per change on this machine, issue 16):

``server``
    In-process, per plan and controller: :meth:`SingleJointApp.set` (validation, library
    objects, ``fj.simulate`` with ``solver="auto"``, ``tracking_metrics``, Bokeh data
    sources, verdict HTML) for a change of T_s (fixed-time) or q1 (finite-time), median and
    max of N warm repeats.
``browser``
    End to end in headless chromium (Playwright, Debian's ``/usr/bin/chromium``) against a
    ``flexjoint app`` server in a subprocess: one ArrowRight on the T_s slider, until the
    verdict shows the new T_s and two animation frames have been painted (the Bokeh
    canvases redrawn). Includes the websocket round trip and the browser's rendering.

Timings depend on the machine's load (2 cores shared here): the load average is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import time
import urllib.request
import warnings

warnings.simplefilter("ignore")  # the paper's xi = 0.55 triggers a DoubtfulSettingWarning


#: true once the verdict (somewhere in Bokeh's nested shadow roots) reports T_s == arg
_VERDICT_HAS_TS = """ts => {
  const find = root => {
    const hit = root.querySelector('.fj-verdict-box');
    if (hit) return hit;
    for (const el of root.querySelectorAll('*')) {
      if (el.shadowRoot) { const h = find(el.shadowRoot); if (h) return h; }
    }
    return null;
  };
  const el = find(document);
  return el !== null && JSON.parse(el.dataset.settings).Ts === ts;
}"""


def _stats(xs):
    return {"median_ms": 1e3 * statistics.median(xs), "max_ms": 1e3 * max(xs), "n": len(xs)}


def bench_server(repeats: int) -> dict:
    import flexjoint.app

    out = {}
    for plan in ("hotp", "quintic", "cubic", "flatness", "shaped"):
        for ctrl in ("fixed_time", "finite_time"):
            root = flexjoint.app.create({"plan": plan, "controller": ctrl}, sync_url=False)
            app = root._flexjoint_app
            key, values = ("Ts", (1.0, 1.5)) if ctrl == "fixed_time" else ("q1", (70.0, 60.0))
            times, sims = [], []
            for i in range(repeats + 1):
                t0 = time.perf_counter()
                app.set(**{key: values[i % 2]})
                dt = time.perf_counter() - t0
                if i:  # the first call may load compiled kernels
                    times.append(dt)
                    sims.append(app.last_good.timings_s["simulate"])
            out[f"{plan}/{ctrl}"] = {**_stats(times), "simulate_median_ms":
                                     1e3 * statistics.median(sims),
                                     "integrator": app.last_good.result.metadata["integrator"]}
    # the Arm tab (planar2, as flexjoint arm track): one change of the goal
    from flexjoint.app.arm_ui import ArmApp

    for ctrl in ("fixed-time", "finite-time", "pd-gravity"):
        arm = ArmApp({"controller": ctrl})
        times = []
        for i in range(repeats + 1):
            t0 = time.perf_counter()
            arm.widgets["goal1_deg"].value = (50.0, 60.0)[i % 2]
            if i:
                times.append(time.perf_counter() - t0)
        out[f"arm/{ctrl}"] = {**_stats(times), "simulate_median_ms": float("nan"),
                              "integrator": arm.out.numbers["solver"]}
    return out


def bench_browser(repeats: int) -> dict:
    from playwright.sync_api import sync_playwright

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "flexjoint", "app", "--port", str(port),
                             "--no-browser"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + 90
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    pass
                urllib.request.urlopen(url, timeout=60).close()
                break
            except OSError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError("the app server did not start") from None
                time.sleep(0.3)
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", args=[
                "--no-sandbox", "--disable-gpu", "--disable-background-networking"])
            page = b.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(url)
            page.wait_for_selector(".fj-residual", timeout=60000)
            page.wait_for_timeout(1000)
            handle = page.locator(".fj-Ts .noUi-handle").first
            times = []
            for i in range(repeats):
                target = round(1.0 + 0.05 * (i + 1), 10)
                handle.focus()
                t0 = time.perf_counter()
                page.keyboard.press("ArrowRight")
                page.wait_for_function(_VERDICT_HAS_TS, arg=target, timeout=30000,
                                       polling="raf")
                page.evaluate("() => new Promise(r => requestAnimationFrame(() => "
                              "requestAnimationFrame(r)))")
                times.append(time.perf_counter() - t0)
            b.close()
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    return {"ts_slider_step": _stats(times)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--no-browser", action="store_true", help="server-side timings only")
    ap.add_argument("--json", default=None, help="write the results to this JSON file")
    args = ap.parse_args(argv)
    res = {"_load_average": os.getloadavg(), "server": bench_server(args.repeats)}
    print(f"load average {res['_load_average']}")
    print(f"{'server: plan/controller':32s} {'median':>9s} {'max':>9s} {'simulate':>9s}  backend")
    for k, v in res["server"].items():
        print(f"{k:32s} {v['median_ms']:7.1f}ms {v['max_ms']:7.1f}ms "
              f"{v['simulate_median_ms']:7.1f}ms  {v['integrator']}")
    if not args.no_browser and os.path.exists("/usr/bin/chromium"):
        res["browser"] = bench_browser(args.repeats)
        v = res["browser"]["ts_slider_step"]
        print(f"{'browser: T_s slider step (hotp)':32s} {v['median_ms']:7.1f}ms "
              f"{v['max_ms']:7.1f}ms  (key press -> verdict updated -> canvases painted)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
