"""Presenter mode's lock: who may change the shared simulation, and the teacher's passcode.

Pure logic (no viser), so it is tested without a browser. The passcode is compared in constant
time and wrong guesses are rate-limited, per browser and overall, so a class of curious students
cannot script their way in; what a browser typed is never echoed into the page.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
import threading
import time
from collections import deque
from dataclasses import dataclass

from app.errors import ConfigError

#: The three ways to serve: one shared simulation anyone may drive, one shared simulation only the
#: unlocked teacher drives, one simulation per browser.
MODES: tuple[str, ...] = ("open", "presenter", "lab")
#: Generated passcodes: this many decimal digits (easy to read out and type).
PASSCODE_DIGITS = 6
#: Longest passcode accepted (and longest text the unlock box reads) [characters].
PASSCODE_MAX = 64
#: After this many wrong guesses from one browser, it waits COOLDOWN seconds before the next.
TRIES_PER_CLIENT, COOLDOWN = 3, 10.0
#: At most this many wrong guesses per minute from all browsers together.
TRIES_PER_MINUTE = 20


def is_loopback(host: str) -> bool:
    """Whether `host` is reachable from this machine only (127.0.0.1, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def default_mode(host: str) -> str:
    """'open' on a loopback address (only you can connect), 'presenter' anywhere else."""
    return "open" if is_loopback(host) else "presenter"


def make_passcode() -> str:
    """A fresh random passcode of PASSCODE_DIGITS digits."""
    return f"{secrets.randbelow(10**PASSCODE_DIGITS):0{PASSCODE_DIGITS}d}"


def check_passcode(passcode: str) -> str:
    """A passcode chosen on the command line: 4 to PASSCODE_MAX printable characters, no spaces."""
    if not 4 <= len(passcode) <= PASSCODE_MAX or not passcode.isprintable() or any(c.isspace() for c in passcode):
        raise ConfigError(f"--passcode must be 4 to {PASSCODE_MAX} printable characters without spaces")
    return passcode


@dataclass(frozen=True)
class Attempt:
    """The outcome of an unlock attempt: granted, and what to tell that browser."""

    granted: bool
    message: str


class PasscodeLock:
    """Checks unlock attempts against the passcode, with rate limits; thread-safe."""

    def __init__(self, passcode: str) -> None:
        self.passcode = check_passcode(passcode)
        self._lock = threading.Lock()
        self._wrong: dict[int, tuple[int, float]] = {}  #: client id -> (wrong tries in a row, last try time)
        self._recent: deque[float] = deque()  #: times of the last wrong tries (all clients)

    def attempt(self, client_id: int, typed: object, now: float | None = None) -> Attempt:
        """Try to unlock browser `client_id` with the text it typed."""
        now = time.monotonic() if now is None else now
        with self._lock:
            while self._recent and now - self._recent[0] > 60.0:
                self._recent.popleft()
            count, last = self._wrong.get(client_id, (0, -1e9))
            if count >= TRIES_PER_CLIENT and now - last < COOLDOWN:
                return Attempt(False, f"too many wrong passcodes: wait {COOLDOWN - (now - last):.0f} s")
            if len(self._recent) >= TRIES_PER_MINUTE:
                return Attempt(False, "too many wrong passcodes in the last minute: wait a little")
            text = typed.strip() if isinstance(typed, str) else ""
            good = 0 < len(text) <= PASSCODE_MAX and hmac.compare_digest(text.encode(), self.passcode.encode())
            if good:
                self._wrong.pop(client_id, None)
                return Attempt(True, "unlocked: you have the controls; everyone watching sees your changes")
            self._wrong[client_id] = (count + 1 if count < TRIES_PER_CLIENT else 1, now)
            self._recent.append(now)
            return Attempt(False, "wrong passcode (it is printed in the terminal that runs mm-lab serve)")

    def forget(self, client_id: int) -> None:
        """A browser left: drop its count of wrong tries."""
        with self._lock:
            self._wrong.pop(client_id, None)
