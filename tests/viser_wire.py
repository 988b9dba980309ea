"""A minimal viser websocket client (no browser): connect, keep reading, decode, send GUI events.

viser's wire protocol, read from viser 1.1.1 (`infra/_infra.py`, `client/src/WebsocketClientWorker.ts`):
- the browser opens `ws://host:port` with the subprotocol `viser-v<version>` (any other version is
  closed with code 1002);
- server -> client: one binary frame per ~60 Hz window: [8 bytes msgpack size][8 bytes compressed
  size][zstd(msgpack {"messages": [...], "timestampSec", "binaryBufferLengths"})][numpy buffers];
  each message is a dict with a "type" (its class name, e.g. "GuiSliderMessage");
- the server counts a connection as a client (`on_client_connect`) once it sends its first
  ViewerCameraMessage, as a browser does right after opening;
- client -> server: plain msgpack of one message dict, e.g.
  {"type": "GuiUpdateMessage", "uuid": ..., "updates": {"value": 3.0}} (a button click sends
  {"value": True}); a drag of a scene node is SceneNodeDragMessage with phase start, update...,
  end (the grab point and the pointer in world coordinates), naming the node and echoing the
  `owner` of its creation message ("" for the server's shared scene).

Used by tests/test_classroom.py, tests/test_ui_server.py and benchmarks/bench_lab.py: `WireClient` is
one connection (asyncio); `WireSwarm` runs many of them on a background event loop and is driven from ordinary threads.
"""

from __future__ import annotations

import asyncio
import html
import re
import threading
import time
from collections import Counter
from collections.abc import Coroutine
from concurrent.futures import Future
from dataclasses import dataclass, field
from importlib.metadata import version
from typing import Any, TypeVar

import msgspec
import websockets
import zstandard
from websockets.typing import Subprotocol

T = TypeVar("T")

#: The subprotocol a viser client of the installed version announces.
SUBPROTOCOL = f"viser-v{version('viser')}"
#: A browser's first camera report (OpenCV convention: looking along +y from 2 m behind the origin).
CAMERA: dict[str, Any] = {
    "type": "ViewerCameraMessage",
    "wxyz": (0.7071068, -0.7071068, 0.0, 0.0),
    "position": (0.0, -2.0, 0.15),
    "fov": 0.9,
    "near": 0.01,
    "far": 100.0,
    "image_height": 700,
    "image_width": 1024,
    "look_at": (0.0, 0.0, 0.15),
    "up_direction": (0.0, 0.0, 1.0),
}


#: A backslash escape of markdown (app.ui.literal escapes every ASCII punctuation character).
_ESCAPED = re.compile(r"\\([!-/:-@\[-`{-~])")


def shown(markdown: str) -> str:
    """Markdown's characters as a reader sees them: `app.ui.literal`'s escapes, references and <wbr> undone."""
    return html.unescape(_ESCAPED.sub(r"\1", markdown.replace("<wbr>", "")))


def decode_window(frame: bytes) -> dict[str, Any]:
    """One server frame as sent: its 'messages' (numpy payloads stay as placeholders) and 'timestampSec'."""
    n_inner = int.from_bytes(frame[0:8], "little")
    n_compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + n_compressed], max_output_size=n_inner)
    return dict(msgspec.msgpack.decode(inner))


