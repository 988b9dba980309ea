"""Lab mode at scale: how many students run at real time on this machine.

Starts `python -m app serve --lab` (the real command) in a subprocess, then connects N students:
- raw websocket clients (tests/viser_wire.py: viser's own protocol, no rendering) for scale, in
  this process; each reads and decodes everything a page would be sent, so the server does the full
  work of N students while the clients cost the machine little;
- then a few real pages (headless Chromium, SwiftShader) among the raw clients, for truth.

Per N it reports the server's CPU [% of one core] and RSS, and for every student: the rate of the
simulated clock shown in their panel (the "sim time" readout: simulated s per wall s), how often
their robot was redrawn (scene frames/s received) and how often their plots got new data.

A student "runs at real time" when their clock runs at >= 0.95x real time and their robot is
redrawn >= 15 times per second (lab mode pushes 20 Hz; Rates in app/ui/session.py).

Run: PYTHONPATH=. python benchmarks/bench_lab.py [--counts 1 10 20 25 30] [--seconds 10] [--browsers 2]
     (--processes N: the lab served by N processes behind the one URL (app.ui.hall): every student
      first asks the URL for the page, as a browser does, and connects where the door sends it;
      CPU is then the sum over the N server processes, and "per process" shows each one's share;
      --presenter: the same for presenter mode, where everyone watches one simulation;
      --teacher: a teacher seat has the class view open (a raw client that typed the passcode), its
      refresh rate reported; --teacher-page: the teacher is a real page (headless Chromium) on its Class tab)
Everything binds 127.0.0.1; the load is bounded by --counts and --seconds.
"""

from __future__ import annotations

import argparse
import contextlib
import http.client
import os
import sys
import time
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
from machine import print_machine  # benchmarks/ is the script's own folder

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from chromium import launch_chromium  # noqa: E402
from serving import cpu_percent, cpu_seconds, descendants, rss_mb, start_serve, workers_cpu_seconds  # noqa: E402
from viser_wire import WireClient, WireSwarm  # noqa: E402

#: Animation frames the page draws per second, over 3 s.
RAF_FPS = """() => new Promise(resolve => { let n = 0; const t0 = performance.now();
  const f = () => { n++; if (performance.now() - t0 < 3000) requestAnimationFrame(f);
    else resolve(1000 * n / (performance.now() - t0)); }; requestAnimationFrame(f); })"""
#: The real-time criterion: clock rate and robot redraws per second every student must get.
MIN_CLOCK, MIN_SCENE_HZ = 0.95, 15.0


