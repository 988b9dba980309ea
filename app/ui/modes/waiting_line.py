"""Lab mode's waiting line: browsers that found every simulation taken, each told its place."""

from __future__ import annotations

import threading

import viser


def lab_full_markdown(max_sims: int, position: int) -> str:
    """What a browser that finds every lab seat taken reads (numbers only: nothing a client sent)."""
    return (
        f"### The lab is full\n\nThis server runs at most **{max_sims}** simulations at once (one per open "
        f"browser tab), and all are in use. You are **number {position}** in line: this page starts "
        "your own simulation as soon as someone closes theirs. Closing a tab you do not use frees a seat."
    )


class WaitingLine:
    """First come, first served; every browser in line sees its number, kept current; thread-safe."""

    def __init__(self, max_sims: int) -> None:
        self.max_sims = max_sims
        self._lock = threading.Lock()
        self._line: list[viser.ClientHandle] = []
        self._notes: dict[int, viser.GuiMarkdownHandle] = {}  #: client id -> its "the lab is full" note

    def __len__(self) -> int:
        return len(self._line)

    def join(self, client: viser.ClientHandle, *, first: bool = False) -> None:
        """Put a browser at the end of the line (`first`: back at its head) and tell it its place."""
        with self._lock:
            if first:
                self._line.insert(0, client)
            else:
                self._line.append(client)
            self._notes[client.client_id] = client.gui.add_markdown(
                lab_full_markdown(self.max_sims, self._line.index(client) + 1)
            )
        if first:
            self._renumber()

    def leave(self, client_id: int) -> None:
        """A browser in line (or not) left."""
        with self._lock:
            self._line = [c for c in self._line if c.client_id != client_id]
            self._notes.pop(client_id, None)
        self._renumber()

    def pop(self) -> viser.ClientHandle | None:
        """The browser at the head of the line, out of it and its note gone; None when nobody waits."""
        with self._lock:
            if not self._line:
                return None
            client = self._line.pop(0)
            note = self._notes.pop(client.client_id, None)
        if note is not None:
            note.remove()
        self._renumber()
        return client

    def _renumber(self) -> None:
        with self._lock:
            line = list(self._line)
            notes = dict(self._notes)
        for i, client in enumerate(line):
            note, text = notes.get(client.client_id), lab_full_markdown(self.max_sims, i + 1)
            if note is not None and note.content != text:
                note.content = text
