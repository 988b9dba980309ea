"""Between the lab's processes: requests and replies over an authenticated socket on 127.0.0.1.

Each lab process serves its room (app.ui.hall.room) at a `PeerDesk`: a
`multiprocessing.connection.Listener` bound to 127.0.0.1 with the key the first process drew for
this run (`new_key`), so only the lab's own processes can connect. A request is a tuple of plain
values, an operation of `ROOM_OPERATIONS` and its arguments; the desk calls that operation on the
room by name and nothing else. A `PeerLink` is one process's line to another's desk: a call that
fails or takes longer than its timeout raises `PeerError` and the next call connects again.
"""

from __future__ import annotations

import contextlib
import secrets
import threading
import traceback
from collections.abc import Callable
from multiprocessing import AuthenticationError
from multiprocessing.connection import Client, Connection, Listener
from typing import Any

from app.ui.modes.class_seats import RoomError

#: What one process may ask of another's room.
ROOM_OPERATIONS = ("seats", "waiting", "rows", "ever", "samples", "lead", "tell", "frame", "runs")
#: Seconds a call waits for its reply unless told otherwise.
CALL_TIMEOUT = 3.0


class PeerError(RoomError):
    """Another lab process did not answer (it stopped, or is too busy)."""


def new_key() -> bytes:
    """The key this run's processes share (random, never printed)."""
    return secrets.token_bytes(32)


class PeerDesk:
    """Serves `room`'s operations to the other lab processes, one thread per connected process."""

    def __init__(self, room: Any, key: bytes) -> None:
        self.room = room
        self._listener = Listener(("127.0.0.1", 0), authkey=key)
        self.address: tuple[str, int] = self._listener.address  # type: ignore[assignment]
        self._closed = threading.Event()
        self.errors = 0  #: requests that raised (each answered with its error)
        self._thread = threading.Thread(target=self._accept, name="mm-lab-peer-desk", daemon=True)

    def start(self) -> PeerDesk:
        """Start answering."""
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop answering (the connections' threads end with their sockets)."""
        self._closed.set()
        with contextlib.suppress(OSError):
            self._listener.close()

    def _accept(self) -> None:
        while not self._closed.is_set():
            try:
                conn = self._listener.accept()
            except (OSError, EOFError):
                if self._closed.is_set():
                    return
                continue
            except Exception:  # a caller without the key (AuthenticationError), or a broken handshake
                continue
            threading.Thread(target=self._serve, args=(conn,), name="mm-lab-peer", daemon=True).start()

    def _serve(self, conn: Connection) -> None:
        with conn:
            while not self._closed.is_set():
                try:
                    request = conn.recv()
                except (EOFError, OSError):
                    return
                conn.send(self.answer(request))

    def answer(self, request: object) -> tuple[bool, Any]:
        """(True, the operation's result) or (False, what went wrong)."""
        if not (isinstance(request, tuple) and request and request[0] in ROOM_OPERATIONS):
            return False, "not a room operation"
        try:
            return True, getattr(self.room, request[0])(*request[1:])
        except Exception as exc:  # a failed request must not stop the desk
            self.errors += 1
            if self.errors <= 3:
                traceback.print_exc()
            return False, f"{type(exc).__name__}: {exc}"


class PeerLink:
    """One process's line to another's desk; thread-safe (calls take turns)."""

    def __init__(self, address: tuple[str, int], key: bytes, connect: Callable[..., Connection] = Client) -> None:
        self.address, self._key, self._connect = address, key, connect
        self._lock = threading.Lock()
        self._conn: Connection | None = None

    def call(self, operation: str, *args: Any, timeout: float = CALL_TIMEOUT) -> Any:
        """The result of `operation(*args)` on the other process's room; PeerError if it does not answer."""
        if operation not in ROOM_OPERATIONS:
            raise ValueError(f"not a room operation: {operation!r}")
        with self._lock:
            try:
                conn = self._conn or self._connect(self.address, authkey=self._key)
                self._conn = conn
                conn.send((operation, *args))
                if not conn.poll(timeout):
                    raise PeerError(f"lab process at port {self.address[1]}: no answer in {timeout:g} s")
                ok, value = conn.recv()
            except (OSError, EOFError, AuthenticationError, PeerError) as exc:
                self._drop()
                raise exc if isinstance(exc, PeerError) else PeerError(f"lab process: {exc}") from exc
        if not ok:
            raise PeerError(f"lab process: {value}")
        return value

    def close(self) -> None:
        """Hang up."""
        with self._lock:
            self._drop()

    def _drop(self) -> None:
        if self._conn is not None:
            with contextlib.suppress(OSError):
                self._conn.close()
            self._conn = None
