"""Output files that are whole or absent: written under a temporary name beside the target, then renamed.

`os.replace` within one folder is atomic, so a reader (or the next command) sees the old file or the
new one, never a 0-byte or half-written one; a write that fails removes its temporary file. Every
command's output goes through here (CSV, JSON, HTML, PNG, the sweep's table).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any, TextIO, cast

from app.errors import MMLabError

__all__ = ["atomic_open", "check_writable", "write_bytes", "write_text"]

# os can read the umask only by setting it: once, at import, before any thread of ours writes files.
_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_open(path: str | Path, *, newline: str | None = None) -> Iterator[TextIO]:
    """A text file (UTF-8) that replaces `path` when the block ends normally; an exception leaves `path` as it was."""
    with _replacing(path, "w", encoding="utf-8", newline=newline) as fh:
        yield cast(TextIO, fh)


@contextlib.contextmanager
def _replacing(path: str | Path, mode: str, **kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file beside `path` in `mode`; rename it to `path` only if the block ends normally."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())  # the bytes are on disk before the name points at them
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes it 0600; a plain open() would honour the umask
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path`, whole or not at all."""
    with _replacing(path, "wb") as fh:
        fh.write(data)


def write_text(path: str | Path, text: str) -> None:
    """Write `text` (UTF-8) to `path`, whole or not at all."""
    with atomic_open(path) as fh:
        fh.write(text)


def check_writable(path: str | Path) -> None:
    """MMLabError (one line) unless `path` could be written: its folder takes a new file; nothing is left behind."""
    path = Path(path)
    if path.is_dir():
        raise MMLabError(f"cannot write {path}: it is a folder")
    try:
        with tempfile.TemporaryFile(dir=path.parent):
            pass  # a file of our own in that folder, removed at once: the target itself is never created
    except FileNotFoundError:
        raise MMLabError(f"cannot write {path}: no folder {path.parent}") from None
    except OSError as exc:
        raise MMLabError(f"cannot write {path}: {exc.strerror or exc}") from None
