"""A real `jupyter server` with jupyter-server-proxy on 127.0.0.1, as JupyterHub runs a user's server.

Started under JupyterHub's prefix for a user (`--ServerApp.base_url=/user/ada/`) with a token, in a
process group of its own (the proxy's `mm-lab serve` is its child): `stop()` ends the group.
"""

from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path

#: JupyterHub's prefix for a user called ada.
BASE_URL = "/user/ada/"
#: How long the server may take to answer its first request [s] (imports on a loaded machine).
START_SECONDS = 90.0


def free_port() -> int:
    """A port nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class JupyterServer:
    """A running server: its port, token, base URL and process."""

    port: int
    token: str
    proc: subprocess.Popen[bytes]
    log: Path

    def url(self, path: str = "") -> str:
        """http://127.0.0.1:PORT/user/ada/<path> (path relative to the base URL, or absolute from '/')."""
        full = path if path.startswith("/") else BASE_URL + path
        return f"http://127.0.0.1:{self.port}{full}"

    def get(self, path: str, timeout: float = 30.0) -> tuple[int, bytes, str]:
        """(status, body, final URL) of a GET with the token (redirects followed)."""
        request = urllib.request.Request(self.url(path), headers={"Authorization": f"token {self.token}"})
        try:
            with urllib.request.urlopen(request, timeout=timeout) as response:
                return response.status, response.read(), response.url
        except urllib.error.HTTPError as exc:
            return exc.code, exc.read(), exc.url

    def stop(self) -> None:
        """End the server and everything it started (its process group)."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)


def start(root: Path) -> JupyterServer:
    """Start `jupyter server` serving `root` under BASE_URL; returns once its API answers."""
    port, token = free_port(), secrets.token_hex(16)
    log = root / "jupyter-server.log"
    env = {**os.environ, "JUPYTER_RUNTIME_DIR": str(root / "runtime"), "JUPYTER_CONFIG_DIR": str(root / "config")}
    command = [
        *(sys.executable, "-m", "jupyter_server", "--no-browser", "--allow-root"),
        *(f"--ServerApp.port={port}", "--ServerApp.ip=127.0.0.1", f"--ServerApp.base_url={BASE_URL}"),
        *(f"--ServerApp.root_dir={root}", f"--IdentityProvider.token={token}", "--ServerApp.port_retries=0"),
    ]
    with log.open("wb") as out:
        proc = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    server = JupyterServer(port, token, proc, log)
    deadline = time.monotonic() + START_SECONDS
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"jupyter server exited ({proc.returncode}):\n{log.read_text()[-3000:]}")
        try:
            if server.get("api/status", timeout=5)[0] == 200:
                return server
        except OSError:
            pass
        time.sleep(0.2)
    server.stop()
    raise RuntimeError(f"jupyter server did not answer in {START_SECONDS:g} s:\n{log.read_text()[-3000:]}")
