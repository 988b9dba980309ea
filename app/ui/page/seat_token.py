"""Seat tokens: how a reloaded page gets its own run back (lab mode) or is known again (open mode).

The server gives each page it hears from a token (`secrets.token_urlsafe`, 32 characters) in a
tiny constant script that stores it in the tab's sessionStorage (kept across reloads of that tab,
never shared with another tab). The page script (`app.ui.page.page_script`) reports the stored token,
or none, before anything else; the token is plain data: it is only ever looked up in the server's
own table of tokens it issued, never used as a path, a name or code.

Lab mode holds a seat whose browser left for `HOLD_SECONDS` (its simulation waits, paused by the
server, its settings, history and class-roll record kept); a page that reports that seat's token
in that time gets it back; after that the seat is freed. A token whose seat is connected (a second
tab that copied it) brings nothing: that page gets a seat and a token of its own.
"""

from __future__ import annotations

import secrets
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.ui.page.page_script import SEAT_KEY

#: How long lab mode holds the seat of a browser that left for it to come back (a reload) [s].
HOLD_SECONDS = 300.0
#: Token length: `secrets.token_urlsafe(24)` is 32 characters, 192 random bits.
TOKEN_BYTES = 24


def new_token() -> str:
    """A fresh, unguessable seat token (URL-safe characters only)."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def keep_token_html(token: str) -> str:
    """The HTML widget that stores `token` (one the server made) in the tab's sessionStorage."""
    if not token or any(not (ch.isascii() and (ch.isalnum() or ch in "-_")) for ch in token):
        raise ValueError("not a token made by new_token()")
    js = f"try {{ window.sessionStorage.setItem('{SEAT_KEY}', '{token}'); }} catch (e) {{}}"
    return f'<img src="data:," alt="" style="display:none" onerror="{js}">'


@dataclass
class Held:
    """A seat whose browser left: what comes back with its token."""

    session: Any  #: app.ui.session.Session, detached from its page, its simulation waiting
    record: Any  #: its app.ui.modes.class_roll.SeatRecord (number and name)
    timer: threading.Timer | None = field(default=None, repr=False)


class SeatHolds:
    """Seats held for their browser to come back, by token; each freed by `on_expire` after `seconds`."""

    def __init__(self, seconds: float, on_expire: Callable[[Held], None]) -> None:
        self.seconds = seconds
        self._on_expire = on_expire
        self._lock = threading.Lock()
        self._held: dict[str, Held] = {}

    def __len__(self) -> int:
        return len(self._held)

    def hold(self, token: str, held: Held) -> None:
        """Keep `held` under `token` for `seconds`."""
        timer = threading.Timer(self.seconds, self._expire, (token, held))
        timer.daemon = True
        held.timer = timer
        with self._lock:
            self._held[token] = held
        timer.start()

    def claim(self, token: str) -> Held | None:
        """The seat held under `token`, taken out of the holds; None for any other string."""
        if not token:
            return None
        with self._lock:
            held = self._held.pop(token, None)
        if held is not None and held.timer is not None:
            held.timer.cancel()
        return held

    def _expire(self, token: str, held: Held) -> None:
        with self._lock:
            if self._held.get(token) is not held:
                return  # claimed meanwhile
            del self._held[token]
        self._on_expire(held)

    def release_all(self) -> list[Held]:
        """Every seat still held, out of the holds (the server stops)."""
        with self._lock:
            held, self._held = list(self._held.values()), {}
        for h in held:
            if h.timer is not None:
                h.timer.cancel()
        return held
