"""Fair shares: what one browser's input may cost the server (docs: classroom rule 4).

Every lab simulation is stepped by one Pacer thread in one interpreter, so a browser that forges
5000 *Step 0.1 s* clicks in a tenth of a second would, unchecked, have the Pacer integrate 500 s
of simulated time in one round and freeze every other student's clock (measured on main: 9.6 s at
0.06x real time). Each browser gets a token bucket per kind of costly input (an `Allowance`);
what its bucket cannot pay is refused with a notice to that browser, and everyone else carries on.
The buckets are keyed by the browser (viser's client id), so in open mode, where every browser
shares one panel, one browser's flood does not use up the others' share either.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: Browsers whose buckets are kept per session (the oldest is forgotten first: a full bucket again).
MAX_BROWSERS = 256
#: A browser is told of its refused inputs at most this often through `FairShare.on_refused` [s].
TELL_GAP = 8.0


@dataclass(frozen=True)
class Allowance:
    """How much of one kind of input a browser may spend: `burst` units at once, `rate` units per second after."""

    kind: str
    burst: float
    rate: float  #: [units / s]
    refusal: str  #: the notice a refused input gets


#: Simulated time added by *Step* and → [s]: a paused run stepped by hand may cost what a run at
#: real time costs (1 s of simulated time per second), after a burst of ten clicks.
STEP = Allowance(
    "step",
    burst=1.0,
    rate=1.0,
    refusal="too many steps at once: stepping is held to real time (1 s of simulated time per second); "
    "press Play to run, or step more slowly",
)
#: Keys and timeline moves [inputs]: more than a held key repeats (~30 per second) or a drag sends.
INPUT = Allowance(
    "input",
    burst=60.0,
    rate=30.0,
    refusal="too many keys or timeline moves at once: some were ignored (at most 30 per second)",
)
#: Links opened (each restarts the run from its settings) [links].
LINK = Allowance(
    "link",
    burst=5.0,
    rate=0.5,
    refusal="too many links opened at once: this one was ignored (at most one every 2 s)",
)
#: Server time spent preparing downloads [s of wall time, charged as measured]: a burst of ~3
#: pages, then a fifth of a core.
EXPORT = Allowance(
    "export",
    burst=10.0,
    rate=0.2,
    refusal="too many downloads: wait a few seconds before the next one (downloads may use a fifth of the server)",
)


class Bucket:
    """A token bucket: `level` units, refilled at the allowance's rate up to its burst."""

    def __init__(self, allowance: Allowance, now: float) -> None:
        self.allowance = allowance
        self.level = allowance.burst
        self._stamp = now

    def refill(self, now: float) -> float:
        """The level after refilling up to `now`."""
        a = self.allowance
        self.level = min(a.burst, self.level + max(0.0, now - self._stamp) * a.rate)
        self._stamp = now
        return self.level

    def spend(self, cost: float, now: float) -> bool:
        """Pay `cost` if the bucket holds it (a cost of 0 only asks that it is not empty)."""
        level = self.refill(now)
        if level <= 0.0 or level < cost:
            return False
        self.level = level - cost
        return True

    def charge(self, cost: float, now: float) -> None:
        """Pay `cost` whatever the level (a cost known only afterwards; the level may go negative)."""
        self.level = self.refill(now) - cost


def browser_id(client: Any) -> int:
    """The browser's viser client id (-1: the server itself, or unknown)."""
    cid = getattr(client, "client_id", -1)
    return cid if isinstance(cid, int) else -1


class FairShare:
    """Every browser's buckets on one session; thread-safe."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._lock = threading.Lock()
        self._buckets: OrderedDict[tuple[int, str], Bucket] = OrderedDict()
        self._told: OrderedDict[int, float] = OrderedDict()  #: browser -> when `on_refused` last told it
        self.refused = 0  #: inputs refused so far (all browsers)
        #: Also told (browser, allowance) of a refusal, at most every TELL_GAP s per browser: open mode's
        #: one panel is every browser's, so the one that floods gets a notification of its own.
        self.on_refused: Callable[[Any, Allowance], None] | None = None

    def _bucket(self, client: Any, allowance: Allowance, now: float) -> Bucket:
        key = (browser_id(client), allowance.kind)
        bucket = self._buckets.get(key)
        if bucket is None:
            bucket = self._buckets[key] = Bucket(allowance, now)
            while len(self._buckets) > MAX_BROWSERS * 4:  # four allowances per browser
                self._buckets.popitem(last=False)
        self._buckets.move_to_end(key)
        return bucket

    def spend(self, client: Any, allowance: Allowance, cost: float = 1.0) -> bool:
        """Whether `client` may have this input now (and pay for it); False: refuse it."""
        with self._lock:
            now = self._clock()
            paid = self._bucket(client, allowance, now).spend(cost, now)
            self.refused += not paid
            tell = not paid and self.on_refused is not None and self._due(browser_id(client), now)
        if tell and self.on_refused is not None:
            self.on_refused(client, allowance)
        return paid

    def _due(self, who: int, now: float) -> bool:
        """Whether browser `who` may be told again (and note that it is)."""
        if now - self._told.get(who, -TELL_GAP) < TELL_GAP:
            return False
        self._told[who] = now
        self._told.move_to_end(who)
        while len(self._told) > MAX_BROWSERS:
            self._told.popitem(last=False)
        return True

    def charge(self, client: Any, allowance: Allowance, cost: float) -> None:
        """Charge `client` a cost measured after the fact (a download's wall time)."""
        with self._lock:
            now = self._clock()
            self._bucket(client, allowance, now).charge(cost, now)
