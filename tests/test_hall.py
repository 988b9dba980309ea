"""A lab on several processes behind one URL (app.ui.hall): the door, the desks, and a class across processes.

The unit tests hold the door's choice and what it lets into a Location header, and the desks' rules
(only room operations, only with the run's key, a silent process is an error and not a hang). The
lab test runs a real 2-process lab: pages at the one URL are shared out, a teacher on process 0 sees
and leads the students of process 1, spotlights one of them and downloads every row and run.
"""

from __future__ import annotations

import csv
import functools
import http.client
import io
import socket
import threading
import time
import zipfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import polling
import pytest
from live_app import far_rows, lab_mode
from test_class_view import PASSCODE, RATES, table_rows, unlock
from viser_wire import WireClient, WireSwarm

from app.sim import controller_files
from app.sim.scenario import Scenario
from app.ui.hall.door import PENDING_SECONDS, Door
from app.ui.hall.peers import PeerDesk, PeerError, PeerLink, new_key
from app.ui.hall.room import RemoteRoom, RemoteSpot
from app.ui.hall.siblings import START_SECONDS
from app.ui.panel.link_panel import LINK_LABEL
from app.ui.server import AppServer
from app.ui.view.plots import WINDOW

wait_for = functools.partial(polling.wait_for, timeout=30.0, poll=0.05)
SOLUTIONS = Path(__file__).resolve().parents[1] / "lessons" / "exercises" / "solutions"


def test_the_door_sends_a_page_to_the_fewest_seats_counting_those_on_their_way() -> None:
    seats = [3.0, 0.0, 1.0]
    door = Door([8080, 8081, 8082], lambda: seats)
    t = 100.0
    assert [door.choose(t) for _ in range(4)] == [1, 1, 2, 1]  # 0+1+1 on their way to 1 before 2's one seat
    assert door.choose(t + PENDING_SECONDS + 1) == 1  # arrived (or not): only the counts now
    seats[:] = [0.0, float("inf"), float("inf")]  # the others stopped answering
    door.set_ports([8080, 8081, 8082])
    assert door.location("lab.school.edu:8080", "/?lesson=3&name=Ada") is None  # process 0: served here
    seats[:] = [9.0, 0.0, 9.0]
    assert (
        door.location("lab.school.edu:8080", "/?lesson=3&name=Ada") == "http://lab.school.edu:8081/?lesson=3&name=Ada"
    )
    assert door.location("[::1]:8080", "/") == "http://[::1]:8081/"


def test_the_door_lets_only_what_it_checked_into_a_location() -> None:
    door = Door([8080, 8081], lambda: [5.0, 0.0])
    assert door.location("evil.com\r\nSet-Cookie: x=1", "/") is None
    assert door.location("a b:8080", "/") is None and door.location("", "/") is None
    assert door.location("h:8080", "/assets/index.js") is None  # only the page itself moves
    assert door.location("h:8080", "/index.html?x=<script>") == "http://h:8081/index.html"  # the query is dropped
    assert door.location("h:8080", '/?a="b"') == "http://h:8081/"
    one = Door([8080], lambda: [5.0])
    assert one.location("h:8080", "/") is None  # a lab on one process serves everyone


def test_the_door_never_moves_a_websocket() -> None:
    door = Door([8080, 8081], lambda: [5.0, 0.0])
    served: list[str] = []
    inner = lambda connection, request: served.append(request.path)  # noqa: E731
    handler = door.wrap(inner)
    request = SimpleNamespace(path="/", headers={"Host": "h:8080", "Upgrade": "websocket"})
    assert handler(SimpleNamespace(), request) is None and served == ["/"]
    response = SimpleNamespace(headers={})
    connection = SimpleNamespace(respond=lambda status, text: response)
    page = SimpleNamespace(path="/", headers={"Host": "h:8080"})
    assert handler(connection, page) is response and response.headers["Location"] == "http://h:8081/"


