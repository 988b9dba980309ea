"""A lecture hall in presenter mode (issue #24): what every viewer shares is encoded once, what is each
viewer's own comes in turn, and sixty viewers keep receiving frames while the shared run goes on.

Rates go in benchmarks/bench_presenter.py; these tests count and compare, they never time.
"""

from __future__ import annotations

import functools
import inspect
import time
from collections.abc import Iterator

import numpy as np
import polling
import pytest
import viser
import zstandard
from live_app import presenter, shared
from viser._messages import SetCameraLookAtMessage, SetCameraPositionMessage
from viser.infra import _infra
from viser_wire import WireClient, WireSwarm, decode_frame

from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates
from app.ui.view.camera import translate
from app.ui.wire import shared_frames
from app.ui.wire.rota import Rota, per_call

wait_for = functools.partial(polling.wait_for, timeout=60.0)
TEST_RATES = Rates(scene=15.0, camera=5.0, plots=4.0, paths=1.0, status=4.0)


# -- the shared windows ----------------------------------------------------------------------------
def test_a_window_is_encoded_once_and_decodes_as_viser_sends_it() -> None:
    windows = shared_frames.SharedWindows()
    zstd = zstandard.ZstdCompressor(level=1)
    messages = [SetCameraPositionMessage((1.0, 2.0, 3.0)), SetCameraLookAtMessage((0.5, 0.0, 0.25))]
    first = windows.frame((4, 6), messages, zstd)
    assert windows.frame((4, 6), list(messages), zstd) is first  # the same messages: the same bytes
    assert (windows.encoded, windows.shared) == (1, 1)
    decoded = decode_frame(first)
    assert [m["type"] for m in decoded] == ["SetCameraPositionMessage", "SetCameraLookAtMessage"]
    assert tuple(decoded[0]["position"]) == (1.0, 2.0, 3.0) and tuple(decoded[1]["look_at"]) == (0.5, 0.0, 0.25)
    # the same ids without one message (excluded for this viewer): encoded for it alone
    alone = windows.frame((4, 6), messages[:1], zstd)
    assert alone is not first and [m["type"] for m in decode_frame(alone)] == ["SetCameraPositionMessage"]
    assert windows.encoded == 2


def test_install_leaves_a_wire_layer_it_does_not_know(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    async def other(websocket: object, buffer: object) -> None: ...

    monkeypatch.setattr(_infra, "_message_producer", other)
    assert not shared_frames.install()
    assert _infra._message_producer is other
    assert "encodes its own frames" in capsys.readouterr().err


def test_the_installed_viser_gets_the_shared_producer() -> None:
    shared_frames.install()
    assert _infra._message_producer is shared_frames.shared_producer
    assert list(inspect.signature(shared_frames.shared_producer).parameters) == shared_frames._PARAMETERS


# -- turns -----------------------------------------------------------------------------------------
def test_the_rota_gives_everyone_a_turn_within_the_budget() -> None:
    rota, items = Rota(), list(range(10))
    assert rota.turn(items, 20) == items  # everyone fits: everyone, every call
    turns = [x for _ in range(5) for x in rota.turn(items, 4)]
    assert len(turns) == 20 and all(turns.count(x) == 2 for x in items)  # 5 calls of 4: each twice
    assert per_call(1800.0, 30.0) == 60 and per_call(1.0, 30.0) == 1


# -- through the real server -----------------------------------------------------------------------
@pytest.fixture
def hall() -> Iterator[viser.ViserServer]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


def _one_client(server: viser.ViserServer, swarm: WireSwarm) -> tuple[WireClient, viser.ClientHandle]:
    (c,) = swarm.connect(f"http://127.0.0.1:{server.get_port()}", 1)
    wait_for(lambda: len(server.get_clients()) == 1, what="the client registered")
    handle = next(iter(server.get_clients().values()))
    wait_for(lambda: handle.camera._state.update_timestamp != 0.0, what="its camera report")
    return c, handle


def test_a_camera_translation_is_what_the_setter_does(hall: viser.ViserServer, swarm: WireSwarm) -> None:
    c, client = _one_client(hall, swarm)
    camera = client.camera
    position, look_at, wxyz = (np.array(v, dtype=float) for v in (camera.position, camera.look_at, camera.wxyz))
    sent = c.types["SetCameraPositionMessage"], c.types["SetCameraLookAtMessage"]
    shift = np.array([0.3, -0.2, 0.1])
    translate(camera, shift)
    assert np.allclose(camera.position, position + shift) and np.allclose(camera.look_at, look_at + shift)
    camera._update_wxyz()  # what the setter would have computed: a translation turns nothing
    assert np.allclose(camera.wxyz, wxyz, atol=1e-12)
    wait_for(
        lambda: (c.types["SetCameraPositionMessage"], c.types["SetCameraLookAtMessage"]) == (sent[0] + 1, sent[1] + 1),
        what="both camera messages on the page",
    )


def test_one_wake_holds_a_rounds_messages_until_its_end(hall: viser.ViserServer, swarm: WireSwarm) -> None:
    c, client = _one_client(hall, swarm)
    before = c.types["SetCameraPositionMessage"]
    with shared_frames.one_wake(shared_frames.RoundBuffers([shared_frames.client_buffer(client)])):
        translate(client.camera, np.array([0.1, 0.0, 0.0]))
        time.sleep(0.3)  # held: nothing reaches the page inside the block
        assert c.types["SetCameraPositionMessage"] == before
    wait_for(lambda: c.types["SetCameraPositionMessage"] == before + 1, what="the held message, after the block")


def _got(client: WireClient, count: str, at_least: int) -> bool:
    return int(getattr(client, count)) >= at_least


def test_sixty_viewers_keep_receiving_frames_encoded_once(swarm: WireSwarm) -> None:
    """60 viewers that only count (no decoding) and 2 that decode: every one keeps getting frames, the
    probes see the robot move and the shared run advance, and the shared windows are sent far more
    often than encoded."""
    app = AppServer(Scenario(), port=0, lessons=[], mode="presenter", passcode="4321", rates=TEST_RATES).start()
    try:
        url = app.urls()[0]
        probes = swarm.connect(url, 2)
        viewers = [c for _ in range(3) for c in swarm.connect(url, 20, decode=False)]
        wait_for(lambda: len(presenter(app).seats) == 62, what="62 seats")
        for p in probes:
            wait_for(functools.partial(p.has, "sim time [s]"), what="the probes' panels")
        assert app.server is not None
        windows = shared_frames.server_windows(app.server)
        assert windows is not None
        counts = (windows.encoded, windows.shared)
        frames = [c.frames for c in viewers]
        robot = [p.robot_frames for p in probes]
        runner = shared(app).runner
        t0 = runner.snapshot.t
        wait_for(lambda: runner.snapshot.t > t0 + 3.0, what="3 s more of the shared run")
        for c, f in zip(viewers, frames, strict=True):
            wait_for(functools.partial(_got, c, "frames", f + 20), what="20 more frames on every viewer")
            assert c.closed is None
        for p, r in zip(probes, robot, strict=True):
            wait_for(functools.partial(_got, p, "robot_frames", r + 10), what="the robot moving on the probes")
        encoded, sent_shared = windows.encoded - counts[0], windows.shared - counts[1]
        assert sent_shared >= 5 * encoded > 0, (encoded, sent_shared)
        assert app.render_loop.errors == 0
    finally:
        app.stop()