def decode_frame(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one server frame."""
    return list(decode_window(frame)["messages"])


@dataclass
class Download:
    """A file the server sent (FileTransferStartDownload + FileTransferPart messages)."""

    filename: str
    size: int
    parts: dict[int, bytes] = field(default_factory=dict)
    part_count: int = 0

    @property
    def complete(self) -> bool:
        return len(self.parts) == self.part_count

    @property
    def content(self) -> bytes:
        return b"".join(self.parts[i] for i in range(self.part_count))


class WireClient:
    """One websocket connection that reads every frame; decoding is optional (`decode=False` only counts)."""

    def __init__(self, url: str, *, decode: bool = True) -> None:
        self.url = url.replace("http://", "ws://")
        self.decode = decode
        self.frames = 0  #: frames received
        self._grab: tuple[float, ...] = (0.0, 0.0, 0.0)  #: where the drag in progress grabbed its node
        self.bytes = 0  #: bytes received
        self.types: Counter[str] = Counter()  #: messages received, by type
        self.last_frame = 0.0  #: time.monotonic() of the newest frame
        self.widgets: dict[str, dict[str, Any]] = {}  #: GUI uuid -> its creation message
        self.markdown: dict[str, str] = {}  #: markdown uuid -> its latest content
        self.values: dict[str, Any] = {}  #: GUI uuid -> latest value pushed by the server
        self.props: dict[str, dict[str, Any]] = {}  #: GUI uuid -> latest prop updates
        self.downloads: dict[str, Download] = {}
        self.notifications: list[dict[str, Any]] = []  #: props of every notification shown to this client
        self.nodes: dict[str, dict[str, Any]] = {}  #: scene node name -> its creation message (owner included)
        self.watched: dict[str, list[tuple[float, Any]]] = {}  #: uuid -> (time.monotonic(), value) pushes
        self.robot_frames = 0  #: frames that moved the robot (a SetOrientationMessage under /robot)
        self.plot_updates = 0  #: uPlot data pushes
        self.closed: str | None = None  #: why the connection ended, once it has
        self._ws: Any = None

    async def connect(self, timeout: float = 10.0) -> None:
        self._ws = await asyncio.wait_for(
            websockets.connect(self.url, subprotocols=[Subprotocol(SUBPROTOCOL)], max_size=64 * 1024 * 1024),
            timeout,
        )
        await self.send(CAMERA)  # viser registers the client on its first camera report

    async def read_forever(self) -> None:
        """Read frames until the connection closes (or the task is cancelled)."""
        try:
            async for frame in self._ws:
                self.frames += 1
                self.bytes += len(frame)
                self.last_frame = time.monotonic()
                if self.decode:
                    self.took(decode_window(frame), self.last_frame)
        except websockets.ConnectionClosed as exc:
            self.closed = f"closed: {exc}"
        finally:
            if self.closed is None:
                self.closed = "closed"

    def took(self, window: dict[str, Any], now: float) -> None:
        """A decoded frame (`decode_window`) received at `now` (time.monotonic()): its messages taken in."""
        moved = False
        for message in window["messages"]:
            self._take(message)
            moved = moved or (
                message.get("type") == "SetOrientationMessage" and str(message.get("name", "")).startswith("/robot")
            )
        self.robot_frames += moved

    def _take(self, m: dict[str, Any]) -> None:
        kind = m.get("type", "?")
        self.types[kind] += 1
        if kind.startswith("Gui") and kind.endswith("Message") and "props" in m and "uuid" in m:
            self.widgets[m["uuid"]] = m
            if "value" in m:
                self.values[m["uuid"]] = m["value"]
            if kind == "GuiMarkdownMessage":
                self.markdown[m["uuid"]] = m["props"].get("_markdown", "")
        elif kind.endswith("Message") and "name" in m and "props" in m:
            self.nodes[m["name"]] = m
        elif kind == "GuiUpdateMessage":
            updates = m.get("updates", {})
            if "value" in updates:
                self.values[m["uuid"]] = updates["value"]
                if m["uuid"] in self.watched:
                    self.watched[m["uuid"]].append((self.last_frame, updates["value"]))
            if "data" in updates:
                self.plot_updates += 1
            if "_markdown" in updates:
                self.markdown[m["uuid"]] = updates["_markdown"]
            self.props.setdefault(m["uuid"], {}).update(updates)
        elif kind == "NotificationShowMessage":
            self.notifications.append(dict(m.get("props", {})))
        elif kind == "FileTransferStartDownload":
            self.downloads[m["transfer_uuid"]] = Download(m["filename"], m["size_bytes"], part_count=m["part_count"])
        elif kind == "FileTransferPart" and m.get("transfer_uuid") in self.downloads:
            self.downloads[m["transfer_uuid"]].parts[m["part_index"]] = bytes(m["content"])

    def find(self, label: str, kind: str | None = None) -> str:
        """The uuid of the (last created) widget whose label is `label` (e.g. kind="GuiSliderMessage")."""
        hits = [
            uuid
            for uuid, m in self.widgets.items()
            if m["props"].get("label") == label and (kind is None or m["type"] == kind)
        ]
        if not hits:
            raise KeyError(f"no widget labelled {label!r}")
        return hits[-1]

    def has(self, label: str) -> bool:
        """Whether a widget labelled `label` has been created."""
        return any(m["props"].get("label") == label for m in self.widgets.values())

    def watch(self, label: str) -> list[tuple[float, Any]]:
        """Record every value the server pushes to the widget `label`, with its arrival time."""
        return self.watched.setdefault(self.find(label), [])

    def rate(self, label: str, since: float) -> float:
        """d(value)/d(wall time) of a watched numeric widget over the pushes after `since`."""
        points = [(t, float(v)) for t, v in self.watched.get(self.find(label), []) if t >= since]
        if len(points) < 2 or points[-1][0] <= points[0][0]:
            return 0.0
        return (points[-1][1] - points[0][1]) / (points[-1][0] - points[0][0])

    def disabled(self, uuid: str) -> bool:
        """Whether the server shows this widget disabled (creation props, then updates)."""
        return bool(self.props.get(uuid, {}).get("disabled", self.widgets[uuid]["props"].get("disabled", False)))

    def markdown_text(self) -> str:
        """Every markdown element's current content, joined."""
        return "\n".join(self.markdown.values())

    def shown_text(self) -> str:
        """Every markdown element's text as the page shows its characters (markup such as ** stays)."""
        return shown(self.markdown_text())

    async def send(self, message: dict[str, Any]) -> None:
        await self._ws.send(msgspec.msgpack.encode(message))

    async def set_value(self, uuid: str, value: Any) -> None:
        """What a browser sends when the user changes a widget (a button click: value=True)."""
        await self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    async def drag(self, name: str, phase: str, position: tuple[float, ...] | None = None) -> None:
        """What a browser sends while its user drags the scene node `name`: phase 'start' (grabbed at
        `position`), 'move' (the pointer at `position`, on the camera-facing plane), 'end'."""
        owner = self.nodes[name].get("owner", "")
        if phase not in ("start", "move", "end"):
            raise ValueError(f"unknown drag phase {phase!r}; choose start, move or end")
        if phase == "start":
            assert position is not None, "a start needs the point grabbed"
            self._grab = tuple(map(float, position))
        point = self._grab if position is None else tuple(map(float, position))
        message = {
            "type": "SceneNodeDragMessage",
            "phase": "update" if phase == "move" else phase,
            "name": name,
            "instance_index": None,
            "start_position": self._grab,
            "start_screen_pos": (0.5, 0.5),
            "end_position": point,
            "end_screen_pos": (0.5, 0.5),
            "button": "left",
            "modifier": None,
            "owner": owner,
        }
        await self.send(message)

    async def close(self) -> None:
        if self._ws is not None:
            await self._ws.close()


class WireSwarm:
    """Many WireClients on one background event loop, driven from the calling thread."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.clients: list[WireClient] = []
        self._tasks: dict[int, asyncio.Task[None]] = {}
        self._thread = threading.Thread(target=self.loop.run_forever, name="wire-swarm", daemon=True)
        self._thread.start()

    def run(self, coro: Coroutine[Any, Any, T], timeout: float = 30.0) -> T:
        """Run a coroutine on the swarm's loop and wait for it."""
        future: Future[T] = asyncio.run_coroutine_threadsafe(coro, self.loop)
        return future.result(timeout)

    def connect(self, url: str, n: int = 1, *, decode: bool = True) -> list[WireClient]:
        """Open n connections that keep reading."""

        async def open_all() -> list[WireClient]:
            new = [WireClient(url, decode=decode) for _ in range(n)]
            await asyncio.gather(*(c.connect() for c in new))
            for c in new:
                self._tasks[id(c)] = asyncio.get_running_loop().create_task(c.read_forever())
            return new

        clients = self.run(open_all())
        self.clients += clients
        return clients

    def add(self, client: WireClient) -> WireClient:
        """Connect a client made elsewhere (e.g. a subclass that records more) and keep it reading."""

        async def open_one() -> None:
            await client.connect()
            self._tasks[id(client)] = asyncio.get_running_loop().create_task(client.read_forever())

        self.run(open_one())
        self.clients.append(client)
        return client

    def disconnect(self, clients: list[WireClient]) -> None:
        """Close these connections (as a browser tab closing would)."""

        async def close_all() -> None:
            await asyncio.gather(*(c.close() for c in clients), return_exceptions=True)
            tasks = [self._tasks.pop(id(c)) for c in clients if id(c) in self._tasks]
            await asyncio.wait_for(asyncio.gather(*tasks, return_exceptions=True), 10.0)

        self.run(close_all())
        self.clients = [c for c in self.clients if c not in clients]

    def set_value(self, client: WireClient, uuid: str, value: Any) -> None:
        self.run(client.set_value(uuid, value))

    def drag(self, client: WireClient, name: str, phase: str, position: tuple[float, ...] | None = None) -> None:
        self.run(client.drag(name, phase, position))

    def close(self) -> None:
        """Close every connection and stop the loop."""
        try:
            self.disconnect(list(self.clients))
        finally:
            self.loop.call_soon_threadsafe(self.loop.stop)
            self._thread.join(5.0)
