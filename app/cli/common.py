"""What every mm-lab command shares: one-line errors (exit 2), output checks, the progress bar."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, NoReturn

from app.errors import MMLabError


class Parser(argparse.ArgumentParser):
    """One-line errors and exit code 2 (argparse's default prints the whole usage)."""

    def error(self, message: str) -> NoReturn:
        # One prefix for every error of a command: "mm-lab: error: ..." (not "mm-lab run: error: ...").
        self.exit(2, f"{self.prog.split()[0]}: error: {message}\n")


def warn_if_compiling(quiet: bool = False) -> None:
    """Say so when the first run after installing compiles the simulation kernels."""
    from app.sim.closed_loop import kernels_cached

    if not quiet and not kernels_cached():
        print("mm-lab: compiling the simulation kernels (first run after install only, 10-30 s)…", file=sys.stderr)


def trust_controller_file(controller: str) -> Any:
    """Load the controller file the command line named (None for a built-in); one-line error if it cannot."""
    from app.control.controllers import is_controller_file
    from app.control.student import trust

    if not is_controller_file(controller):
        return None
    file = trust(controller)
    file.loaded()  # raises the ControllerFileError (an MMLabError: exit 2) of a file that does not load
    return file


def check_writable(path: Path) -> None:
    """Fail before a long run, not after it, when an output file cannot be written."""
    try:
        with path.open("a"):
            pass
    except OSError as exc:
        raise MMLabError(f"cannot write {path}: {exc.strerror}") from None


def progress_bar(fraction: float) -> None:
    width = 30
    filled = round(width * fraction)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f}%")
    if fraction >= 1.0:
        sys.stderr.write("\n")
    sys.stderr.flush()


def json_default(value: Any) -> Any:
    if isinstance(value, float) and math.isinf(value):
        return None
    return str(value)