class _Room:
    def __init__(self) -> None:
        self.slow = threading.Event()
        self.delay = 1.0

    def seats(self) -> int:
        if self.slow.is_set():
            time.sleep(self.delay)
        return 7

    def lead(self, kind: str, arg: str, numbers: list[int]) -> int:
        raise ValueError(f"not a class action: {kind!r}")


def test_a_desk_answers_room_operations_only_and_only_with_the_key() -> None:
    key, room = new_key(), _Room()
    desk = PeerDesk(room, key).start()
    try:
        link = PeerLink(desk.address, key)
        assert link.call("seats") == 7
        with pytest.raises(ValueError, match="not a room operation"):
            link.call("__init__")
        assert desk.answer(("__class__",)) == (False, "not a room operation")
        assert desk.answer(("seats",)) == (True, 7)
        with pytest.raises(PeerError, match="not a class action"):
            link.call("lead", "rm -rf", "", [1])  # the room's own check, its error carried back
        with pytest.raises(PeerError):
            PeerLink(desk.address, new_key()).call("seats", timeout=1.0)  # another key: not even connected
        room.slow.set()
        with pytest.raises(PeerError, match="no answer"):
            link.call("seats", timeout=0.2)  # a busy process is an error, never a hang
        room.slow.clear()
        assert link.call("seats", timeout=3.0) == 7  # and the next call connects again
        link.close()
    finally:
        desk.close()


def test_nothing_between_the_processes_can_hang_a_caller() -> None:
    key, room = new_key(), _Room()
    desk = PeerDesk(room, key).start()
    silent = socket.create_server(("127.0.0.1", 0))  # accepts, then never says a word
    try:
        idle = socket.create_connection(desk.address)  # a connection that never proves the key...
        link = PeerLink(desk.address, key)
        assert link.call("seats", timeout=2.0) == 7  # ...holds only itself: the desk serves the others
        t0 = time.monotonic()
        with pytest.raises(PeerError):
            PeerLink(silent.getsockname()[:2], key).call("seats", timeout=0.5)  # the handshake is bounded too
        assert time.monotonic() - t0 < 3.0
        room.slow.set()
        room.delay = 8.0
        outcome: list[object] = []

        def call() -> None:
            try:
                outcome.append(link.call("seats", timeout=10.0))
            except PeerError as exc:
                outcome.append(exc)

        waiting = threading.Thread(target=call)
        waiting.start()
        time.sleep(0.3)
        t0 = time.monotonic()
        link.close()  # wakes the call in progress, at once
        waiting.join(5.0)
        assert not waiting.is_alive() and time.monotonic() - t0 < 2.0
        assert len(outcome) == 1 and isinstance(outcome[0], PeerError)
        with pytest.raises(PeerError, match="closed"):
            link.call("seats")
        idle.close()
    finally:
        desk.close()
        silent.close()
    with pytest.raises(OSError):
        socket.create_connection(desk.address, timeout=1.0)  # a closed desk takes no one


def _page_location(port: int) -> str | None:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", "/?name=Ada")
    response = conn.getresponse()
    response.read()
    conn.close()
    return response.getheader("Location")


@pytest.fixture(scope="module")
def hall() -> Any:
    # a file the command line named: every process must be able to run it (its workers are the
    # processes' own children, so a lab process is not a daemon)
    controller_files.trust(SOLUTIONS / "05_force_estimation.py")
    app = AppServer(Scenario(), port=0, mode="lab", passcode=PASSCODE, rates=RATES, lessons=[], processes=2).start()
    try:
        yield app
    finally:
        app.stop()


def _join(swarm: WireSwarm, port: int, n: int) -> list[WireClient]:
    clients = swarm.connect(f"http://127.0.0.1:{port}", n)
    for c in clients:
        wait_for(functools.partial(c.has, "Unlock"), what="a seat's panel")
    return clients


