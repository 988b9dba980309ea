"""The teacher's page in a full room (issue #24): a pull is stepped, drawn and sent at once, and the
teacher's frames leave before the class's.

The latencies go in benchmarks/bench_presenter.py ("teacher ms"); these tests check the order of
things and that each step happens, never how long it takes.
"""

from __future__ import annotations

import asyncio
import functools
from typing import Any

import numpy as np
import polling
import pytest
from live_app import presenter
from viser_wire import WireClient, WireSwarm

from app.model.robot import RobotModel
from app.sim.scenario import Scenario
from app.ui.run.sim_thread import SimThread
from app.ui.server import AppServer, Rates
from app.ui.wire import render_loop, shared_frames
from app.ui.wire.render_loop import RenderLoop

wait_for = functools.partial(polling.wait_for, timeout=60.0)


# -- who is woken first ----------------------------------------------------------------------------
async def _park(event: shared_frames.FirstServed, client: int, woken: list[int]) -> None:
    shared_frames._CLIENT.set(client)  # as shared_producer does for its connection
    await event.wait()
    woken.append(client)


async def _parked(first: set[int], clients: list[int]) -> tuple[shared_frames.FirstServed, list[int], list[Any]]:
    event, woken = shared_frames.FirstServed(), list[int]()
    event.first = frozenset(first)
    tasks = [asyncio.create_task(_park(event, c, woken)) for c in clients]
    for _ in range(3):
        await asyncio.sleep(0)  # every task parked on the event
    return event, woken, tasks


def test_first_served_wakes_the_teachers_producer_before_the_class() -> None:
    async def run() -> list[int]:
        event, woken, tasks = await _parked({7}, [1, 2, 3, 7, 4, 5])
        event.set()
        await asyncio.gather(*tasks)
        assert event.is_set() and await event.wait()  # set stays set, as asyncio.Event
        return woken

    assert asyncio.run(run()) == [7, 1, 2, 3, 4, 5]  # the teacher, then the class in the order it waited


def test_a_waiter_gone_meanwhile_never_stops_the_others_being_woken() -> None:
    async def run() -> list[int]:
        event, woken, tasks = await _parked({2}, [1, 2, 3])
        waiting = list(event._waiting)
        waiting[0].cancel()  # client 1's producer cancelled (it left) before its task ran again
        event.set()
        await asyncio.gather(*tasks, return_exceptions=True)
        return woken

    assert asyncio.run(run()) == [2, 3]


def test_first_served_is_asyncios_order_when_nobody_is_first() -> None:
    async def run() -> list[int]:
        event, woken, tasks = await _parked(set(), [3, 1, 2])
        event.set()
        await asyncio.gather(*tasks)
        return woken

    assert asyncio.run(run()) == [3, 1, 2]


def test_wake_first_flushes_the_teacher_alone() -> None:
    async def run() -> None:
        event, woken, tasks = await _parked({2}, [1, 2, 3])
        event.wake_first()
        for _ in range(3):
            await asyncio.sleep(0)
        assert woken == [2] and not event.is_set()  # the class keeps viser's wait
        event.set()
        await asyncio.gather(*tasks)
        assert woken == [2, 1, 3]

    asyncio.run(run())


# -- a pull is stepped and drawn at once -----------------------------------------------------------
def test_a_nudge_starts_the_next_round_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(render_loop, "NUDGE_GAP", 0.0)
    rounds: list[int] = []

    def sessions() -> list[Any]:
        rounds.append(1)
        return []

    loop = RenderLoop(sessions, lambda: True, rate=1.0 / 600.0)  # a round every 10 minutes unless nudged
    loop.start()
    try:
        wait_for(lambda: len(rounds) == 1, what="the first round")
        loop.nudge()
        wait_for(lambda: len(rounds) == 2, what="the nudged round, long before the period")
        assert loop.nudged == 1
    finally:
        loop.stop(timeout=10.0)
    assert loop._thread is not None and not loop._thread.is_alive()  # stop ends a pause as a nudge does


