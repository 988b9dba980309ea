"""Classroom features without a browser: presenter lock, lab mode, exports, and a server that survives a class.

Browsers are played by raw websocket clients (`viser_wire.WireClient`), which speak viser's own
protocol: they see exactly what a page would be sent and can send what no page would (values out
of range, non-numbers, clicks on disabled widgets). Every server binds 127.0.0.1 on a free port;
every load is bounded in count and time.
"""

from __future__ import annotations

import functools
import gc
import itertools
import os
import shutil
import threading
import time
import weakref
from pathlib import Path
from typing import Any

import numpy as np
import polling
import pytest
from live_app import lab_mode, presenter, shared
from viser_wire import WireClient, WireSwarm

from app.cli import main
from app.model.robot import load_robot
from app.sim.recorder import COLUMNS, read_csv
from app.sim.scenario import Scenario
from app.ui.panel.lock import COOLDOWN, TRIES_PER_CLIENT, TRIES_PER_MINUTE, PasscodeLock, default_mode, is_loopback
from app.ui.server import AppServer, Rates
from app.ui.view.plots import CHARTS

#: Lighter push rates for tests (the features are the same; CI has 2 cores).
#: uPlot charts every panel gets: the live charts and the (hidden) comparison chart.
CHARTS_SENT = len(CHARTS) + 1
TEST_RATES = Rates(scene=15.0, camera=5.0, plots=4.0, paths=1.0, status=4.0)


wait_for = functools.partial(polling.wait_for, timeout=15.0)


