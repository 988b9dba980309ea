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
#: A sibling that ran this long before it exited is started again at once [s] (no crash loop).
STABLE_SECONDS = 60.0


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
        self._starting: Any = None  #: the process a restart is waiting for (multiprocessing.Process)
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
        """Lines to every other process's desk: table[k] = (its web port, its desk's address); the
        lines to a process whose place did not change are kept (calls in flight go on)."""
        self._door_port = int(table[0][0]) if table else None
        kept = {(tuple(r.address), r.port): r for r in self._rooms}
        rooms = []
        for k, (port, address) in enumerate(table):
            if k != self.index:
                room = kept.pop((tuple(address), port), None)
                rooms.append(room if room is not None else RemoteRoom(tuple(address), self.key, port))  # type: ignore[arg-type]
        self._rooms = rooms
        for room in kept.values():
            room.close()

    def _watch(self) -> None:
        """Process 0: start a sibling that exited again, on its port (its students' pages reconnect there);
        one that exits again within STABLE_SECONDS waits RESTART_BACKOFF, doubling, before the next try."""
        backoff = dict.fromkeys(range(1, self.count), RESTART_BACKOFF[0])
        started = dict.fromkeys(backoff, time.monotonic())
        due: dict[int, float] = {}  #: siblings found exited: when to try starting each
        while not self._halt.wait(WATCH_EVERY):
            for i, s in enumerate(list(self.siblings)):
                k, now = i + 1, time.monotonic()
                if s.process.is_alive():
                    continue
                if k not in due:
                    print(
                        f"mm-lab: lab process {k} (port {s.port}) exited (code {s.process.exitcode}); "
                        "its students lost their runs; starting it again",
                        file=sys.stderr,
                    )
                    stable = now - started[k] >= STABLE_SECONDS
                    backoff[k] = RESTART_BACKOFF[0] if stable else backoff[k]
                    due[k] = now if stable else now + backoff[k]
                if now < due[k] or self._halt.is_set():
                    continue
                if self._restart(i, s):
                    started[k] = time.monotonic()
                    del due[k]
                else:
                    due[k] = time.monotonic() + backoff[k]
                backoff[k] = min(2.0 * backoff[k], RESTART_BACKOFF[1])

    def _restart(self, i: int, dead: Sibling) -> bool:
        """Start sibling i + 1 again in place of `dead`; False (said why) if it did not start."""
        k, plan = i + 1, self._plan
        assert plan is not None
        try:
            dead.stop(0.5)
            with self._siblings_lock:
                if self._halt.is_set():
                    return True
                process, conn = spawn_sibling(plan(k, dead.port))
                self._starting = process  # close() ends it while it starts
            try:
                fresh = await_sibling(k, process, conn, time.monotonic() + START_SECONDS)
            except BaseException:
                conn.close()  # each failed attempt's pipe, not one left open per try
                raise
            finally:
                self._starting = None
        except Exception as exc:  # MMLabError, or the spawn itself (out of memory after a kill): later
            print(f"mm-lab: lab process {k} did not start again ({exc}); trying again later", file=sys.stderr)
            return False
        with self._siblings_lock:
            if self._halt.is_set():  # the lab stopped meanwhile: this one goes too
                fresh.stop(1.0)
                return True
            self.siblings[i] = fresh
            self.restarts += 1
            self._link_all()
        if fresh.port != dead.port:  # viser moved on: the port was taken meanwhile
            print(
                f"mm-lab: lab process {k} is back on port {fresh.port}, not {dead.port} (taken): its "
                "students must open the lab's URL again",
                file=sys.stderr,
            )
        else:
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
            starting = self._starting
        if starting is not None and starting.is_alive():  # its restart then gives up (the pipe closes)
            starting.terminate()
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
