"""The door: a page opened at the lab's one URL is sent on to the lab process with the fewest seats.

`mm-lab serve --lab --processes N` serves the lab from N processes on N ports (app.ui.hall.siblings).
Students open one URL, the first process's. There a browser's request for the page itself (`/`,
any query) is answered `307 Temporary Redirect` to the same path and query on the port of the
process with the fewest seats, counting the browsers sent there in the last PENDING_SECONDS; from
then on that browser's assets, websocket and every reload go to that process, so the seat token
(app.ui.page.seat_token, kept per origin) stays with the process that issued it. Websocket
upgrades and every other path are served where they arrive.

viser builds its HTTP handler inside its server thread; the door is put in front of it by wrapping
`websockets.asyncio.server.serve` (what viser 1.1.1 calls) while one server starts (`serving`).
Only what the door itself checked goes into the Location header: a host name of letters, digits,
dots, dashes or a bracketed IPv6 literal, and a query of plain URL characters.
"""

from __future__ import annotations

import contextlib
import http
import re
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import websockets.asyncio.server as ws_server

#: A browser sent to a process counts as one of its seats for this long [s] (its page is loading).
PENDING_SECONDS = 8.0
#: What a Host header's name may be to be sent back in a redirect.
_HOST = re.compile(r"^(?:[A-Za-z0-9.-]{1,253}|\[[0-9A-Fa-f:.]{2,45}\])$")
#: What a query may hold to be carried over (RFC 3986 query characters, no spaces or quotes).
_QUERY = re.compile(r"^[A-Za-z0-9\-._~!$&'()*+,;=:@/?%]{0,2000}$")
#: The paths that are the page itself.
PAGE_PATHS = ("/", "/index.html")


class Door:
    """Sends a page request on to the least-seated process: `ports[k]` is process k's (0: this one's)."""

    def __init__(self, ports: Sequence[int], seats: Callable[[], Sequence[float]]) -> None:
        self._seats = seats  #: seats of each process now (inf: not answering)
        self._lock = threading.Lock()
        self._sent: list[tuple[float, int]] = []  #: (when, process) of recent redirects
        self.set_ports(ports)

    def set_ports(self, ports: Sequence[int]) -> None:
        """Every process's web port, this one's first (one port: everyone is served here)."""
        with self._lock:
            self.ports = list(ports)
            self.sent = [0] * len(self.ports)  #: browsers sent to each process so far (tests, the bench)
            self._sent = []

    def choose(self, now: float | None = None) -> int:
        """The process the next browser goes to: fewest seats plus browsers on their way; ties: the first."""
        now = time.monotonic() if now is None else now
        seats = list(self._seats())
        with self._lock:
            self._sent = [(t, k) for t, k in self._sent if now - t < PENDING_SECONDS]
            load = [float(s) for s in seats] + [0.0] * (len(self.ports) - len(seats))
            for _, k in self._sent:
                load[k] += 1.0
            k = min(range(len(self.ports)), key=lambda i: (load[i], i))
            self._sent.append((now, k))
            self.sent[k] += 1
        return k

    def location(self, host_header: str | None, target: str) -> str | None:
        """Where a request for `target` (path?query) with this Host header goes, or None: served here."""
        path, _, query = target.partition("?")
        if path not in PAGE_PATHS or not host_header or len(self.ports) < 2:
            return None
        name = _host_name(host_header)
        if name is None:
            return None
        k = self.choose()
        if k == 0:
            return None
        tail = f"?{query}" if query and _QUERY.match(query) else ""
        return f"http://{name}:{self.ports[k]}{path}{tail}"

    def wrap(self, inner: Callable[[Any, Any], Any]) -> Callable[[Any, Any], Any]:
        """viser's HTTP handler behind the door."""

        def process_request(connection: Any, request: Any) -> Any:
            try:
                upgrade, host = request.headers.get("Upgrade", ""), request.headers.get("Host")
            except LookupError:  # a header given twice: served here, as viser would
                return inner(connection, request)
            if upgrade.lower() != "websocket":
                where = self.location(host, request.path)
                if where is not None:
                    response = connection.respond(http.HTTPStatus.TEMPORARY_REDIRECT, "")
                    response.headers["Location"] = where
                    response.headers["Cache-Control"] = "no-store"
                    return response
            return inner(connection, request)

        return process_request


def _host_name(header: str) -> str | None:
    """The name part of a Host header ('h:8080' -> 'h', '[::1]:8080' -> '[::1]'), if it looks like one."""
    name = header.strip()
    if name.startswith("["):
        end = name.find("]")
        name = name[: end + 1] if end > 0 else ""
    elif name.count(":") == 1:
        name = name.split(":", 1)[0]
    return name if _HOST.match(name) else None


_original = ws_server.serve
_install_lock = threading.Lock()


def _serve(*args: Any, process_request: Any = None, **kwargs: Any) -> Any:
    """`websockets.asyncio.server.serve`, with the door of the server starting in this block in front."""
    door: Door | None = getattr(_CURRENT, "door", None)
    if door is not None and process_request is not None:
        process_request = door.wrap(process_request)
    return _original(*args, process_request=process_request, **kwargs)


class _Current:
    door: Door | None = None


_CURRENT = _Current()


@contextlib.contextmanager
def serving(door: Door | None) -> Iterator[None]:
    """Put `door` in front of the viser server constructed in this block (None: nothing changes)."""
    if door is None:
        yield
        return
    with _install_lock:  # one server starts at a time behind a door
        ws_server.serve = _serve  # type: ignore[misc,assignment]
        _CURRENT.door = door
        try:
            yield
        finally:
            _CURRENT.door = None
            ws_server.serve = _original  # type: ignore[misc]
