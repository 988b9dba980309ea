"""app.ui.view.fast_writes: each fast write queues the message its viser setter queues and leaves the same state."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import viser

from app.ui.view.fast_writes import write_data, write_points, write_position, write_wxyz


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield s
    finally:
        s.stop()


def _sent(server: viser.ViserServer, monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """Every message queued on the server from now on."""
    sent: list[Any] = []
    queue = server._websock_server.queue_message

    def record(message: Any) -> None:
        sent.append(message)
        queue(message)

    monkeypatch.setattr(server._websock_server, "queue_message", record)
    return sent


def _fields(message: Any) -> dict[str, Any]:
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in vars(message).items()}


def _same(a: Any, b: Any) -> None:
    """The same message but for the handle it names."""
    assert type(a) is type(b)
    fa, fb = _fields(a), _fields(b)
    for key in ("name", "uuid"):
        ka, kb = fa.pop(key, None), fb.pop(key, None)
        if ka is not None:
            fb = {k: v.replace(kb, ka) if isinstance(v, str) else v for k, v in fb.items()}
    assert repr(fa) == repr(fb)


def test_pose_writes_queue_the_setters_messages(server: viser.ViserServer, monkeypatch: pytest.MonkeyPatch) -> None:
    a, b = server.scene.add_frame("/fast_a"), server.scene.add_frame("/fast_b")
    sent = _sent(server, monkeypatch)
    q = (float(np.cos(0.3)), 0.0, 0.0, float(np.sin(0.3)))
    a.wxyz = q
    write_wxyz(b, q)
    a.position = (0.1, -0.2, 0.3)
    write_position(b, (0.1, -0.2, 0.3))
    assert len(sent) == 4
    _same(sent[0], sent[1])
    _same(sent[2], sent[3])
    assert np.array_equal(a.wxyz, b.wxyz) and np.array_equal(a.position, b.position)
    b.remove()
    with pytest.raises(RuntimeError, match="removed"):
        write_wxyz(b, q)


def test_points_and_chart_data_queue_the_setters_messages(
    server: viser.ViserServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    a = server.scene.add_arrows("/fast_arrow_a", np.zeros((1, 2, 3)), (255, 0, 0))
    b = server.scene.add_arrows("/fast_arrow_b", np.zeros((1, 2, 3)), (255, 0, 0))
    series = (viser.uplot.Series(label="t"), viser.uplot.Series(label="y"))
    pa = server.gui.add_uplot(data=(np.zeros(2), np.zeros(2)), series=series)
    pb = server.gui.add_uplot(data=(np.zeros(2), np.zeros(2)), series=series)
    sent = _sent(server, monkeypatch)
    points = np.array([[[0.0, 0.0, 0.25], [0.5, -0.25, 0.25]]])
    a.points = points
    write_points(b, points)
    write_points(b, points)  # unchanged: nothing sent, as the setter does
    data = (np.linspace(0.0, 1.0, 50), np.arange(50.0))
    pa.data = data
    write_data(pb, data)
    assert len(sent) == 4
    _same(sent[0], sent[1])
    _same(sent[2], sent[3])
    assert b.points.dtype == np.float32 and np.array_equal(a.points, b.points)
    points[0, 1, 0] = 9.0  # the caller reuses its buffer: what was queued is a copy
    assert float(sent[1].updates["points"][0, 1, 0]) == 0.5
    assert all(np.array_equal(x, y) and y.dtype == np.float64 for x, y in zip(pa.data, pb.data, strict=True))