def test_a_class_on_two_processes_is_one_class(hall: AppServer, swarm: WireSwarm) -> None:
    assert hall.hall is not None
    port0, port1 = hall.hall.ports
    assert port1 != port0
    # the one URL shares pages out: with no seat anywhere, one stays, the next goes on to process 1
    moved = [_page_location(port0) for _ in range(4)]
    assert moved.count(f"http://127.0.0.1:{port1}/?name=Ada") == 2 and moved.count(None) == 2
    (teacher,) = _join(swarm, port0, 1)
    near = _join(swarm, port0, 1)
    far = _join(swarm, port1, 2)
    mode = lab_mode(hall)
    (room,) = hall.hall.rooms()
    wait_for(lambda: len(far_rows(room)) == 2, what="process 1's two seats")
    local = sorted(r.number for r in mode.roll.connected())
    remote = sorted(r.number for r in far_rows(room))
    assert set(local).isdisjoint(remote) and all(n % 2 == 1 for n in local) and all(n % 2 == 0 for n in remote)
    unlock(swarm, teacher)
    wait_for(lambda: len(table_rows(teacher)) == 4, what="the teacher's table: every seat of both processes")
    # pause every student, wherever they run; the teacher's own seat runs on
    swarm.set_value(teacher, teacher.find("Pause"), True)
    wait_for(lambda: all(r.state == "paused" for r in far_rows(room)), what="process 1's seats paused")
    own = mode.by_client[min(mode.by_client)]
    wait_for(lambda: any(s.runner.paused for s in mode.by_client.values() if s is not own), what="the near student")
    assert not own.runner.paused
    swarm.set_value(teacher, teacher.find("Resume"), True)
    wait_for(lambda: all(r.state == "running" for r in far_rows(room)), what="running again")
    swarm.set_value(teacher, teacher.find("message"), "Look at the board")
    swarm.set_value(teacher, teacher.find("Send message"), True)
    wait_for(lambda: all(any(n.get("body") == "Look at the board" for n in c.notifications) for c in far + near))
    # the spotlight on a student of process 1: the teacher's scene and charts draw that run
    (view,) = mode.teachers.values()
    spot_box = teacher.find("spotlight")
    options = lambda: teacher.props.get(spot_box, {}).get("options", ())  # noqa: E731
    label = wait_for(lambda: next((o for o in options() if o.startswith(f"{remote[0]}.")), None), what="its choice")
    swarm.set_value(teacher, spot_box, label)
    wait_for(lambda: own.spotlight is not None, what="the spotlight on process 1's seat")
    spot = own.spotlight
    assert spot is not None and not spot.closed
    t0 = spot.runner.current().t
    wait_for(lambda: spot.runner.current().t > t0 + 0.3, what="the spotlit run's frames arriving")
    frames = own.frames
    wait_for(lambda: own.frames > frames + 5, what="the teacher's scene redrawn from them")
    assert isinstance(spot, RemoteSpot)
    wait_for(lambda: spot.tails >= 3, what="rows sent as tails after the first window")
    rows, _ = spot.view(spot.current()).windows(WINDOW)
    steps = np.diff(rows[:, 0])  # the window put together from tails: every row once, in order
    assert rows.shape[0] > 10 and np.allclose(steps, Scenario().log_dt, atol=1e-9), steps
    told = [c for c in far if any("showing your run" in n.get("body", "") for n in c.notifications)]
    assert len(told) == 1  # the student shown is told, on their own process
    swarm.set_value(teacher, spot_box, "(your own run)")
    wait_for(lambda: own.spotlight is None and spot.closed, what="the spotlight back on the teacher's run")
    # the class table and every run, from both processes
    swarm.set_value(teacher, teacher.find("Download class table"), True)
    got = wait_for(lambda: next((d for d in teacher.downloads.values() if d.complete), None), what="the class table")
    rows = list(csv.DictReader(io.StringIO(got.content.decode())))
    assert sorted(int(r["seat"]) for r in rows) == sorted(local + remote)
    swarm.set_value(teacher, teacher.find("Download every run"), True)
    zipped = wait_for(
        lambda: next((d for d in teacher.downloads.values() if d.complete and d.filename.endswith(".zip")), None),
        what="the zip",
    )
    assert len(zipfile.ZipFile(io.BytesIO(zipped.content)).namelist()) == 4
    # a link copied on process 1 carries the one URL: whoever opens it goes through the door
    student = far[1]
    swarm.set_value(student, student.find("page"), f"url:http://127.0.0.1:{port1}/?name=Ada|1")
    field = student.find(LINK_LABEL)

    def copied() -> str | None:  # the address report and the click may be handled in either order: click again
        swarm.set_value(student, student.find("Copy link"), True)
        time.sleep(0.2)
        value = str(student.values.get(field, ""))
        return value if value.startswith("http") else None

    wait_for(copied, what="the link in its field")
    assert student.values[field].startswith(f"http://127.0.0.1:{port0}/")
    # a teacher whose page landed on process 1 sees the same class, process 0's seats included
    (second,) = _join(swarm, port1, 1)
    unlock(swarm, second)
    wait_for(lambda: len(table_rows(second)) == 5, what="process 1's teacher: every seat of both processes")
    # a student of process 1 leaves: both teachers' tables follow
    swarm.disconnect(far[:1])
    wait_for(lambda: len(table_rows(teacher)) == 4 and len(table_rows(second)) == 4, what="the row gone")
    assert hall.render_loop.errors == 0 and mode.watch.errors == 0 and view.silent == []


