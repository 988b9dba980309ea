"""mm-lab behind Jupyter's proxy: the launcher entry (jupyter-server-proxy) and the URL `show()` uses.

viser's page opens its websocket at the page's own address with the trailing slash cut off, so a
page at `/mm-lab/` connects to `/mm-lab`, which jupyter-server-proxy answers with a redirect (to
`/mm-lab/`) that a websocket cannot follow. A page at `/mm-lab/index.html` connects to
`/mm-lab/index.html`, which the proxy forwards like any other path (viser accepts its websocket
on any path and serves index.html itself): so mm-lab is always opened at `.../index.html`, and the
launcher's `/mm-lab/` is redirected there (`to_index`). `/proxy/PORT` needs no slash, but
`show()` uses `.../proxy/PORT/index.html` all the same. Nothing else in the page depends on its
address: downloads come over the websocket, the page's own script reads `location.href`.

Imports nothing of jupyter's: jupyter-server-proxy reads `server_process()` through the
`jupyter_serverproxy_servers` entry point.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

#: The file every page of the app is opened at (viser serves its index.html at any path ending so).
PAGE = "index.html"
#: The first start after installing compiles the kernels before the port opens [s].
START_SECONDS = 180.0


def server_process() -> dict[str, Any]:
    """jupyter-server-proxy's entry for mm-lab: `mm-lab serve` on the port it picks, in the launcher."""
    return {
        "command": [sys.executable, "-m", "app", "serve", "--host", "127.0.0.1", "--port", "{port}"],
        "timeout": START_SECONDS,
        "absolute_url": False,
        "new_browser_tab": True,
        "rewrite_response": to_index,
        "launcher_entry": {
            "enabled": True,
            "title": "mm-lab",
            "icon_path": str(Path(__file__).with_name("mm-lab.svg")),
            "path_info": f"mm-lab/{PAGE}",
        },
    }


def to_index(response: Any, path: str) -> None:
    """Redirect the app's root (`/mm-lab/`) to its index.html, where the page's websocket reaches the app."""
    if path in ("", "/") and response.code == 200:
        response.code = 302
        headers = type(response.headers)()  # tornado's HTTPHeaders, without the page's Content-Encoding
        headers["Location"] = PAGE
        headers["Content-Type"] = "text/plain; charset=utf-8"
        response.headers = headers
        response.body = f"mm-lab is at {PAGE}\n".encode()


def jupyter_base_url() -> str | None:
    """The base URL of the Jupyter server this kernel runs under ('/user/ada/', '/'), or None if none.

    JupyterHub (and Binder) set JUPYTERHUB_SERVICE_PREFIX for the user's server and its kernels; a
    plain `jupyter lab` is found by its runtime file `jpserver-<pid>.json`, its pid the kernel's parent.
    """
    prefix = os.environ.get("JUPYTERHUB_SERVICE_PREFIX")
    if prefix:
        return prefix if prefix.endswith("/") else prefix + "/"
    info = _server_info(os.getppid())
    if info is None:
        return None
    base = str(info.get("base_url") or "/")
    return base if base.endswith("/") else base + "/"


def _server_info(pid: int) -> dict[str, Any] | None:
    """The runtime file of the Jupyter server with this pid, or None."""
    try:
        from jupyter_core.paths import jupyter_runtime_dir
    except ImportError:
        return None
    path = Path(jupyter_runtime_dir()) / f"jpserver-{pid}.json"
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def proxy_available() -> bool:
    """Whether jupyter-server-proxy is installed where this kernel runs (so the server has `/proxy/PORT/`)."""
    import importlib.util

    return importlib.util.find_spec("jupyter_server_proxy") is not None


def app_url(port: int, base_url: str | None) -> str:
    """Where a browser opens the app on `port`: through the proxy under `base_url`, else directly."""
    if base_url is None:
        return f"http://127.0.0.1:{port}/"
    return f"{base_url}proxy/{port}/{PAGE}"
