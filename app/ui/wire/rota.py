"""Rates that adapt to the size of the room: what each viewer of a shared run gets when many watch.

The shared scene and charts are encoded once for everyone (`app.ui.wire.shared_frames`), but two things
are each viewer's own: the follow camera (a write per viewer) and the locked panel's readouts (the
status line, sim time, the timeline). Each costs the server per viewer and per push, so a full room
gets them less often, in turn, within a budget per second; the seats that drive (the unlocked
teacher; everyone in open mode) always get theirs. Budgets from benchmarks/bench_presenter.py on
a 2-core machine: below ~60 viewers nothing changes; at 200 a viewer's camera follows at ~10 Hz
and its readouts refresh about once a second, while the robot and charts keep the shared rate.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

T = TypeVar("T")

#: Follow-camera writes per second, over every viewer of one shared run.
CAMERA_WRITES = 1800.0
#: Locked panels' refreshes per second, over every viewer of one shared run.
PANEL_REFRESHES = 250.0


class Rota:
    """Who gets a turn now: everyone while they fit in `per_call`, else the next `per_call` in turn."""

    def __init__(self) -> None:
        self._next = 0

    def turn(self, items: Sequence[T], per_call: int) -> list[T]:
        """The items whose turn it is (all of them when there are at most `per_call`)."""
        n = len(items)
        if n <= per_call:
            return list(items)
        start = self._next % n
        self._next = start + per_call
        return [items[(start + k) % n] for k in range(per_call)]


def per_call(budget: float, rate: float) -> int:
    """How many turns one call may give when it is called `rate` times a second within `budget` per second."""
    return max(1, int(budget / max(rate, 1e-9)))
