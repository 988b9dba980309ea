"""The live simulation's real-time factor while the Sweep tab's sweep runs, per engine.

The live app (open mode, Theorem 2, in this process) is watched by one websocket client (in a child
process, so it does not share this interpreter) that receives every scene frame and plot. For each
phase the script prints the simulated seconds per wall second over the phase, the worst 1-s window,
and the scene frames pushed per second:

- idle: no sweep;
- process: the tab's sweep on one worker process (`LocalEngine(1)`, what the app uses);
- thread: the same sweep in a thread of the server's interpreter (`SerialEngine`).

Run: flock /tmp/mmlab-heavy.lock env PYTHONPATH=. python benchmarks/bench_live_sweep.py
     [--points 5 --duration 10 --viewers 1 --repeat 1]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import multiprocessing
import sys
import time
from collections.abc import Callable
from pathlib import Path

from machine import print_machine  # benchmarks/ is the script's own folder

from app.sim.scenario import Scenario
from app.sim.sweep import Engine
from app.sim.sweep_engines import LocalEngine, SerialEngine
from app.ui.run.sweep_desk import SweepDesk, axis_setting, make_axis
from app.ui.server import AppServer

ROOT = Path(__file__).resolve().parents[1]


def _watch(url: str, seconds: float) -> None:
    """A browser stand-in: read every frame for `seconds` (child process)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from viser_wire import WireClient

    async def run() -> None:
        client = WireClient(url, decode=False)
        await client.connect()
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(client.read_forever(), seconds)

    asyncio.run(run())


def _measure(app: AppServer, until: Callable[[], bool], min_seconds: float) -> tuple[float, float, float, float]:
    """(wall s, sim s per wall s, worst 1-s window, scene frames/s) until `until()` and at least min_seconds."""
    session = app.mode.sessions()[0]
    samples = []
    t0 = time.monotonic()
    f0 = session.frames
    while True:
        samples.append((time.monotonic(), session.runner.snapshot.t))
        if until() and samples[-1][0] - t0 >= min_seconds:
            break
        time.sleep(0.05)
    wall = samples[-1][0] - samples[0][0]
    rate = (samples[-1][1] - samples[0][1]) / wall
    worst = min(
        (b[1] - a[1]) / (b[0] - a[0]) for i, a in enumerate(samples) for b in samples[i:] if 1.0 <= b[0] - a[0] < 1.1
    )
    return wall, rate, worst, (session.frames - f0) / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=5, help="points per axis (K x K_f)")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    parser.add_argument("--viewers", type=int, default=1, help="websocket viewers (each in its own process)")
    parser.add_argument("--repeat", type=int, default=1, help="sweeps per engine")
    args = parser.parse_args()
    print_machine()
    app = AppServer(Scenario(controller="estimated"), port=0, lessons=[], wait_for_client=False).start()
    ctx = multiprocessing.get_context("spawn")
    viewers = [ctx.Process(target=_watch, args=(app.urls()[0], 900.0), daemon=True) for _ in range(args.viewers)]
    for viewer in viewers:
        viewer.start()
    try:
        session = app.mode.sessions()[0]
        deadline = time.monotonic() + 60
        while len(app.clients()) < args.viewers and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(3.0)  # the page's first messages are out
        engines: dict[str, Callable[[], Engine]] = {"process": lambda: LocalEngine(1), "thread": SerialEngine}
        x = make_axis(axis_setting("K"), 20.0, 500.0, args.points, True)
        y = make_axis(axis_setting("K_f"), 1e-4, 1e-2, args.points, True)
        runs = args.points**2
        print(f"{runs} runs of {args.duration:g} s; live: Theorem 2 at real time, {args.viewers} websocket viewer(s)")
        print(f"{'phase':10s} {'wall s':>7s} {'sim s / wall s':>15s} {'worst 1 s':>10s} {'frames/s':>9s}")
        wall, rate, worst, fps = _measure(app, lambda: True, 10.0)
        print(f"{'idle':10s} {wall:7.1f} {rate:15.3f} {worst:10.3f} {fps:9.1f}")
        for name, engine in [item for item in engines.items() for _ in range(args.repeat)]:
            desk = SweepDesk(engine)
            desk.start(session.commands.scenario, x, y, "f_settle", args.duration)
            wall, rate, worst, fps = _measure(app, lambda d=desk: not d.running, 0.0)  # type: ignore[misc]
            print(f"{name:10s} {wall:7.1f} {rate:15.3f} {worst:10.3f} {fps:9.1f}   ({desk.message})")
    finally:
        for viewer in viewers:
            viewer.terminate()
        app.stop()


if __name__ == "__main__":
    main()