def test_a_process_that_stops_answering_never_freezes_the_class_view(hall: AppServer, swarm: WireSwarm) -> None:
    assert hall.hall is not None
    silent = socket.create_server(("127.0.0.1", 0))  # a lab process that accepts and then says nothing
    stuck = RemoteRoom(silent.getsockname()[:2], hall.hall.key, 9)
    rooms = hall.hall._rooms
    hall.hall._rooms = [*rooms, stuck]
    try:
        (teacher,) = _join(swarm, hall.hall.ports[0], 1)
        unlock(swarm, teacher)
        mode = lab_mode(hall)
        view = wait_for(lambda: next(iter(mode.teachers.values()), None), what="the class view")
        t0 = time.monotonic()
        view.refresh()
        assert time.monotonic() - t0 < 5.0 and view.silent == [9]  # bounded, and named
        t0 = time.monotonic()
        view.refresh()  # left alone for a while: no wait at all
        assert time.monotonic() - t0 < 1.0 and view.silent == [9]
        wait_for(lambda: "not answering (ports 9)" in teacher.markdown_text(), what="the summary naming it")
        swarm.set_value(teacher, teacher.find("Download class table"), True)
        told = lambda: (view.seat._notice or ("",))[0]  # noqa: E731 (what the teacher's status line is given)
        wait_for(lambda: "NOT included" in told() and "port 9" in told(), what="the download saying so")
        t0 = time.monotonic()
        stuck.close()
        hall.hall._rooms = rooms
        assert time.monotonic() - t0 < 2.0
    finally:
        hall.hall._rooms = rooms
        silent.close()


def test_a_lab_process_that_dies_is_started_again_on_its_port(hall: AppServer, swarm: WireSwarm) -> None:
    """Last in this module: it kills process 1 (what an out-of-memory kill or a crash would do)."""
    assert hall.hall is not None
    lab = hall.hall
    port1 = lab.ports[1]
    (student,) = _join(swarm, port1, 1)
    dead = lab.siblings[0].process
    dead.kill()
    wait_for(lambda: student.closed is not None, what="the student's page losing its process")
    wait_for(lambda: lab.restarts == 1, timeout=START_SECONDS + 60.0, what="process 1 started again")
    fresh = lab.siblings[0].process
    assert fresh.pid != dead.pid and fresh.is_alive() and lab.ports[1] == port1  # the same port: pages reconnect
    (again,) = _join(swarm, port1, 1)  # a page on that port gets a seat again
    (room,) = lab.rooms()
    wait_for(lambda: len(far_rows(room)) == 1, what="the class view's line to the new process")
    wait_for(lambda: lab.counts[1] == 1.0, what="the door counting its seat")
    assert again.closed is None
