"""A real Dask cluster on loopback for tests and benchmarks: a scheduler and `dask worker --nworkers N`.

Both run as modules of this Python (what `dask scheduler` and `dask worker` run), each in its own
process group so that stopping it stops every process it started; the scheduler is stopped last.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

ROOT = Path(__file__).resolve().parents[1]
#: The workers (and the scheduler, which unpickles the task graph) import mm-lab from this checkout.
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def free_port() -> int:
    """A TCP port nobody listens on at the moment."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop_group(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


@contextmanager
def local_cluster(workers: int = 2, log: IO[bytes] | None = None, timeout: float = 60.0) -> Iterator[str]:
    """Start a scheduler and `workers` single-threaded worker processes; yield the scheduler address."""
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    out = log if log is not None else subprocess.DEVNULL
    commands = (
        ["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port)],
        ["distributed.cli.dask_worker", address, "--nworkers", str(workers), "--nthreads", "1"],
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", *cmd, "--dashboard-address", ":0"],
            env=ENV,
            start_new_session=True,
            stdout=out,
            stderr=out,
        )
        for cmd in commands
    ]
    try:
        with Client(address, timeout=timeout) as client:
            client.wait_for_workers(workers, timeout=timeout)
        yield address
    finally:
        for proc in reversed(procs):  # workers first, the scheduler last
            _stop_group(proc)