def wait_for_panels(clients: list[WireClient], timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    for c in clients:
        while True:
            try:
                c.watch("sim time [s]")
                break
            except KeyError:
                if time.monotonic() > deadline:
                    raise RuntimeError("a student's panel never arrived") from None
                time.sleep(0.05)


def door(url: str) -> str:
    """Where the lab's URL sends a browser that opens it (itself, or another process's port)."""
    parts = urlsplit(url)
    conn = http.client.HTTPConnection(parts.hostname or "127.0.0.1", parts.port or 80, timeout=30)
    conn.request("GET", "/")
    response = conn.getresponse()
    response.read()
    conn.close()
    where = response.getheader("Location")
    return where.rstrip("/") if response.status == 307 and where else url


def lab_processes(pid: int) -> list[int]:
    """The server process and the lab processes it started (app.ui.hall.siblings: spawned interpreters)."""
    found = [pid]
    for child in descendants(pid):
        with contextlib.suppress(OSError):
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                found.append(child)
    return found


class Window:
    """Measure the server and the clients over one stretch of wall time."""

    def __init__(self, pid: int, clients: list[WireClient]) -> None:
        self.pid, self.clients = pid, clients
        self.pids = lab_processes(pid)
        self.t0, self.own0 = time.monotonic(), time.process_time()
        self.cpu0 = [cpu_seconds(p) for p in self.pids]
        self.workers0 = workers_cpu_seconds(pid) - sum(self.cpu0[1:])
        self.frames0 = [c.robot_frames for c in clients]
        self.plots0 = [c.plot_updates for c in clients]

    def close(self) -> dict[str, float]:
        wall = time.monotonic() - self.t0
        each = [100.0 * (cpu_seconds(p) - c0) / wall for p, c0 in zip(self.pids, self.cpu0, strict=True)]
        cpu = sum(each)
        own = 100.0 * (time.process_time() - self.own0) / wall
        servers = sum(cpu_seconds(p) for p in self.pids[1:])
        workers = max(0.0, 100.0 * (workers_cpu_seconds(self.pid) - servers - self.workers0) / wall)
        clocks = [c.rate("sim time [s]", self.t0) for c in self.clients]
        scene = [(c.robot_frames - f) / wall for c, f in zip(self.clients, self.frames0, strict=True)]
        plots = [(c.plot_updates - p) / wall / 5.0 for c, p in zip(self.clients, self.plots0, strict=True)]
        return {
            "cpu": cpu,
            "clients_cpu": own,
            "workers_cpu": workers,
            "rss": rss_mb(self.pid),
            "clock_min": min(clocks),
            "clock_med": float(np.median(clocks)),
            "scene_min": min(scene),
            "scene_med": float(np.median(scene)),
            "plots_min": min(plots),
            "each": each,  # type: ignore[dict-item]
        }


def ok(r: dict[str, float]) -> bool:
    return r["clock_min"] >= MIN_CLOCK and r["scene_min"] >= MIN_SCENE_HZ


def row(n: str, r: dict[str, float]) -> str:
    return (
        f"{n:>9s} {r['cpu']:7.0f} {r['workers_cpu']:8.0f} {r['clients_cpu']:8.0f} {r['rss']:6.0f}"
        f"   {r['clock_min']:5.3f} / {r['clock_med']:5.3f}"
        f"   {r['scene_min']:5.1f} / {r['scene_med']:5.1f}   {r['plots_min']:5.1f}   {'yes' if ok(r) else 'no'}"
    )


def browsers(
    url: str, n: int, seconds: float, pid: int, raw: list[WireClient], screenshots: Path | None = None
) -> list[str]:
    """n real pages among the raw clients: their clocks as read from the page (and their views saved
    as PNGs in `screenshots`, three per page, 1 s apart)."""
    from playwright.sync_api import sync_playwright

    lines = []
    with sync_playwright() as pw:
        browser = launch_chromium(pw)
        contexts = [browser.new_context(viewport={"width": 1024, "height": 700}) for _ in range(n)]
        pages = [ctx.new_page() for ctx in contexts]
        try:
            for page in pages:
                page.goto(url, timeout=60_000)
            inputs = []
            for page in pages:
                label = page.locator("label", has_text="sim time [s]").first
                label.wait_for(timeout=60_000)
                inputs.append(page.locator(f'[id="{label.get_attribute("for")}"]'))
            # Settle: on SwiftShader a fresh page first works through a backlog of messages (its
            # readout then runs ahead of real time while it catches up).
            time.sleep(15.0)
            window = Window(pid, raw)
            samples: list[list[tuple[float, float]]] = [[] for _ in pages]
            end = time.monotonic() + max(seconds, 20.0)
            while time.monotonic() < end:
                for trace, i in zip(samples, inputs, strict=True):
                    trace.append((time.monotonic(), float(i.input_value(timeout=30_000))))
                time.sleep(0.5)
            r = window.close()
            fps = [page.evaluate(RAF_FPS) for page in pages]
            if screenshots is not None:
                screenshots.mkdir(parents=True, exist_ok=True)
                for shot in range(3):
                    for k, page in enumerate(pages):
                        page.screenshot(path=str(screenshots / f"page{k + 1}-{shot}.png"))
                    time.sleep(1.0)
            lines.append(row(f"{len(raw)}+{n}", r))
            for k, (trace, f) in enumerate(zip(samples, fps, strict=True)):
                w, t = np.array(trace).T
                slope = np.polyfit(w - w[0], t, 1)[0]  # the readout steps at 2 Hz: fit, do not difference
                lines.append(f"    page {k + 1}: sim-time readout {slope:.3f}x real time, page draws {f:.1f} frames/s")
        finally:
            for ctx in contexts:
                ctx.close()
            browser.close()
    return lines


PASSCODE = "bench-only"


class Teacher:
    """The teacher's seat with the class view open: a raw client, or a real page (`page=True`)."""

    def __init__(self, url: str, swarm: WireSwarm, page: bool) -> None:
        self.url, self.swarm, self.page_mode = url, swarm, page
        self.client: WireClient | None = None
        self._pw: object = None
        self._browser: object = None
        self.page: object = None

    def open(self) -> None:
        """Connect and unlock the class view."""
        if not self.page_mode:
            (c,) = self.swarm.connect(self.url, 1)
            wait_for_panels([c])
            deadline = time.monotonic() + 30.0
            while not c.has("Unlock") and time.monotonic() < deadline:
                time.sleep(0.05)
            self.swarm.set_value(c, c.find("passcode"), PASSCODE)
            self.swarm.set_value(c, c.find("Unlock"), True)
            deadline = time.monotonic() + 30.0
            while not c.has("Download class table"):
                if time.monotonic() > deadline:
                    raise RuntimeError("the class view never opened")
                time.sleep(0.05)
            self.client = c
            return
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        self._browser = launch_chromium(self._pw)
        page = self._browser.new_context(viewport={"width": 1280, "height": 800}).new_page()  # type: ignore[attr-defined]
        page.goto(self.url, timeout=60_000)
        page.get_by_text("Teacher: open the class view").click(timeout=60_000)
        page.get_by_label("passcode", exact=True).fill(PASSCODE, timeout=60_000)
        page.get_by_role("button", name="Unlock").click(timeout=60_000)
        page.get_by_role("tab", name="Class").click(timeout=60_000)
        self.page = page

    def close(self) -> None:
        """Close the page, if any."""
        if self._browser is not None:
            self._browser.close()  # type: ignore[attr-defined]
            self._pw.stop()  # type: ignore[attr-defined]


def table_rate(client: WireClient, seconds: float) -> float:
    """How often the class table's markdown changed over `seconds` [Hz] (a raw teacher)."""
    uuids = [u for u, text in client.markdown.items() if text.startswith("| # | name")]
    if not uuids:
        return 0.0
    seen, changes, end = client.markdown[uuids[0]], 0, time.monotonic() + seconds
    while time.monotonic() < end:
        now = client.markdown[uuids[0]]
        if now != seen:
            seen, changes = now, changes + 1
        time.sleep(0.02)
    return changes / seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 5, 10, 15, 20, 25, 30], help="students")
    parser.add_argument("--seconds", type=float, default=10.0, help="measuring window per count [s]")
    parser.add_argument("--browsers", type=int, default=2, help="real pages in the last run (0: none)")
    parser.add_argument("--with-browsers-at", type=int, default=20, help="students in the run with real pages")
    parser.add_argument(
        "--presenter", action="store_true", help="presenter mode instead (one shared simulation, a panel each)"
    )
    parser.add_argument("--controller", metavar="FILE.py", help="every simulation runs this controller file")
    parser.add_argument("--teacher", action="store_true", help="lab: a teacher seat with the class view open (raw)")
    parser.add_argument("--teacher-page", action="store_true", help="lab: the teacher is a real page on its Class tab")
    parser.add_argument("--processes", default="1", help="lab: serve from N processes behind the one URL (or auto)")
    args = parser.parse_args()
    print_machine()
    mode = ["--presenter"] if args.presenter else ["--lab", "--max-sims", "200", "--processes", args.processes]
    mode += ["--passcode", PASSCODE]
    proc, port = start_serve(*mode, *(["--controller", args.controller] if args.controller else []))
    assert proc.stdout is not None
    url = f"http://127.0.0.1:{port}"
    swarm = WireSwarm()
    results = []
    teacher: Teacher | None = None
    try:
        for line in proc.stdout:
            if "open http" in line:
                break
        idle = cpu_percent(proc.pid, 3.0)
        name = "presenter" if args.presenter else "lab"
        print(f"{name} mode, {os.cpu_count()} cores; server idle (no student): {idle:.1f} % of one core")
        print(
            "students  CPU[%] workers[%] clients  RSS[MB]  clock min/median  scene Hz min/median  plots Hz min"
            "  real time?"
        )
        teacher = Teacher(url, swarm, args.teacher_page) if (args.teacher or args.teacher_page) else None
        if teacher is not None:
            assert not args.presenter, "--teacher is lab mode's"
            teacher.open()
            print("the teacher's class view is open (" + ("a real page" if args.teacher_page else "raw client") + ")")
        students: list[WireClient] = []
        for n in sorted(args.counts):
            t_build = time.monotonic()
            new = [swarm.connect(door(url), 1)[0] for _ in range(n - len(students))]
            students += new
            wait_for_panels(new)
            built = time.monotonic() - t_build
            time.sleep(4.0)  # settle
            window = Window(proc.pid, list(students))
            if teacher is not None and teacher.client is not None:
                refresh = table_rate(teacher.client, args.seconds)
            else:
                time.sleep(args.seconds)
                refresh = None
            r = window.close()
            results.append((n, r))
            extra = f"   ({len(new)} joined in {built:.1f} s)" if new else ""
            extra += f"   class view {refresh:.2f} Hz" if refresh is not None else ""
            if len(r["each"]) > 1:  # type: ignore[arg-type]
                extra += "   per process " + "/".join(f"{c:.0f}" for c in r["each"])  # type: ignore[attr-defined]
            print(row(str(n), r) + extra + f"   load {os.getloadavg()[0]:.2f}", flush=True)
        best = max((n for n, r in results if ok(r)), default=0)
        print(f"=> {best} students at real time (clock >= {MIN_CLOCK}x, robot redrawn >= {MIN_SCENE_HZ:g} Hz)")
        if args.browsers:
            keep = max(0, args.with_browsers_at - args.browsers)
            swarm.disconnect(students[keep:])
            students = students[:keep]
            time.sleep(3.0)
            print(f"with {args.browsers} real pages (headless Chromium on the same 2 cores) among {keep} raw clients:")
            for line in browsers(url, args.browsers, args.seconds, proc.pid, list(students)):
                print(line, flush=True)
    finally:
        if teacher is not None:
            teacher.close()
        swarm.close()
        proc.terminate()
        proc.wait(10)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
