"""Performance of the live app: server CPU with one browser at 1x, and page open -> robot moving.

Starts `python -m app serve` in a subprocess (the real command), opens the page in headless
Chromium (SwiftShader) and reports:
- start-up: process launch -> URL printed [s];
- server CPU [% of one core] idle (no browser) and with one browser connected at speed 1x,
  read from /proc/<pid>/stat (the browser's own CPU is not included);
- page open -> robot moving, measured with an in-process AppServer over a few fresh pages: page
  open -> client connected -> first frame with the robot moved pushed (simulation time > 0) ->
  the page has rendered two more animation frames (requestAnimationFrame). Canvas screenshots
  are not used for this: on SwiftShader one takes 1-6 s by itself.

Run: PYTHONPATH=. python benchmarks/bench_server.py [--seconds 20]
Targets (issue 4): CPU <= 35 % of a core; page open -> robot moving < 3 s.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from chromium import launch_chromium  # noqa: E402
from machine import print_machine  # noqa: E402
from serving import cpu_percent, start_serve  # noqa: E402


def latency(trials: int) -> tuple[list[tuple[float, float, float]], tuple[float, float]]:
    """(connected, first motion pushed, motion rendered) after page open [s], per fresh page;
    and the scene and plot push rates achieved [Hz] (over 3 s of the last page)."""
    from playwright.sync_api import sync_playwright

    from app.sim.scenario import Scenario
    from app.ui.server import AppServer

    out = []
    rates = (0.0, 0.0)
    with sync_playwright() as pw:
        for _ in range(trials):
            # A fresh browser per page: reusing one after a page ran made the next load seconds slower.
            browser = launch_chromium(pw)
            lab = AppServer(Scenario(), port=0, lessons=[]).start()
            (session,) = lab.mode.sessions()  # open mode: the one simulation
            context = browser.new_context(viewport={"width": 1280, "height": 720})
            page = context.new_page()
            t0 = time.monotonic()
            page.goto(lab.urls()[0], timeout=30_000)
            while not lab.clients():
                time.sleep(0.005)
            connected = time.monotonic() - t0
            while not (session.frames > 0 and session.runner.snapshot.t > 0):
                time.sleep(0.005)
            pushed = time.monotonic() - t0
            page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
            rendered = time.monotonic() - t0
            out.append((connected, pushed, rendered))
            frames, plots, w0 = session.frames, session.plots.updates, time.monotonic()
            time.sleep(3.0)
            elapsed = time.monotonic() - w0
            rates = ((session.frames - frames) / elapsed, (session.plots.updates - plots) / elapsed)
            context.close()
            browser.close()
            lab.stop()
    return out, rates


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="CPU measuring window [s]")
    parser.add_argument("--trials", type=int, default=3, help="fresh pages for the latency figure")
    args = parser.parse_args()
    print_machine()
    from playwright.sync_api import sync_playwright

    t_launch = time.monotonic()
    proc, port = start_serve()
    assert proc.stdout is not None
    try:
        for line in proc.stdout:
            if "open http" in line:
                break
        startup = time.monotonic() - t_launch
        url = f"http://127.0.0.1:{port}"
        idle = cpu_percent(proc.pid, 5.0)
        with sync_playwright() as pw:
            browser = launch_chromium(pw)
            context = browser.new_context(viewport={"width": 1280, "height": 720})
            page = context.new_page()
            page.goto(url, timeout=30_000)
            page.get_by_text("real time").first.wait_for(timeout=30_000)
            time.sleep(3.0)  # settle
            connected = cpu_percent(proc.pid, args.seconds)
            status = page.get_by_text("real time").first.inner_text(timeout=10_000)
            context.close()
            browser.close()
    finally:
        proc.terminate()
        proc.wait(10)
    print(f"start-up (launch -> URL printed):        {startup:.2f} s")
    print(f"server CPU, no browser (sim waits):      {idle:.1f} % of one core")
    print(f"server CPU, one browser at 1x:           {connected:.1f} % of one core (over {args.seconds:g} s)")
    print(f"status line at the end:                  {status.strip()}")
    trials, (scene_hz, plot_hz) = latency(args.trials)
    for name, k in (("client connected", 0), ("first motion frame pushed", 1), ("motion rendered (2 rAF)", 2)):
        values = [t[k] for t in trials]
        print(f"page open -> {name + ':':27s} median {np.median(values):.2f} s, max {max(values):.2f} s")
    print(f"push rates with one page: scene {scene_hz:.1f} Hz, plots {plot_hz:.1f} Hz")
    print(f"machine: {os.cpu_count()} cores; browser on SwiftShader (software WebGL) on the same cores")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
