"""Fair seats (classroom rule 4): one browser's flood of input costs only its own share.

A student's browser is played by a raw websocket client (`viser_wire`) that forges what no page
would send: thousands of *Step 0.1 s* clicks, → key tokens, Resets and timeline moves a second.
Another student's clock is read from the server's own measure, the status line's real-time factor
(simulated seconds per wall second over the last ~1 s of ticks), and from its simulated time against
the wall clock over the whole flood; the requirement (issue 17) is >= 0.95x in every second. The
test holds the flooded clock to 0.95 of the same student's unflooded clock measured just before,
so a machine loaded by other work (which slows both alike) does not fail it; the absolute figures
on this machine are in benchmarks and the docs.
"""

from __future__ import annotations

import asyncio
import functools
import time
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import polling
import pytest
from live_app import lab_mode, shared
from viser_wire import WireClient, WireSwarm

from app.sim.scenario import Scenario
from app.ui.run.fair_share import STEP, TELL_GAP, Allowance, FairShare
from app.ui.server import AppServer, Rates
from app.ui.session import Session

TEST_RATES = Rates(scene=15.0, camera=5.0, plots=4.0, paths=1.0, status=4.0)
#: How long a flood lasts [s], and how many messages it sends per burst (every BURST_GAP s).
FLOOD_SECONDS = 5.0
BURST = 500
BURST_GAP = 0.1
#: The real-time factor every other seat keeps while one floods (issue 17).
FAIR_RTF = 0.95

wait_for = functools.partial(polling.wait_for, timeout=30.0)
#: One forged message of a flood: (label of the widget, value) for the i-th message.
Forge = Callable[[int], tuple[str, Any]]

FLOODS: dict[str, Forge] = {
    "step clicks": lambda i: ("Step 0.1 s", True),
    "→ keys": lambda i: ("page", f"key:right|{i}"),
    "resets, timeline, F_x, links, downloads": lambda i: MIXED[i % len(MIXED)](i),
}
#: A flood of every other kind of input, in turn.
MIXED: list[Forge] = [
    lambda i: ("Reset", True),
    lambda i: ("timeline", float(i % 7)),
    lambda i: ("F_x [N]", i % 90),
    lambda i: ("page", f"url:http://127.0.0.1:8080/?fx={i % 90}&kf=0.001|{i}"),
    lambda i: ("Download CSV", True),
]


def serving(mode: str) -> AppServer:
    return AppServer(Scenario(), port=0, lessons=[], mode=mode, rates=TEST_RATES).start()


def flood(swarm: WireSwarm, client: WireClient, forge: Forge, seconds: float = FLOOD_SECONDS) -> Future[int]:
    """Send `client`'s forged messages in bursts for `seconds` (in the background); the future gives the count."""

    async def send() -> int:
        uuids: dict[str, str] = {}
        end, sent = time.monotonic() + seconds, 0
        while time.monotonic() < end:
            for _ in range(BURST):
                label, value = forge(sent)
                uuid = uuids.get(label) or uuids.setdefault(label, client.find(label))
                await client.set_value(uuid, value)
                sent += 1
            await asyncio.sleep(BURST_GAP)
        return sent

    return asyncio.run_coroutine_threadsafe(send(), swarm.loop)


def clock(session: Session, seconds: float, told: WireClient | None = None) -> tuple[list[float], float, bool]:
    """(the status line's real-time factor every 0.1 s, simulated s per wall s overall, whether `told`'s
    page said "too many" at some point) over `seconds`."""
    runner = session.runner
    start, first, said = time.monotonic(), runner.snapshot, False
    rtfs: list[float] = []
    while time.monotonic() - start < seconds:
        time.sleep(0.1)
        rtfs.append(runner.snapshot.rtf)
        said = said or (told is not None and "too many" in told.markdown_text())
    last = runner.snapshot
    # between the two snapshots' own publication times: a snapshot read just before the next tick
    # publishes is up to a tick old, which over 5 s read as 0.93x while every second was 1.00x
    return rtfs, (last.t - first.t) / (last.published - first.published), said


def lab_pair(lab: AppServer, swarm: WireSwarm) -> tuple[WireClient, Session, WireClient, Session]:
    """Two students, each with their panel: (flooder, its session, victim, its session)."""
    sessions = lab_mode(lab).by_client
    (a,) = swarm.connect(lab.urls()[0])
    wait_for(lambda: len(sessions) == 1 and a.has("F_x [N]"), what="the first student's panel")
    (a_session,) = sessions.values()
    (b,) = swarm.connect(lab.urls()[0])
    wait_for(lambda: len(sessions) == 2 and b.has("F_x [N]"), what="the second student's panel")
    (b_session,) = (s for s in sessions.values() if s is not a_session)
    return a, a_session, b, b_session


