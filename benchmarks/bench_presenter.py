"""A lecture hall in presenter mode: how many viewers follow the teacher's run on this machine.

Starts `python -m app serve --presenter` (the real command) in a subprocess, then connects N viewers:
- raw websocket viewers (tests/viser_wire.py, `decode=False`): they only count the frames they
  receive, so they cost the machine little and the server does the full work of N laptops;
- two probes that decode everything a page is sent: how often the robot is redrawn, the shared
  run's clock as their panel shows it, and how late frames arrive (receive time - the server's
  timestampSec: both CLOCK_MONOTONIC on one machine);
- the teacher: a decoding client that typed the passcode and holds the drag handle; it drags the
  end-effector back and forth for the whole window, and the probes time how long a drag takes
  to show on their screen (drag start sent -> the spring drawn).

Per N it prints the server's CPU [% of one core, all its processes], the viewers' frames/s (10th
percentile / median), the probes' robot redraws/s and clock, frame lateness and drag latency
(median / 90th percentile) and the load average. --browsers K adds K real pages (headless
Chromium) to the last count while the teacher keeps dragging and reads their sim-time readout and
drawn frames/s (--screenshots DIR: each page's view, to look at).

Run: PYTHONPATH=. python benchmarks/bench_presenter.py [--counts 1 30 60 120 200] [--seconds 10]
Everything binds 127.0.0.1; the load is bounded by --counts and --seconds.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from machine import print_machine  # benchmarks/ is the script's own folder

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from bench_lab import PASSCODE, browsers, wait_for_panels  # noqa: E402
from serving import cpu_seconds, rss_mb, start_serve, workers_cpu_seconds  # noqa: E402
from viser_wire import WireClient, WireSwarm  # noqa: E402

#: The lecture-hall targets of issue #24 on this machine: viewers' frames/s (10th percentile).
TARGETS = {120: 15.0, 200: 10.0}


class Probe(WireClient):
    """A decoding viewer that also records how late each frame arrives and when the F arrow moved."""

    def __init__(self, url: str) -> None:
        super().__init__(url, decode=True)
        self.lateness: list[float] = []  #: receive time - the frame's timestampSec [s]
        self.spring_shown: list[float] = []  #: time.monotonic() of frames that showed the drag's spring

    def took(self, window: dict[str, Any], now: float) -> None:
        """The usual, and how late the frame came and whether it showed the drag's spring."""
        self.lateness.append(now - float(window["timestampSec"]))
        for message in window["messages"]:
            spring = message.get("name") == "/spring" and message.get("type") == "SetSceneNodeVisibilityMessage"
            if spring and message.get("visible"):
                self.spring_shown.append(now)
        super().took(window, now)


class Teacher:
    """The unlocked teacher: drags the end-effector back and forth while `dragging` is set."""

    def __init__(self, swarm: WireSwarm, url: str) -> None:
        self.swarm = swarm
        self.client = Probe(url)
        swarm.add(self.client)
        c = self.client
        wait_for_panels([c])
        deadline = time.monotonic() + 30.0
        while not c.has("Unlock"):
            if time.monotonic() > deadline:
                raise RuntimeError("no Unlock button")
            time.sleep(0.05)
        swarm.set_value(c, c.find("passcode"), PASSCODE)
        swarm.set_value(c, c.find("Unlock"), True)
        deadline = time.monotonic() + 30.0
        while not any(n.startswith("/drag") or "handle" in n for n in c.nodes):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the teacher never got a drag handle: {sorted(c.nodes)[:20]}")
            time.sleep(0.05)
        self.handle = next(n for n in c.nodes if n.startswith("/drag") or "handle" in n)
        self.sent: list[float] = []  #: time.monotonic() of each drag move sent
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._jitter = random.Random(24)

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._drag, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)

    def _drag(self) -> None:
        """A pull about once a second, 0.5 s on and 0.5-0.6 s off, each a start, a few moves and an end."""
        c, s = self.client, self.swarm
        x0 = (0.0, 0.0, 0.3)
        while not self._stop.is_set():
            s.drag(c, self.handle, "start", x0)
            self.sent.append(time.monotonic())
            for k in range(5):
                s.drag(c, self.handle, "move", (0.05 * (k + 1), 0.0, 0.3))
                time.sleep(0.1)
            s.drag(c, self.handle, "end")
            self._stop.wait(0.5 + self._jitter.uniform(0.0, 0.1))  # no phase lock with the 30 Hz rounds


def drag_latency(sent: list[float], moves: list[float]) -> list[float]:
    """For each drag start, how long until the next frame that showed the spring [s]."""
    moves_a = np.array(sorted(moves))
    out = []
    for t in sent:
        k = int(np.searchsorted(moves_a, t))
        if k < len(moves_a) and moves_a[k] - t < 2.0:
            out.append(float(moves_a[k] - t))
    return out


