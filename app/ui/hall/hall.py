"""One lab process's place in a lab served by several (`mm-lab serve --lab --processes N`).

Process 0 is the one the command started: its port is the lab's one URL, its door
(app.ui.hall.door) sends each new page to the process with the fewest seats, and it starts the
others (app.ui.hall.siblings). Every process answers for its own seats at its desk
(app.ui.hall.peers) and reaches the others' as `RemoteRoom`s, so a teacher's class view in any of
them sees, leads and spotlights every seat. Seat numbers never collide: process k numbers its
seats k + 1, k + 1 + N, k + 1 + 2N, ...
"""

from __future__ import annotations

import atexit
import contextlib
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any
from urllib.parse import urlsplit, urlunsplit

from app.errors import MMLabError
from app.ui.hall.door import Door
from app.ui.hall.peers import PeerDesk, new_key
from app.ui.hall.room import LocalRoom, RemoteRoom
from app.ui.hall.siblings import START_SECONDS, Sibling, SiblingPlan, await_sibling, spawn_sibling

#: How often process 0 reads every process's seat count for its door [s].
COUNT_EVERY = 0.5
#: How often process 0 looks for a sibling that has exited [s].
WATCH_EVERY = 1.0
#: Waits between attempts to start an exited sibling again [s]: doubling up to the last.
RESTART_BACKOFF = (1.0, 60.0)


