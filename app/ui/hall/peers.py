"""Between the lab's processes: requests and replies over an authenticated socket on 127.0.0.1.

Each lab process serves its room (app.ui.hall.room) at a `PeerDesk` bound to 127.0.0.1; a
connection is served only once it proved it holds the key the first process drew for this run
(`new_key`; `multiprocessing.connection`'s HMAC challenge, both ways), so only the lab's own
processes can ask. A request is a tuple of plain values, an operation of `ROOM_OPERATIONS` and its
arguments; the desk calls that operation on the room by name and nothing else.

Nothing here may hang a caller: a `PeerLink` connects, proves its key and waits for each reply
within its timeout (kernel socket timeouts, so a peer that accepts and then says nothing cannot
hold it), waits at most that long for its turn, and `close` wakes a call in progress. The desk
runs each connection's handshake in that connection's own thread, so a silent connection holds
only itself.
"""

from __future__ import annotations

import contextlib
import secrets
import socket
import struct
import threading
import traceback
from multiprocessing import AuthenticationError
from multiprocessing.connection import Connection, answer_challenge, deliver_challenge
from typing import Any

from app.ui.modes.class_seats import RoomError

#: What one process may ask of another's room.
ROOM_OPERATIONS = ("seats", "summary", "ever", "lead", "tell", "frame", "runs")
#: Seconds a call waits for its reply (and a connection for its handshake) unless told otherwise.
CALL_TIMEOUT = 3.0
#: Connections a desk serves at once (each process holds a few: the door's, the class view's, a spotlight's).
MAX_CONNECTIONS = 64


class PeerError(RoomError):
    """Another lab process did not answer (it stopped, or is too busy)."""


def new_key() -> bytes:
    """The key this run's processes share (random, never printed)."""
    return secrets.token_bytes(32)


def _time_limits(sock: socket.socket, seconds: float | None) -> None:
    """Kernel send and receive timeouts on a blocking socket (None: none): `Connection` reads the raw fd."""
    usec = 0 if seconds is None else max(1, int(seconds * 1e6))
    value = struct.pack("ll", usec // 1_000_000, usec % 1_000_000)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, value)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO, value)


class PeerDesk:
    """Serves `room`'s operations to the other lab processes, one thread per connection."""

    def __init__(self, room: Any, key: bytes) -> None:
        self.room, self._key = room, key
        self._server = socket.create_server(("127.0.0.1", 0))
        self.address: tuple[str, int] = self._server.getsockname()[:2]
        self._closed = threading.Event()
        self._live: set[socket.socket] = set()
        self._lock = threading.Lock()
        self.errors = 0  #: requests that raised (each answered with its error)
        self.refused = 0  #: connections that did not prove the key
        self._thread = threading.Thread(target=self._accept, name="mm-lab-peer-desk", daemon=True)

    def start(self) -> PeerDesk:
        """Start answering."""
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop answering: the listening socket and every connection are shut, which wakes their threads."""
        self._closed.set()
        with self._lock:
            live, self._live = list(self._live), set()
        for sock in [self._server, *live]:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
            with contextlib.suppress(OSError):
                sock.close()

    def _accept(self) -> None:
        while not self._closed.is_set():
            try:
                sock, _ = self._server.accept()
            except OSError:
                if self._closed.is_set():
                    return
                continue
            with self._lock:
                full = len(self._live) >= MAX_CONNECTIONS
                if not full:
                    self._live.add(sock)
            if full:
                sock.close()
                continue
            threading.Thread(target=self._serve, args=(sock,), name="mm-lab-peer", daemon=True).start()

    def _serve(self, sock: socket.socket) -> None:
        try:
            sock.setblocking(True)
            _time_limits(sock, CALL_TIMEOUT)  # the handshake, and every reply sent, within the limit
            conn = Connection(sock.detach())
            try:
                deliver_challenge(conn, self._key)
                answer_challenge(conn, self._key)
            except (AuthenticationError, OSError, EOFError):
                self.refused += 1
                conn.close()
                return
            with conn:
                self._loop(conn)
        finally:
            with self._lock:
                self._live.discard(sock)

    def _loop(self, conn: Connection) -> None:
        while not self._closed.is_set():
            try:
                if not conn.poll(1.0):  # requests may be far apart: wait in steps, see close()
                    continue
                request = conn.recv()
            except (EOFError, OSError):
                return
            try:
                conn.send(self.answer(request))
            except (OSError, ValueError):  # the caller gave up (timed out) or the answer cannot be sent
                return
            except Exception as exc:  # e.g. a result that cannot be pickled: say so, keep the connection
                with contextlib.suppress(OSError):
                    conn.send((False, f"{type(exc).__name__}: {exc}"))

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
    """One process's line to another's desk; thread-safe (calls take turns, each bounded by its timeout)."""

    def __init__(self, address: tuple[str, int], key: bytes) -> None:
        self.address, self._key = address, key
        self._lock = threading.Lock()
        self._conn: Connection | None = None
        self._sock: socket.socket | None = None  #: a duplicate of the connection's socket, to shut it from close()
        self._closed = False

    def call(self, operation: str, *args: Any, timeout: float = CALL_TIMEOUT, wait: float | None = None) -> Any:
        """The result of `operation(*args)` on the other process's room; PeerError if it does not answer in
        `timeout` seconds, or if another call holds the line longer than `wait` (default: `timeout`)."""
        if operation not in ROOM_OPERATIONS:
            raise ValueError(f"not a room operation: {operation!r}")
        turn = timeout if wait is None else wait
        if not self._lock.acquire(timeout=turn):
            raise PeerError(f"lab process at {self.address[1]}: its line busy for {turn:g} s")
        try:
            if self._closed:
                raise PeerError("lab process link closed")
            try:
                conn = self._conn or self._connect(timeout)
                assert self._sock is not None
                _time_limits(self._sock, timeout)
                conn.send((operation, *args))
                if not conn.poll(timeout):
                    raise PeerError(f"lab process at {self.address[1]}: no answer in {timeout:g} s")
                ok, value = conn.recv()
            except (OSError, EOFError, AuthenticationError, PeerError) as exc:
                self._drop()
                raise exc if isinstance(exc, PeerError) else PeerError(f"lab process: {exc!r}") from exc
        finally:
            self._lock.release()
        if not ok:
            raise PeerError(f"lab process: {value}")
        return value

    def _connect(self, timeout: float) -> Connection:
        sock = socket.create_connection(self.address, timeout=timeout)
        sock.setblocking(True)
        _time_limits(sock, timeout)
        self._sock = sock.dup()
        conn = Connection(sock.detach())
        self._conn = conn
        answer_challenge(conn, self._key)
        deliver_challenge(conn, self._key)
        return conn

    def close(self) -> None:
        """Hang up, at once: a call in progress is woken (it raises PeerError), later calls raise too."""
        self._closed = True
        sock = self._sock
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
        if self._lock.acquire(timeout=1.0):  # the woken call has let go
            try:
                self._drop()
            finally:
                self._lock.release()

    def _drop(self) -> None:
        conn, sock, self._conn, self._sock = self._conn, self._sock, None, None
        if conn is not None:
            with contextlib.suppress(OSError):
                conn.close()
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.close()
