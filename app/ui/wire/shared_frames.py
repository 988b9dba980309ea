"""Frames of the shared scene encoded once for every viewer, not once per viewer.

viser sends each browser the messages of its server-scope ("broadcast") buffer in windows: every
connection's producer takes the messages it has not sent yet, serializes them (msgpack), compresses
them (zstd) and sends the bytes. In presenter and open mode every viewer is sent the same windows
(the render loop pushes each frame in one atomic block, so every viewer that keeps up wakes to the
same range of messages), and encoding them once per viewer was most of what a viewer cost
(benchmarks/bench_presenter.py). `install()` replaces viser's producer with one that keeps the last
few encoded windows, keyed by the range of message ids and checked message by message, so the
second to the N-th viewer send the bytes the first encoded. A window that differs (a message
excluded for this viewer, a newcomer's backlog, a viewer that fell behind and skips superseded
messages) is encoded for that viewer alone, as viser does.

A viewer whose socket falls behind gets fewer frames, never a backlog: `websocket.send` waits while
its socket is full, and in the meantime viser's buffer drops every update superseded by a newer one,
so the next window that viewer gets holds only the latest state.

This reaches into viser's wire layer (`viser.infra._infra._message_producer`), read from viser
1.1.1; `install()` replaces it only when the function it replaces has the signature it was read from,
and says so otherwise (then every viewer encodes its own frames, as before).
"""

from __future__ import annotations

import asyncio
import contextlib
import contextvars
import inspect
import sys
import time
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import msgspec
import viser
import zstandard
from viser.infra import _infra
from viser.infra._async_message_buffer import AsyncMessageBuffer

#: Encoded windows kept (a viewer more than this many windows behind encodes its own).
KEPT = 32
_PARAMETERS = ["websocket", "buffer", "client_id", "backlog_done_message"]
#: The client whose producer runs in this task (FirstServed tells its waiters apart by it).
_CLIENT: contextvars.ContextVar[int | None] = contextvars.ContextVar("mm_lab_client", default=None)


class SharedWindows:
    """The last KEPT encoded windows of one buffer: (first id, last id) -> (the messages, the bytes)."""

    def __init__(self) -> None:
        self._windows: OrderedDict[tuple[int, int], tuple[tuple[int, ...], bytes]] = OrderedDict()
        self.encoded = 0  #: windows encoded
        self.shared = 0  #: windows sent from a copy another viewer encoded

    def frame(self, span: tuple[int, int], messages: Sequence[Any], zstd: zstandard.ZstdCompressor) -> bytes:
        """The bytes of the window `messages` (ids `span`), encoded now unless the same window was."""
        identity = tuple(id(m) for m in messages)
        kept = self._windows.get(span)
        if kept is not None and kept[0] == identity:
            self.shared += 1
            return kept[1]
        data = encode_window(messages, zstd)
        self.encoded += 1
        self._windows[span] = (identity, data)
        self._windows.move_to_end(span)
        while len(self._windows) > KEPT:
            self._windows.popitem(last=False)
        return data


def encode_window(messages: Sequence[Any], zstd: zstandard.ZstdCompressor) -> bytes:
    """One window in viser's wire format (`viser.infra._infra._message_producer`'s layout)."""
    binary_buffers: list[memoryview] = []
    serialized = tuple(message.as_serializable_dict(binary_buffers) for message in messages)
    inner = msgspec.msgpack.encode(
        {
            "messages": serialized,
            "timestampSec": time.perf_counter(),
            "binaryBufferLengths": tuple(b.nbytes for b in binary_buffers),
        }
    )
    compressed = zstd.compress(inner)
    sizes = [len(inner).to_bytes(8, "little"), len(compressed).to_bytes(8, "little")]
    parts: list[bytes | memoryview] = [*sizes, compressed]
    _infra._append_aligned_buffers(parts, binary_buffers, 16 + len(compressed))
    return b"".join(parts)


def server_windows(server: viser.ViserServer) -> SharedWindows | None:
    """The shared windows of a server's scene (what tests and benchmarks count), once a viewer was sent one."""
    return getattr(server_buffer(server), "mm_lab_windows", None)


def windows_of(buffer: AsyncMessageBuffer) -> SharedWindows | None:
    """The shared windows of a server-scope buffer (None for a client's own buffer: nothing to share)."""
    if not buffer.persistent_messages:
        return None
    windows = getattr(buffer, "mm_lab_windows", None)
    if windows is None:  # kept on the buffer: they go when its server goes
        windows = SharedWindows()
        buffer.mm_lab_windows = windows  # type: ignore[attr-defined]
    return windows


async def shared_producer(
    websocket: Any, buffer: AsyncMessageBuffer, client_id: int, backlog_done_message: Any = None
) -> None:
    """viser's producer loop, with the encoding of server-scope windows shared between viewers."""
    _CLIENT.set(client_id)  # this task's context, and the flush waits its generator starts
    windows = windows_of(buffer)
    generator = buffer.window_generator(client_id, backlog_done_message=backlog_done_message)
    zstd = zstandard.ZstdCompressor(level=1)
    cursor = -1  #: the last message id this viewer was sent
    try:
        while not buffer.done:
            try:
                outgoing = await generator.__anext__()
            except StopAsyncIteration:
                break
            last = buffer.generator_cursors.get(client_id, cursor)
            span = (cursor, last)
            data = encode_window(outgoing, zstd) if windows is None else windows.frame(span, outgoing, zstd)
            cursor = last
            await websocket.send(data)
    finally:
        await generator.aclose()  # its finally (the GC cursor) now, not at a later collection