class Hall:
    """Process `index` of `count`: its desk, its lines to the others, and (process 0) the door and the siblings."""

    def __init__(self, index: int = 0, count: int = 1, key: bytes | None = None) -> None:
        if count < 1 or not 0 <= index < count:
            raise ValueError(f"process {index} of {count}")
        self.index, self.count = index, count
        self.key = key if key is not None else new_key()
        self.desk: PeerDesk | None = None
        self.local: LocalRoom | None = None
        self._rooms: list[RemoteRoom] = []
        self._door_port: int | None = None  #: process 0's web port: the lab's one URL (once linked)
        self.siblings: list[Sibling] = []
        self.counts: list[float] = [0.0] * count  #: seats of each process, as last read (inf: not answering)
        #: Process 0's door (the others serve whoever reaches them)
        self.door: Door | None = Door([0], lambda: self.counts) if index == 0 and count > 1 else None
        self._halt = threading.Event()
        self._plan: Callable[[int, int], SiblingPlan] | None = None  #: process 0: how siblings start
        self._port = 0  #: process 0's web port (once its siblings started)
        self._siblings_lock = threading.Lock()  #: a restart's swap against close()
        self.restarts = 0  #: siblings started again after they exited (tests, the terminal)

    @property
    def first_seat(self) -> int:
        return self.index + 1

    @property
    def address(self) -> tuple[str, int]:
        """Where this process's desk listens."""
        assert self.desk is not None, "open() first"
        return self.desk.address

    def open(self, mode: Any) -> None:
        """Answer for `mode`'s seats (its LabMode) from now on."""
        self.local = LocalRoom(mode)
        self.desk = PeerDesk(self.local, self.key).start()

    def start_siblings(self, port: int, plan: Callable[[int, int], SiblingPlan]) -> None:
        """Process 0, its web server bound at `port`: start the others (plan(k, port) is process k's) and link all."""
        spawned = [(k, *spawn_sibling(plan(k, port + k if port else 0))) for k in range(1, self.count)]
        deadline = time.monotonic() + START_SECONDS  # they start side by side
        try:
            for k, process, conn in spawned:
                self.siblings.append(await_sibling(k, process, conn, deadline))
        except BaseException:
            for _, process, _ in spawned:
                if process.is_alive():
                    process.terminate()
            self.close()
            raise
        # before multiprocessing's own exit handler, which would wait for them forever (they wait for us)
        atexit.register(self.close, 3.0)
        self._plan, self._port = plan, port
        self._link_all()
        if self.door is not None:
            threading.Thread(target=self._count, name="mm-lab-hall-count", daemon=True).start()
        threading.Thread(target=self._watch, name="mm-lab-hall-watch", daemon=True).start()

    def _link_all(self) -> None:
        """Process 0: tell every process where every desk is, and the door every port."""
        table = [(self._port, self.address)] + [(s.port, s.address) for s in self.siblings]
        for s in self.siblings:
            with contextlib.suppress(OSError, ValueError):  # one that died meanwhile is restarted next
                s.conn.send(("peers", table))
        self.connect(table)
        if self.door is not None:
            self.door.set_ports([p for p, _ in table])

    def connect(self, table: Sequence[tuple[int, tuple[str, int]]]) -> None:
        """Lines to every other process's desk: table[k] = (its web port, its desk's address)."""
        self._door_port = int(table[0][0]) if table else None
        old, self._rooms = (
            self._rooms,
            [
                RemoteRoom(tuple(address), self.key, port)  # type: ignore[arg-type]
                for k, (port, address) in enumerate(table)
                if k != self.index
            ],
        )
        for room in old:
            room.close()

    def _watch(self) -> None:
        """Process 0: start a sibling that exited again, on its port (its students' pages reconnect there)."""
        wait = {k: RESTART_BACKOFF[0] for k in range(1, self.count)}
        next_try = dict.fromkeys(wait, 0.0)
        while not self._halt.wait(WATCH_EVERY):
            for i, s in enumerate(list(self.siblings)):
                k = i + 1
                if s.process.is_alive() or time.monotonic() < next_try[k] or self._halt.is_set():
                    continue
                if self._restart(i, s):
                    wait[k] = RESTART_BACKOFF[0]
                else:
                    next_try[k] = time.monotonic() + wait[k]
                    wait[k] = min(2.0 * wait[k], RESTART_BACKOFF[1])

    def _restart(self, i: int, dead: Sibling) -> bool:
        """Start sibling i + 1 again in place of `dead`; False (said why) if it did not start."""
        k, plan = i + 1, self._plan
        assert plan is not None
        print(
            f"mm-lab: lab process {k} (port {dead.port}) exited (code {dead.process.exitcode}); "
            "its students lost their runs; starting it again",
            file=sys.stderr,
        )
        dead.stop(0.5)
        process, conn = spawn_sibling(plan(k, dead.port))
        try:
            fresh = await_sibling(k, process, conn, time.monotonic() + START_SECONDS)
        except MMLabError as exc:
            print(f"mm-lab: {exc}; trying again later", file=sys.stderr)
            return False
        with self._siblings_lock:
            if self._halt.is_set():  # the lab stopped meanwhile: this one goes too
                fresh.stop(1.0)
                return True
            self.siblings[i] = fresh
            self.restarts += 1
            self._link_all()
        print(f"mm-lab: lab process {k} is back on port {fresh.port}", file=sys.stderr)
        return True

    def door_base(self, base: str) -> str:
        """A page's address with the lab's one port instead of this process's (links go through the door)."""
        parts = urlsplit(base)
        door = self._door_port
        try:
            port = parts.port  # a page may report any address (a forged one too)
        except ValueError:
            return base
        if door is None or self.index == 0 or port is None or parts.hostname is None:
            return base
        host = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
        return urlunsplit((parts.scheme, f"{host}:{door}", parts.path, "", ""))

    def rooms(self) -> list[RemoteRoom]:
        """The other processes' rooms."""
        return list(self._rooms)

    @property
    def ports(self) -> list[int]:
        """Every process's web port, process 0's first (once linked)."""
        return [] if self.door is None else list(self.door.ports)

    def _count(self) -> None:
        while not self._halt.wait(COUNT_EVERY):
            local = self.local
            try:
                counts = [float(local.seats()) if local is not None else 0.0]
            except Exception:  # this process's own count must never stop the door's
                counts = [self.counts[0]]
            for room in self._rooms:
                try:
                    counts.append(float(room.seats()))
                except Exception:  # PeerError, or an answer that is not a number: the door sends no one there
                    counts.append(math.inf)
            self.counts = counts

    def halt(self) -> None:
        """Tell the siblings to stop (process 0; `close` waits for them)."""
        self._halt.set()
        for s in self.siblings:
            with contextlib.suppress(OSError, ValueError):
                s.conn.send(("stop",))

    def close(self, timeout: float = 3.0) -> None:
        """Stop the siblings (process 0), hang up and stop answering."""
        deadline = time.monotonic() + timeout
        with self._siblings_lock:  # a restart in progress sees the halt, or its sibling is stopped here
            self.halt()
        for s in self.siblings:  # all were told: wait for all by one deadline, then end the rest
            s.process.join(max(0.0, deadline - time.monotonic()))
        for s in self.siblings:
            s.stop(0.5)
        self.siblings = []
        atexit.unregister(self.close)
        for room in self._rooms:
            room.close()
        if self.desk is not None:
            self.desk.close()