def measure(pid: int, viewers: list[WireClient], probes: list[Probe], teacher: Teacher, seconds: float) -> str:
    """One window of `seconds`: the row for this count."""
    t0, cpu0, w0 = time.monotonic(), cpu_seconds(pid), workers_cpu_seconds(pid)
    frames0 = [c.frames for c in viewers]
    robot0 = [p.robot_frames for p in probes]
    late0 = [len(p.lateness) for p in probes]
    for p in [*probes, teacher.client]:
        p.spring_shown.clear()
    teacher.sent.clear()
    teacher.start()
    time.sleep(seconds)
    teacher.stop()
    wall = time.monotonic() - t0
    cpu = 100.0 * (cpu_seconds(pid) - cpu0 + workers_cpu_seconds(pid) - w0) / wall
    fps = np.array([(c.frames - f) / wall for c, f in zip(viewers, frames0, strict=True)])
    robot = [(p.robot_frames - r) / wall for p, r in zip(probes, robot0, strict=True)]
    clock = [p.rate("sim time [s]", t0) for p in probes]
    late = np.concatenate([p.lateness[k:] for p, k in zip(probes, late0, strict=True)])
    drag = np.array([x for p in probes for x in drag_latency(teacher.sent, p.spring_shown)])
    d_med = f"{1e3 * np.median(drag):4.0f}" if drag.size else " n/a"
    d_p90 = f"{1e3 * np.percentile(drag, 90):4.0f}" if drag.size else " n/a"
    own = np.array(drag_latency(teacher.sent, teacher.client.spring_shown), dtype=float)  # on the teacher's own page
    t_med = f"{1e3 * np.median(own):4.0f}" if own.size else " n/a"
    return (
        f"{len(viewers):>7d} {cpu:7.0f} {rss_mb(pid):7.0f}   {np.percentile(fps, 10):5.1f} / {np.median(fps):5.1f}"
        f"   {min(robot):5.1f}   {min(clock):5.3f}"
        f"   {1e3 * np.median(late):5.0f} / {1e3 * np.percentile(late, 90):5.0f}"
        f"   {d_med} / {d_p90}   {t_med:>7s}   {os.getloadavg()[0]:5.2f}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 30, 60, 120, 200], help="raw viewers")
    parser.add_argument("--seconds", type=float, default=10.0, help="measuring window per count [s]")
    parser.add_argument("--browsers", type=int, default=0, help="real pages added to the last count")
    parser.add_argument("--screenshots", type=Path, help="save each real page's view mid-drag here (PNG)")
    parser.add_argument("--serve", nargs=argparse.REMAINDER, default=[], help="more `mm-lab serve` options")
    args = parser.parse_args()
    print_machine()
    proc, port = start_serve("--presenter", "--passcode", PASSCODE, *args.serve)
    assert proc.stdout is not None
    url = f"http://127.0.0.1:{port}"
    swarm = WireSwarm()
    try:
        for line in proc.stdout:
            if "open http" in line:
                break
        threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()  # type: ignore[union-attr]
        probes = [Probe(url) for _ in range(2)]
        for probe in probes:
            swarm.add(probe)
        wait_for_panels(list(probes))
        for p in probes:
            p.watch("sim time [s]")
        teacher = Teacher(swarm, url)
        print(f"presenter mode, {os.cpu_count()} cores; 2 decoding probes and a dragging teacher among the viewers")
        print(
            "viewers  CPU[%] RSS[MB]  frames/s p10 / med  robot Hz  clock   late ms med / p90"
            "   drag ms med / p90   teacher ms   load"
        )
        viewers: list[WireClient] = []
        for n in sorted(args.counts):
            joined = n - len(viewers)
            t_join = time.monotonic()
            while len(viewers) < n:
                viewers += swarm.connect(url, min(20, n - len(viewers)), decode=False)
            (last,) = swarm.connect(url, 1)  # panels are built in arrival order: the last one's tells
            wait_for_panels([last], timeout=600.0)
            swarm.disconnect([last])
            join = time.monotonic() - t_join
            time.sleep(4.0)  # settle: the newcomers' backlog
            line = measure(proc.pid, viewers, probes, teacher, args.seconds)
            print(line + (f"   ({joined} joined in {join:.1f} s)" if joined > 0 else ""), flush=True)
        if args.browsers:
            print(f"with {args.browsers} real pages (headless Chromium, the same cores) among {len(viewers)} viewers,")
            print("the teacher dragging throughout:")
            teacher.start()
            try:
                for line in browsers(url, args.browsers, args.seconds, proc.pid, list(probes), args.screenshots):
                    print(line, flush=True)
            finally:
                teacher.stop()
    finally:
        swarm.close()
        proc.terminate()
        proc.wait(10)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
