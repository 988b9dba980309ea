"""What every mm-lab command shares: one-line errors (exit 2), output checks, the progress bar."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, NoReturn

from app import atomic
from app.errors import MMLabError


class Parser(argparse.ArgumentParser):
    """One-line errors and exit code 2 (argparse's default prints the whole usage)."""

    def error(self, message: str) -> NoReturn:
        # One prefix for every error of a command: "mm-lab: error: ..." (not "mm-lab run: error: ...").
        self.exit(2, f"{self.prog.split()[0]}: error: {message}\n")


#: What the first run after installing costs to compile [s] (2 loaded cores: the controller file's
#: loop took 78 s in a walkthrough, the built-in loop 10-30 s).
COMPILE_SECONDS = {False: "10-30 s", True: "1-2 min"}


def warn_if_compiling(quiet: bool = False, controller_file: bool = False) -> None:
    """Say so, with the time it takes, before the first run after installing compiles the kernels.

    `controller_file`: the run uses a controller file, whose loop compiles more kernels.
    """
    from app.sim.closed_loop import kernels_cached

    if not quiet and not kernels_cached(controller_file):
        what = "the simulation kernels" + (" a controller file's loop uses" if controller_file else "")
        print(
            f"mm-lab: compiling {what} (first run after install only, {COMPILE_SECONDS[controller_file]}; "
            "cached for every run after it)…",
            file=sys.stderr,
            flush=True,
        )


def add_supervision_options(parser: argparse.ArgumentParser) -> None:
    """--call-limit and --memory-limit: the limits a controller file runs under (app.sim.supervisor)."""
    from app.sim.supervisor import Supervision

    d = Supervision()
    g = parser.add_argument_group("controller files run supervised (a worker process per run)")
    g.add_argument(
        "--call-limit",
        type=float,
        default=d.call_seconds,
        metavar="S",
        help="longest one call of control(obs) may take before its run is stopped; default %(default)g s",
    )
    g.add_argument(
        "--memory-limit",
        type=float,
        default=d.memory_mb,
        metavar="MB",
        help="memory a controller file's run may use; default %(default)g MB",
    )


def apply_supervision(args: argparse.Namespace) -> None:
    """The limits of --call-limit and --memory-limit for every controller file run from now on."""
    from app.sim.supervisor import Supervision, configure

    for flag, value, unit in (("--call-limit", args.call_limit, "s"), ("--memory-limit", args.memory_limit, "MB")):
        if not (math.isfinite(value) and value > 0):
            raise MMLabError(f"{flag} must be a positive number ({unit}), got {value:g}")
    configure(Supervision(call_seconds=args.call_limit, memory_mb=args.memory_limit))


def trust_controller_file(controller: str) -> Any:
    """Load the controller file the command line named (None for a built-in); one-line error if it cannot."""
    from app.control.controllers import is_controller_file
    from app.sim.controller_files import trust

    if not is_controller_file(controller):
        return None
    file = trust(controller)  # loaded in a supervised worker, never in this process
    file.loaded()  # raises the ControllerFileError (an MMLabError: exit 2) of a file that does not load
    return file


def check_output_dir(flag: str, folder: str, probe: str) -> None:
    """Create an output folder (`--runs-dir`, `--results-dir`) and check a file named `probe` could be written in it."""
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MMLabError(f"{flag}: cannot create {folder}: {exc.strerror}") from None
    check_writable(Path(folder) / probe)


def check_writable(path: Path) -> None:
    """Fail before a long run, not after it, when an output file cannot be written (nothing is created)."""
    atomic.check_writable(path)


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


def engine_for(command: str, args: argparse.Namespace, n_tasks: int, prepare: Any = None) -> Any:
    """The engine --dask or --workers asks for: a Dask client, local processes (at most one a core), or this process."""
    import re

    from app.sim.sweep_engines import DaskEngine, LocalEngine, SerialEngine, available_cores

    if args.dask:
        if not re.fullmatch(r"(tcp|tls|inproc|ucx)://\S+", args.dask):
            raise MMLabError(f"--dask: expected a scheduler address like tcp://HOST:8786, got {args.dask!r}")
        return DaskEngine(args.dask, prepare=prepare)
    if args.workers is not None and args.workers < 1:
        raise MMLabError(f"--workers must be >= 1, got {args.workers}")
    cores = available_cores()
    if args.workers is not None and args.workers > cores:  # more processes than cores only share them, in more memory
        notice = f"mm-lab {command}: --workers {args.workers} is more than the {cores} cores here; using {cores}"
        print(notice, file=sys.stderr)
    workers = min(args.workers or cores, cores, max(1, n_tasks))
    return SerialEngine() if workers == 1 else LocalEngine(workers, prepare)