@pytest.mark.parametrize("what", list(FLOODS))
def test_a_flooding_student_leaves_the_others_at_real_time(swarm: WireSwarm, what: str) -> None:
    lab = serving("lab")
    try:
        a, a_session, b, b_session = lab_pair(lab, swarm)
        wait_for(lambda: b_session.runner.snapshot.rtf > 0.5, what="the victim running")
        baseline, unflooded, _ = clock(b_session, 2.0)
        sending = flood(swarm, a, FLOODS[what])
        rtfs, overall, told = clock(b_session, FLOOD_SECONDS, told=a)
        sent = sending.result(30.0)
        summary = (
            f"{what}: {sent} messages in {FLOOD_SECONDS:g} s; the other student at {min(rtfs):.2f}x at worst "
            f"(status line, per ~1 s), {overall:.2f}x overall; unflooded {min(baseline):.2f}x at worst, "
            f"{unflooded:.2f}x overall"
        )
        floor = FAIR_RTF * min(1.0, min(baseline))  # what this machine gave that student a moment ago
        assert min(rtfs) >= floor and overall >= FAIR_RTF * min(1.0, unflooded), summary
        # the flooder is told, on its own status line, and carries on; the other student hears nothing
        assert told, "the flooder's status line never said 'too many'"
        assert "too many" not in b.markdown_text()
        assert a.closed is None and b.closed is None and a_session.runner.snapshot.stop is None
        assert lab.render_loop.errors == 0
        print(summary)
    finally:
        lab.stop()


def test_open_mode_one_browser_steps_no_more_than_its_share(swarm: WireSwarm) -> None:
    """Open mode: every browser drives the one run, and each pays for its own steps."""
    lab = serving("open")
    try:
        a, b = swarm.connect(lab.urls()[0], 2)
        wait_for(lambda: a.has("Step 0.1 s") and b.has("Step 0.1 s"), what="the panel on both browsers")
        runner = shared(lab).runner
        swarm.set_value(a, a.find("Step 0.1 s"), True)
        wait_for(lambda: runner.paused and runner.snapshot.paused, what="the run paused by a step")
        t0 = runner.snapshot.t
        flood(swarm, a, FLOODS["step clicks"], seconds=0.5).result(30.0)  # ~2500 clicks: 250 s asked for
        stepped = runner.query(lambda sim: sim.t, timeout=120.0) - t0  # after every step the flood had queued
        assert stepped <= STEP.burst + 1.0 * STEP.rate + 0.15, f"{stepped:.2f} s simulated for one browser's flood"
        wait_for(lambda: "too many steps" in a.markdown_text(), what="the notice on the (shared) status line")
        # and, as that status line is everyone's, a notification in the flooding browser only
        wait_for(lambda: any("too many steps" in str(n.get("body")) for n in a.notifications), what="a's notification")
        assert not any("too many" in str(n.get("body")) for n in b.notifications)
        # the other browser's step is its own to pay: taken at once, 0.1 s more
        t1 = runner.snapshot.t
        swarm.set_value(b, b.find("Step 0.1 s"), True)
        wait_for(lambda: runner.snapshot.t >= t1 + 0.1 - 1e-6, what="the other browser's step")
        assert lab.render_loop.errors == 0 and a.closed is None and b.closed is None
    finally:
        lab.stop()


class Clock:
    """A hand-wound clock for the buckets."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_buckets_refill_at_their_rate_per_browser() -> None:
    tick = Clock()
    shares = FairShare(clock=tick)
    allowance = Allowance("x", burst=1.0, rate=0.5, refusal="no")
    a, b = object(), object()  # two browsers without client ids share the server's bucket (-1) ...
    assert [shares.spend(a, allowance, 0.25) for _ in range(5)] == [True] * 4 + [False]
    assert not shares.spend(b, allowance, 0.25)

    class Browser:
        def __init__(self, client_id: int) -> None:
            self.client_id = client_id

    assert shares.spend(Browser(7), allowance, 1.0)  # ... a browser with an id has its own
    assert not shares.spend(Browser(7), allowance, 0.5)
    tick.now = 1.0  # 0.5 units back per second
    assert shares.spend(Browser(7), allowance, 0.5) and not shares.spend(Browser(7), allowance, 0.01)
    tick.now = 100.0  # never more than the burst
    assert shares.spend(Browser(7), allowance, 1.0) and not shares.spend(Browser(7), allowance, 0.01)
    shares.charge(Browser(7), allowance, 2.0)  # a cost measured afterwards may overdraw ...
    tick.now = 104.0
    assert not shares.spend(Browser(7), allowance, 0.0)  # ... and is paid back first (level 0 after 4 s)
    tick.now = 105.0
    assert shares.spend(Browser(7), allowance, 0.0)
    assert shares.refused == 6


def test_a_browser_is_told_of_its_refusals_at_most_every_few_seconds() -> None:
    tick = Clock()
    shares = FairShare(clock=tick)
    told: list[tuple[Any, str]] = []
    shares.on_refused = lambda client, allowance: told.append((client, allowance.kind))
    allowance = Allowance("x", burst=1.0, rate=0.0, refusal="no")
    assert shares.spend(None, allowance) and not shares.spend(None, allowance) and not shares.spend(None, allowance)
    assert told == [(None, "x")]  # two refusals, one notification
    tick.now = TELL_GAP
    assert not shares.spend(None, allowance)
    assert told == [(None, "x")] * 2
