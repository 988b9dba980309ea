"""Live app with a student's controller file: does the Python path keep real time with a browser?

Runs the live app in this process on the 15-line Theorem 3 file
(lessons/exercises/solutions/07_parameter_estimation.py), opens it in one headless Chromium page
(SwiftShader, on the same cores) and, for each phase, measures over `--seconds`:
- the simulation's pace: simulated seconds per wall second (from the run's clock);
- this process's CPU [% of one core] (server, simulation, render loop and playwright's client side;
  the browser is another process);
- the scene frames pushed per second.
Phases: the compiled built-in adaptive alone (the baseline); the file alone at 1x; the file
with a built-in twin (compare with = adaptive) at 1x; the built-in run with the file as its twin
at 1x; the file alone at 4x (the headroom).

Run: flock /tmp/mmlab-heavy.lock env PYTHONPATH=. python benchmarks/bench_live_student.py [--seconds 15]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from chromium import launch_chromium  # noqa: E402
from machine import print_machine  # noqa: E402

THEOREM_3 = ROOT / "lessons" / "exercises" / "solutions" / "07_parameter_estimation.py"


def measure(session: object, seconds: float) -> tuple[float, float, float]:
    """(simulated s per wall s, CPU % of one core, scene frames per s) over `seconds`."""
    runner = session.runner  # type: ignore[attr-defined]
    t0, w0, c0, f0 = runner.snapshot.t, time.monotonic(), time.process_time(), session.frames  # type: ignore[attr-defined]
    time.sleep(seconds)
    t1, w1, c1, f1 = runner.snapshot.t, time.monotonic(), time.process_time(), session.frames  # type: ignore[attr-defined]
    return (t1 - t0) / (w1 - w0), 100.0 * (c1 - c0) / (w1 - w0), (f1 - f0) / (w1 - w0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0, help="measuring window per phase [s]")
    args = parser.parse_args()
    print_machine()
    from playwright.sync_api import sync_playwright

    from app.sim import controller_files as student
    from app.sim.scenario import Scenario
    from app.ui.panel.panels import COMPARE_OFF, set_value
    from app.ui.server import AppServer

    student.trust(THEOREM_3)
    app = AppServer(Scenario(controller=str(THEOREM_3)), port=0, lessons=[]).start()
    (session,) = app.mode.sessions()
    (seat,) = session.seats
    p = seat.panels  # type: ignore[attr-defined]
    label = session.commands.choices.label(str(THEOREM_3))
    phases: list[tuple[str, list[tuple[object, object]]]] = [
        ("built-in adaptive alone, 1x (baseline)", [(p.controller, "adaptive")]),
        ("file alone, 1x", [(p.controller, label)]),
        ("file + built-in twin (adaptive), 1x", [(p.compare, "adaptive")]),
        ("built-in adaptive + the file as twin, 1x", [(p.controller, "adaptive"), (p.compare, label)]),
        ("file alone, 4x", [(p.compare, COMPARE_OFF), (p.controller, label), (p.speed, 4.0)]),
    ]
    try:
        with sync_playwright() as pw:
            browser = launch_chromium(pw)
            context = browser.new_context(viewport={"width": 1280, "height": 720})
            page = context.new_page()
            page.goto(app.urls()[0], timeout=30_000)
            page.get_by_text("real time").first.wait_for(timeout=30_000)
            for name, changes in phases:
                for handle, value in changes:  # what the panel's widgets would send
                    set_value(handle, value)
                time.sleep(3.0)  # settle (a compare restarts at t = 0)
                pace, cpu, fps = measure(session, args.seconds)
                stop = session.runner.snapshot.stop
                print(f"{name:42s} pace {pace:5.3f}x  CPU {cpu:5.1f} % of a core  scene {fps:4.1f} Hz", end="")
                print("" if stop is None else f"  STOPPED: {stop.message}")
            print(f"status line at the end: {str(p.status.content).splitlines()[0]}")
            context.close()
            browser.close()
    finally:
        app.stop()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