def test_a_pull_is_announced_once_its_snapshot_holds_it(robot: RobotModel) -> None:
    runner = SimThread(Scenario(force="drag"), robot=robot)
    seen: list[np.ndarray | None] = []
    runner.on_pull = lambda: seen.append(runner.snapshot.drag_handle)
    runner.start()
    try:
        wait_for(lambda: runner.snapshot.t > 0.1, what="the run going")
        assert seen == []  # no pull, no announcement
        runner.drag(np.array([0.8, -0.3]), np.zeros(2))
        wait_for(lambda: len(seen) == 1, what="the pull announced")
        held = seen[0]
        assert held is not None and np.allclose(held, [0.8, -0.3])  # the snapshot already holds it
        runner.drag(None)
        t = runner.snapshot.t
        wait_for(lambda: runner.snapshot.t > t + 0.2, what="the run after the release")
        assert len(seen) == 1  # a release is not a pull
    finally:
        runner.stop()


# -- through the real server -----------------------------------------------------------------------
class _Teacher(WireClient):
    """A decoding page that notes each frame that shows the drag's spring."""

    def __init__(self, url: str) -> None:
        super().__init__(url, decode=True)
        self.springs = 0

    def took(self, window: dict[str, Any], now: float) -> None:
        for message in window["messages"]:
            if message.get("name") == "/spring" and message.get("type") == "SetSceneNodeVisibilityMessage":
                self.springs += bool(message.get("visible"))
        super().took(window, now)


def test_the_unlocked_teacher_is_served_first_and_a_pull_is_drawn_at_once(swarm: WireSwarm) -> None:
    rates = Rates(scene=2.0, camera=2.0, plots=1.0, paths=1.0, status=1.0)  # slow rounds: a nudge shows
    app = AppServer(Scenario(), port=0, lessons=[], mode="presenter", passcode="4321", rates=rates).start()
    try:
        url = app.urls()[0]
        teacher = _Teacher(url)
        swarm.add(teacher)
        swarm.connect(url, 10, decode=False)
        wait_for(lambda: len(presenter(app).seats) == 11, what="11 seats")
        assert app._drivers() == frozenset()  # every seat locked: nobody drives
        wait_for(lambda: teacher.has("passcode") and teacher.has("Unlock"), what="the teacher box")
        swarm.set_value(teacher, teacher.find("passcode"), "4321")
        swarm.set_value(teacher, teacher.find("Unlock"), True)
        wait_for(lambda: len(app._drivers()) == 1, what="the teacher unlocked")
        assert app.server is not None
        (driver,) = app._drivers()
        buffers = app._round_buffers()
        server_buffer = shared_frames.server_buffer(app.server)
        teacher_buffer = shared_frames.client_buffer(app.server.get_clients()[driver])
        assert buffers.buffers[0] is server_buffer and buffers.buffers[1] is teacher_buffer
        assert len(buffers.prompt) == 2 and buffers.prompt[1] is teacher_buffer  # the class keeps viser's wait
        assert len(buffers.buffers) == 12
        for event in (server_buffer.message_event, server_buffer.flush_event):
            assert isinstance(event, shared_frames.FirstServed) and event.first == {driver}

        wait_for(lambda: any(n.startswith("/drag") or "handle" in n for n in teacher.nodes), what="a drag handle")
        handle = next(n for n in teacher.nodes if n.startswith("/drag") or "handle" in n)
        nudged = app.render_loop.nudged
        swarm.drag(teacher, handle, "start", (0.0, 0.0, 0.3))
        swarm.drag(teacher, handle, "move", (0.2, 0.0, 0.3))
        wait_for(lambda: teacher.springs > 0, what="the spring on the teacher's page")
        wait_for(lambda: app.render_loop.nudged > nudged, what="a round the pull started")
        swarm.drag(teacher, handle, "end")
        assert app.render_loop.errors == 0
    finally:
        app.stop()
