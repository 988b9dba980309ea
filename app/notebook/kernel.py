"""What a notebook's `Lab` (app.notebook.lab) keeps in the kernel: its live server, the IPython hook, quiet starts.

`Live` holds what a Lab starts and closes it once (the server, the post_run_cell hook, the folder of a
cell's controller file); `ipython` finds the running shell; `no_viser_banner` keeps viser's own URLs
(127.0.0.1, not the proxy's) out of the output cell.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def no_viser_banner() -> Iterator[None]:
    """viser prints its own URLs (127.0.0.1, not the proxy's) with rich, which a notebook shows as an output."""
    try:
        import rich
        from rich.console import Console
    except ImportError:
        yield
        return
    saved = rich.get_console()
    rich._console = Console(file=io.StringIO())  # rich.print writes to the global console
    try:
        yield
    finally:
        rich._console = saved


def ipython() -> Any:
    """The running IPython shell, or None outside one."""
    module = sys.modules.get("IPython")
    return None if module is None else module.get_ipython()


class Live:
    """What a Lab starts in the kernel: the live app's server, the IPython hook; closed once."""

    def __init__(self) -> None:
        self.app: Any = None
        self.shell: Any = None
        self.hook: Callable[..., None] | None = None
        self.folder: Path | None = None  #: where a cell's controller file is written

    def drop(self) -> None:
        """Close, and remove the cell's controller file (the Lab is gone)."""
        self.close()
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)

    def close(self) -> None:
        if self.shell is not None:
            with contextlib.suppress(ValueError):
                self.shell.events.unregister("post_run_cell", self.hook)
            self.shell = self.hook = None
        if self.app is not None:
            app, self.app = self.app, None
            app.stop()