def install() -> bool:
    """Have viser send server-scope windows through `shared_producer` (False: left as it was, said why)."""
    original = _infra._message_producer
    if original is shared_producer:
        return True
    if list(inspect.signature(original).parameters) != _PARAMETERS:
        print(
            "mm-lab: this viser's wire layer is not the one mm-lab was written for; every viewer "
            "encodes its own frames (presenter mode holds fewer viewers)",
            file=sys.stderr,
        )
        return False
    _infra._message_producer = shared_producer
    return True


class FirstServed(asyncio.Event):
    """An asyncio.Event that wakes the waiting producers of the clients in `first` before the others.

    Every viewer's producer of the shared scene waits on the same two events of the server's buffer,
    and asyncio wakes waiters in the order they began to wait: in a full room the teacher's frame
    went out anywhere in the burst (at 120 viewers a median 19 ms after the round, the event loop
    sending to everyone before it; benchmarks/bench_presenter.py). The teacher's goes first.
    viser also sets these events from other threads (`AsyncMessageBuffer.push`, under its buffer
    lock), as it does asyncio's own: `first` is a plain attribute (the render loop writes it), and
    a waiter that went away meanwhile never stops the others being woken.
    """

    def __init__(self) -> None:
        super().__init__()
        self.first: frozenset[int] = frozenset()  #: the drivers' client ids (set each render round)
        self._waiting: dict[asyncio.Future[bool], int | None] = {}  #: what wait() parks, in order

    async def wait(self) -> Literal[True]:
        """Until set (as asyncio.Event.wait)."""
        if self.is_set():
            return True
        future: asyncio.Future[bool] = asyncio.get_running_loop().create_future()
        self._waiting[future] = _CLIENT.get()
        try:
            if not self.is_set():  # set by another thread before this one was parked: not woken
                await future
            return True
        finally:
            del self._waiting[future]

    def set(self) -> None:
        """Set, and wake the first-served clients' waiters, then the others'."""
        if self.is_set():
            return
        super().set()  # the flag (its own waiters: none, wait() parks here)
        waiting, first = list(self._waiting.items()), self.first
        _wake([f for f, client in waiting if client in first] + [f for f, client in waiting if client not in first])

    def wake_first(self) -> None:
        """Wake only the first-served clients' waiters (the flag stays as it is): a flush for the teacher."""
        first = self.first
        _wake([f for f, client in list(self._waiting.items()) if client in first])


def _wake(futures: list[asyncio.Future[bool]]) -> None:
    for future in futures:
        with contextlib.suppress(asyncio.InvalidStateError):  # cancelled meanwhile (its client left)
            if not future.done():
                future.set_result(True)


def serve_first(server: viser.ViserServer) -> None:
    """Have the shared scene's frames reach the drivers (`set_first`) before the rest of a room."""
    buffer = server_buffer(server)
    old = (buffer.message_event, buffer.flush_event)
    buffer.message_event, buffer.flush_event = FirstServed(), FirstServed()
    for event in old:  # a producer already parked on the old ones wakes and parks on the new
        with contextlib.suppress(RuntimeError):
            buffer.event_loop.call_soon_threadsafe(event.set)


def set_first(server: viser.ViserServer, clients: frozenset[int]) -> bool:
    """Who is served first from now on; False: this server's buffer serves in asyncio's order."""
    buffer = server_buffer(server)
    events = (buffer.message_event, buffer.flush_event)
    for event in events:
        if isinstance(event, FirstServed):
            event.first = clients
    return all(isinstance(event, FirstServed) for event in events)


def server_buffer(server: viser.ViserServer) -> AsyncMessageBuffer:
    """The server-scope ("broadcast") buffer: the shared scene's messages."""
    return server._websock_server._broadcast_buffer


def client_buffer(client: viser.ClientHandle) -> AsyncMessageBuffer:
    """A client's own buffer: its camera and panel."""
    return client._websock_connection.get_message_buffer()


@dataclass(frozen=True)
class RoundBuffers:
    """The buffers a render round writes to, woken at its end in this order; `prompt`'s are sent at once.

    viser's producer waits window_duration_sec (1/60 s) after each window to gather more; a round is
    one window already, and for the teacher's page that wait held the frame of a drag up to 17 ms.
    The other viewers keep viser's wait: their sends stay spread out, not one burst.
    """

    buffers: Sequence[AsyncMessageBuffer] = ()
    prompt: Sequence[AsyncMessageBuffer] = ()


@contextlib.contextmanager
def one_wake(round_buffers: RoundBuffers) -> Iterator[None]:
    """Hold what is queued in the round's buffers meanwhile, then wake viser's event loop once for all.

    Each message queued outside an atomic block wakes the event loop (a write to its self-pipe, and
    the GIL handed over), and a render round queues a camera move and panel updates for every
    viewer: one wake per message was a fifth of the server's time at 60 viewers.
    """
    buffers = round_buffers.buffers
    for buffer in buffers:
        buffer.atomic_start()
    try:
        yield
    finally:
        ready = []
        for buffer in buffers:
            with buffer.buffer_lock:
                buffer.atomic_counter -= 1
                if buffer.atomic_counter == 0:
                    ready.append(buffer)
        if ready:
            woken = {id(b) for b in ready}  # by identity: a buffer is a dataclass, == compares its contents
            prompt = [b for b in round_buffers.prompt if id(b) in woken]
            with contextlib.suppress(RuntimeError):  # the event loop closed (the server stopped)
                ready[0].event_loop.call_soon_threadsafe(_set_all, ready, prompt)


def _set_all(buffers: list[AsyncMessageBuffer], prompt: list[AsyncMessageBuffer]) -> None:
    for buffer in buffers:
        buffer.message_event.set()
    for buffer in prompt:
        flush = buffer.flush_event
        if isinstance(flush, FirstServed):
            flush.wake_first()  # the server's buffer: only the teacher's producer skips the wait
        else:
            flush.set()