def rss_mb() -> float:
    """Resident memory of this process [MB]."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


def sim_threads() -> int:
    return sum(1 for t in threading.enumerate() if t.name == "mm-lab-sim" and t.is_alive())


def serving(**kwargs: Any) -> AppServer:
    kwargs.setdefault("rates", TEST_RATES)
    return AppServer(Scenario(), port=0, lessons=kwargs.pop("lessons", []), **kwargs).start()


def connected(lab: AppServer, swarm: WireSwarm, n: int = 1, label: str = "F_x [N]") -> list[WireClient]:
    """n clients whose panel (the widget `label`) has arrived."""
    clients = swarm.connect(lab.urls()[0], n)
    for c in clients:
        wait_for(functools.partial(c.has, label), what=f"the panel ({label}) on a client")
    return clients


def _moving(client: WireClient, sim_time: str, frames: int, t_shown: float) -> bool:
    """The client got 20 frames more and its sim-time readout moved 2 s on."""
    return client.frames - frames >= 20 and client.values[sim_time] > t_shown + 2.0


# -- modes and the passcode ----------------------------------------------------------------------
def test_mode_defaults_by_host() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.20") and not is_loopback("lab-pc")
    assert default_mode("127.0.0.1") == "open" and default_mode("0.0.0.0") == "presenter"
    lab = AppServer(host="0.0.0.0")  # not started: nothing binds beyond 127.0.0.1 in the tests
    assert lab.mode.name == "presenter" and lab.passcode is not None and len(lab.passcode) == 6
    assert AppServer(host="0.0.0.0", mode="open").passcode is None
    assert lab_mode(AppServer(mode="lab")).max_sims >= 1


def test_passcode_is_rate_limited() -> None:
    lock = PasscodeLock("s3cret")
    assert not lock.attempt(1, "nope", now=0.0).granted
    assert lock.attempt(1, " s3cret ", now=1.0).granted  # surrounding spaces forgiven
    for k in range(TRIES_PER_CLIENT):
        assert not lock.attempt(2, f"guess{k}", now=2.0).granted
    blocked = lock.attempt(2, "s3cret", now=3.0)  # right, but during the cool-down
    assert not blocked.granted and "wait" in blocked.message
    assert lock.attempt(2, "s3cret", now=3.0 + COOLDOWN).granted
    now = 100.0
    for cid in range(10, 10 + TRIES_PER_MINUTE):  # many browsers, one guess each
        assert not lock.attempt(cid, "guess", now=now).granted
    assert not lock.attempt(99, "s3cret", now=now + 1).granted  # the whole server waits a little
    assert lock.attempt(99, "s3cret", now=now + 61).granted
    assert not lock.attempt(5, None, now=200.0).granted and not lock.attempt(5, "x" * 10_000, now=200.0).granted


# -- presenter mode --------------------------------------------------------------------------------
def test_presenter_viewers_are_locked_and_the_teacher_unlocks(swarm: WireSwarm) -> None:
    lab = serving(mode="presenter", passcode="4321")
    try:
        viewer, teacher = connected(lab, swarm, 2)
        fx_v, fx_t = viewer.find("F_x [N]"), teacher.find("F_x [N]")
        wait_for(lambda: viewer.disabled(fx_v) and teacher.disabled(fx_t), what="both panels locked")
        assert not viewer.disabled(viewer.find("follow robot"))  # the camera stays theirs
        assert not viewer.disabled(viewer.find("Download CSV"))
        assert "Watching the teacher" in viewer.shown_text()
        # a locked browser's change (a hand-made message: the widget is disabled) is refused ...
        swarm.set_value(viewer, fx_v, 120.0)
        swarm.set_value(viewer, viewer.find("Reset"), True)
        wait_for(lambda: "locked" in viewer.shown_text() and viewer.values[fx_v] == 50.0, what="refusal")
        assert shared(lab).commands.scenario.force_x == 50.0 and shared(lab).runner.snapshot.generation == 0
        # ... a wrong passcode too, and what was typed never appears in the page
        swarm.set_value(teacher, teacher.find("passcode"), "hunter2")
        swarm.set_value(teacher, teacher.find("Unlock"), True)
        wait_for(lambda: "wrong passcode" in teacher.shown_text(), what="wrong passcode notice")
        assert teacher.disabled(fx_t)
        swarm.set_value(teacher, teacher.find("passcode"), "4321")
        swarm.set_value(teacher, teacher.find("Unlock"), True)
        wait_for(lambda: not teacher.disabled(fx_t), what="the teacher's panel to unlock")
        assert viewer.disabled(fx_v)
        assert teacher.values[teacher.find("passcode")] == ""  # the field is cleared
        for c in (viewer, teacher):
            assert "hunter2" not in c.markdown_text() and "4321" not in c.markdown_text()
        # the teacher drives; every viewer's panel follows
        swarm.set_value(teacher, fx_t, 30.0)
        wait_for(
            lambda: shared(lab).runner.query(lambda s: s.scenario.force_x) == 30.0, what="F_x = 30 in the simulation"
        )
        wait_for(lambda: viewer.values[fx_v] == 30.0, what="the viewer's F_x slider to follow")
        # only the teacher gets a drag handle; viewers still get the scene and the plots
        wait_for(lambda: "/drag_handle" in teacher.nodes, what="the teacher's grab ball")
        wait_for(lambda: teacher.types["SetSceneNodeDragBindingsMessage"] >= 1, what="the ball's drag binding")
        assert "/drag_handle" not in viewer.nodes and viewer.types["SetSceneNodeDragBindingsMessage"] == 0
        assert viewer.types["GuiUplotMessage"] == CHARTS_SENT and viewer.types["GlbMessage"] > 0
        swarm.set_value(teacher, teacher.find("Lock again"), True)
        wait_for(lambda: teacher.disabled(fx_t), what="locked again")
    finally:
        lab.stop()


def test_thirty_clients_keep_receiving_updates(swarm: WireSwarm) -> None:
    """A class of 30 in presenter mode: every browser has its panel and keeps getting fresh frames."""
    lab = serving(mode="presenter", passcode="4321")
    try:
        clients = swarm.connect(lab.urls()[0], 30)
        wait_for(lambda: len(presenter(lab).seats) == 30, timeout=30.0, what="30 seats")
        for c in clients:
            wait_for(functools.partial(c.has, "sim time [s]"), timeout=30.0, what="every panel")
        sim_time = [c.find("sim time [s]") for c in clients]
        before = [(c.frames, c.values[u]) for c, u in zip(clients, sim_time, strict=True)]
        runner = shared(lab).runner
        t0 = runner.snapshot.t
        # progress in simulated time, polled generously: no rate threshold a loaded machine could miss
        wait_for(lambda: runner.snapshot.t > t0 + 3.0, timeout=60.0, what="3 s more of the shared simulation")
        for (frames, t_shown), c, u in zip(before, clients, sim_time, strict=True):
            moving = functools.partial(_moving, c, u, frames, t_shown)
            wait_for(moving, timeout=60.0, what="every client to keep receiving frames and a running sim-time readout")
            assert c.closed is None
        assert lab.render_loop.errors == 0
    finally:
        lab.stop()


# -- bad input over the websocket ----------------------------------------------------------------
def test_out_of_range_values_are_clamped_or_refused(swarm: WireSwarm) -> None:
    lab = serving(mode="open", wait_for_client=False)
    try:
        (c,) = connected(lab, swarm)
        fx, speed, kf = c.find("F_x [N]"), c.find("speed ×"), c.find("K_f = 0.005")
        swarm.set_value(c, fx, 1e9)  # clamped to the slider's range, and shown clamped
        wait_for(lambda: shared(lab).commands.scenario.force_x == 150.0 and c.values[fx] == 150.0, what="F_x clamped")
        swarm.set_value(c, fx, float("nan"))  # refused, the last good value restored
        swarm.set_value(c, fx, float("-inf"))
        swarm.set_value(c, speed, 1e6)
        wait_for(lambda: shared(lab).runner.speed == 4.0, what="speed clamped to 4")
        swarm.set_value(c, kf, 50.0)  # log10 K_f far above the top of the slider
        wait_for(lambda: np.allclose(shared(lab).runner.query(lambda s: s.law.Kf), 0.1), what="K_f clamped to 0.1")
        swarm.set_value(c, c.find("controller"), "bogus")
        swarm.set_value(c, c.find("force"), "<script>alert(1)</script>")
        swarm.set_value(c, c.find("payload [kg]"), -5.0)
        wait_for(
            lambda: shared(lab).commands.scenario.payload == 0.0 and c.values[c.find("payload [kg]")] == 0.0,
            what="payload",
        )
        # not even a number, a property that does not exist, a message that is not viser's:
        # viser's own handler rejects them; the server carries on
        swarm.set_value(c, fx, "abc")
        swarm.run(c.send({"type": "GuiUpdateMessage", "uuid": fx, "updates": {"no_such_prop": 1}}))
        swarm.run(c.send({"type": "GuiUpdateMessage", "uuid": "not-a-widget", "updates": {"value": 1}}))
        swarm.set_value(c, fx, -20.0)  # and a normal change still works afterwards
        wait_for(lambda: shared(lab).commands.scenario.force_x == -20.0, what="a valid change after the bad ones")
        sc = shared(lab).commands.scenario
        assert sc.controller == "adaptive" and sc.force == "constant"
        assert c.values[c.find("controller")] == "adaptive"
        t = shared(lab).runner.snapshot.t
        wait_for(lambda: shared(lab).runner.snapshot.t > t + 0.5, what="the simulation still running")
        assert shared(lab).runner.snapshot.stop is None and lab.render_loop.errors == 0
        assert "<script>" not in c.markdown_text()
    finally:
        lab.stop()


# -- exports ---------------------------------------------------------------------------------------
def test_downloaded_csv_parses_and_replays(swarm: WireSwarm, tmp_path: Path) -> None:
    lab = serving(mode="open")
    try:
        (c,) = connected(lab, swarm)
        swarm.set_value(c, c.find("F_x [N]"), 30.0)
        wait_for(lambda: shared(lab).runner.snapshot.t > 1.5, what="1.5 s of simulation")
        swarm.set_value(c, c.find("Download CSV"), True)
        csv = wait_for(lambda: next((d for d in c.downloads.values() if d.complete), None), what="the CSV download")
        assert csv.filename.startswith("mm-lab_adaptive_constant_t") and csv.filename.endswith(".csv")
        path = tmp_path / csv.filename
        path.write_bytes(csv.content)
        rec = read_csv(path)
        assert rec.data.shape[1] == len(COLUMNS) and rec.data.shape[0] > 100
        assert np.allclose(np.diff(rec.column("t")), 0.01)
        assert rec.scenario["force_x"] == 30.0 and rec.scenario["controller"] == "adaptive"
        assert rec.scenario["duration"] == pytest.approx(rec.column("t")[-1], abs=0.011)
        assert rec.status == "ok" and "live run" in rec.message
        # `mm-lab run --from` takes the file (shortened here) and reproduces its settings
        again = tmp_path / "again.csv"
        assert main(["run", "--from", str(path), "--duration", "0.5", "--out", str(again), "--quiet"]) == 0
        assert read_csv(again).scenario == {**rec.scenario, "duration": 0.5}
        swarm.set_value(c, c.find("Download figure"), True)
        png = wait_for(
            lambda: next((d for d in c.downloads.values() if d.complete and d.filename.endswith(".png")), None),
            timeout=30.0,
            what="the figure download",
        )
        assert png.content[:8] == b"\x89PNG\r\n\x1a\n" and len(png.content) > 20_000
    finally:
        lab.stop()


# -- lab mode --------------------------------------------------------------------------------------
def test_lab_mode_gives_each_browser_its_own_simulation(swarm: WireSwarm) -> None:
    lab = serving(mode="lab")
    try:
        a, b = connected(lab, swarm, 2)
        sessions = lab_mode(lab).by_client
        wait_for(lambda: len(sessions) == 2, what="two sessions")
        mine, theirs = (sessions[cid] for cid in sorted(sessions))
        assert mine.runner is not theirs.runner and mine.scene is not theirs.scene
        assert "Your own simulation" in a.shown_text()
        assert a.types["GlbMessage"] > 0 and a.types["GuiUplotMessage"] == CHARTS_SENT  # its own robot and plots
        # which client is which session: change F_x from a, see it in exactly one simulation
        swarm.set_value(a, a.find("F_x [N]"), -40.0)
        wait_for(
            lambda: sorted(s.commands.scenario.force_x for s in sessions.values()) == [-40.0, 50.0], what="a's F_x"
        )
        session_a = next(s for s in sessions.values() if s.commands.scenario.force_x == -40.0)
        session_b = next(s for s in sessions.values() if s is not session_a)
        # a's simulation diverges (gains far too stiff for the step): only a stops
        session_a.commands.load(Scenario(dt=0.02, log_dt=0.02, K=(1000.0,), lam=(20.0,)))
        wait_for(lambda: session_a.runner.snapshot.stop is not None, what="a's run to stop")
        wait_for(lambda: "Stopped" in a.shown_text(), what="a's status line to say so")
        t_b = session_b.runner.snapshot.t
        t_a = session_a.runner.snapshot.t
        wait_for(lambda: session_b.runner.snapshot.t > t_b + 0.8, what="b's simulation to go on")  # simulated time
        assert session_b.runner.snapshot.stop is None
        assert session_a.runner.snapshot.t == t_a
        assert "Stopped" not in b.markdown_text()
    finally:
        lab.stop()


def test_lab_mode_caps_simulations_and_frees_them(swarm: WireSwarm) -> None:
    threads0 = sim_threads()
    lab = serving(mode="lab", max_sims=2)
    try:
        a, b = connected(lab, swarm, 2)
        (c,) = swarm.connect(lab.urls()[0], 1)
        wait_for(lambda: "The lab is full" in c.shown_text(), what="the lab-full message")
        assert "at most **2**" in c.shown_text() and "number 1" in c.shown_text()
        # lab mode steps every simulation from one pacer thread: count the simulations it ticks
        mode = lab_mode(lab)
        assert len(mode.by_client) == 2 and len(mode.pacer) == 2 and sim_threads() == threads0
        refs = [weakref.ref(s) for s in mode.by_client.values()]
        swarm.disconnect([a])
        wait_for(lambda: c.has("F_x [N]"), what="the waiting browser to get its simulation")
        wait_for(lambda: len(mode.by_client) == 2, what="two simulations again")
        swarm.disconnect([b, c])
        wait_for(lambda: not mode.by_client and len(mode.pacer) == 0, what="every session freed")
        gc.collect()
        assert all(r() is None for r in refs), "a closed session is still referenced"
    finally:
        lab.stop()
    assert sim_threads() == threads0


# -- the command line ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv",
    [
        ["--port", "70000"],
        ["--port", "-1"],
        ["--port", "http"],
        ["--controller", "bogus"],
        ["--force", "gravity"],
        ["--max-sims", "0"],
        ["--max-sims", "5"],  # without --lab
        ["--lab", "--max-sims", "many"],
        ["--passcode", "ab"],
        ["--passcode", "has space"],
        ["--open", "--passcode", "1234"],
        ["--open", "--lab"],
        ["--urdf", "/nonexistent/robot.urdf"],
        ["--kf", "-1"],
    ],
)
def test_bad_serve_arguments_exit_2_with_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["serve", *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error" in err, err


def test_serve_with_an_unreadable_urdf_says_why(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "robot.urdf"
    bad.write_text("<robot name='x'><link name='a'/>")  # not even XML
    with pytest.raises(SystemExit) as info:
        main(["serve", "--urdf", str(bad)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "cannot read URDF" in err and len(err.strip().splitlines()) == 1
    bad.write_text("<robot name='x'><link name='a'/></robot>")  # XML, not the paper's robot
    with pytest.raises(SystemExit):
        main(["serve", "--urdf", str(bad)])
    assert "missing joints" in capsys.readouterr().err


def test_serve_uses_the_given_urdf(tmp_path: Path) -> None:
    from robot_description import URDF_PATH

    copy = tmp_path / "my_robot.urdf"
    shutil.copy(URDF_PATH, copy)
    robot = load_robot(copy)
    lab = AppServer(Scenario(), port=0, lessons=[], robot=robot, wait_for_client=False).start()
    try:
        assert shared(lab).runner.sim.robot is robot and Path(robot.urdf_path) == copy
        wait_for(lambda: shared(lab).runner.snapshot.t > 0.2, what="the simulation on that robot")
    finally:
        lab.stop()


# -- a server that survives a class ----------------------------------------------------------------
#: Soak length [s] (MM_LAB_SOAK_SECONDS overrides; CI keeps the default).
SOAK_SECONDS = float(os.environ.get("MM_LAB_SOAK_SECONDS", "70"))
#: Allowed RSS growth from the end of the warm-up (15 s) to the end of the soak [MB]. Measured
#: here: +15-20 MB over 55 s and +31 MB over 225 s, flattening (glibc's per-thread arenas filling,
#: not Python objects: their count is checked separately); one leaked lab session per client would
#: add ~3 MB each, hundreds of MB over a soak.
SOAK_RSS_BOUND = 40.0
#: Allowed growth of the number of Python objects over the same stretch: a leaked lab session is
#: ~3000 objects, so a per-client leak over the soak's ~240 clients would add ~700 000; the bound
#: leaves room for a few sessions caught mid-teardown on a loaded machine (+6000 seen once).
SOAK_OBJECT_BOUND = 10000


@pytest.mark.slow
def test_soak_clients_come_and_go(swarm: WireSwarm, capfd: pytest.CaptureFixture[str]) -> None:
    """Lab mode for SOAK_SECONDS: one student stays, others connect and leave (gracefully or not)."""
    threads0 = sim_threads()
    lab = serving(mode="lab", max_sims=6)
    errors: list[BaseException] = []
    hook = threading.excepthook
    threading.excepthook = lambda args: errors.append(args.exc_value or RuntimeError(args.exc_type))

    def quiet_objects() -> int:
        """Python objects once only the staying student is left."""
        mode = lab_mode(lab)
        wait_for(lambda: len(mode.by_client) == 1 and not mode.building, timeout=20.0, what="only the stayer left")
        gc.collect()
        return len(gc.get_objects())

    try:
        (stayer,) = connected(lab, swarm, 1)
        session = wait_for(lambda: next(iter(lab_mode(lab).by_client.values()), None), what="the first session")
        start, t_start = time.monotonic(), session.runner.snapshot.t
        samples: list[tuple[float, float]] = []
        progress: list[tuple[float, int]] = [(t_start, stayer.frames)]  #: the stayer's (sim time, frames) per round
        objects: list[int] = []
        opened = 0
        rng = np.random.default_rng(1)
        while time.monotonic() - start < SOAK_SECONDS:
            group = swarm.connect(lab.urls()[0], int(rng.integers(2, 6)), decode=False)
            opened += len(group)
            time.sleep(float(rng.uniform(0.3, 1.5)))  # some leave before their session is even built
            for c in group:
                if rng.random() < 0.4:  # a tab killed: the TCP connection just drops
                    swarm.run(_abort(c))
            swarm.disconnect(group)
            time.sleep(0.2)
            if not objects and time.monotonic() - start >= 15.0:
                objects.append(quiet_objects())
            samples.append((time.monotonic() - start, rss_mb()))
            progress.append((session.runner.snapshot.t, stayer.frames))
            if os.environ.get("MM_LAB_SOAK_TRACE"):
                with capfd.disabled():
                    print(f"  t={samples[-1][0]:.0f} s rss={samples[-1][1]:.1f} MB")
        elapsed, t_sim = time.monotonic() - start, session.runner.snapshot.t - t_start
        objects.append(quiet_objects())
        warm = [mb for t, mb in samples if t >= 15.0]
        growth = warm[-1] - warm[0]
        summary = (
            f"soak: {elapsed:.0f} s, {opened} clients opened and closed, RSS {warm[0]:.0f} -> {warm[-1]:.0f} MB "
            f"(max {max(warm):.0f}), Python objects {objects[0]} -> {objects[-1]}, "
            f"staying student at {t_sim / elapsed:.3f}x real time"
        )
        assert growth < SOAK_RSS_BOUND, f"RSS grew {growth:.0f} MB over the soak: {samples}"
        assert objects[-1] - objects[0] < SOAK_OBJECT_BOUND, summary
        # every round (0.5 to 2 s of wall time) moved the stayer's simulation on and sent it frames;
        # how close to real time it ran is in the summary (a figure, not a threshold)
        stalls = [(a, b) for a, b in itertools.pairwise(progress) if not (b[0] > a[0] and b[1] > a[1])]
        assert not stalls, f"the staying student's simulation or frames stalled: {stalls}"
        assert session.runner.snapshot.stop is None and stayer.closed is None
        assert lab.render_loop.errors == 0 and not errors, errors
    finally:
        threading.excepthook = hook
        lab.stop()
    assert sim_threads() == threads0
    out = capfd.readouterr()
    assert "Traceback" not in out.err and "Traceback" not in out.out, out.err[-2000:]
    with capfd.disabled():
        print(summary)


async def _abort(client: WireClient) -> None:
    """Drop the connection without a closing handshake."""
    transport = getattr(client._ws, "transport", None)
    if transport is not None:
        transport.abort()


def test_presenter_seats_come_and_go(swarm: WireSwarm) -> None:
    """Presenter mode: browsers arriving and leaving leave no seat, handle or camera state behind."""
    lab = serving(mode="presenter", passcode="4321")
    try:
        (teacher,) = connected(lab, swarm, 1)
        swarm.set_value(teacher, teacher.find("passcode"), "4321")
        swarm.set_value(teacher, teacher.find("Unlock"), True)
        wait_for(lambda: len(shared(lab).scene.extra_handles) == 1, what="the teacher's handle")
        for _ in range(6):
            group = swarm.connect(lab.urls()[0], 4, decode=False)
            time.sleep(0.4)
            swarm.disconnect(group)
        wait_for(lambda: len(presenter(lab).seats) == 1 and len(shared(lab).seats) == 1, what="only the teacher's seat")
        wait_for(  # a departed viewer is forgotten by the camera a moment after its seat goes
            lambda: len(shared(lab).scene.extra_handles) == 1 and len(shared(lab).scene._framing) <= 1,
            what="only the teacher's handle and camera",
        )
        swarm.disconnect([teacher])
        wait_for(lambda: not presenter(lab).seats and not shared(lab).scene.extra_handles, what="no seat left")
        wait_for(lambda: shared(lab).runner.waiting, what="the simulation to wait for a browser again")
        assert lab.render_loop.errors == 0
    finally:
        lab.stop()
