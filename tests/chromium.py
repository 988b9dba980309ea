"""The one headless browser the tests and benchmarks drive: Debian's chromium on SwiftShader.

Never `playwright install` (its download fails here); playwright drives the apt package instead.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

#: Debian's chromium (`apt install chromium`; .ci/run installs it).
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
#: Software WebGL (SwiftShader) with no GPU, no network side traffic and no first-run UI.
LAUNCH_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


def launch_chromium(playwright: Any) -> Any:
    """A headless chromium browser from a started `sync_playwright()`."""
    return playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=LAUNCH_ARGS)


def require_chromium() -> None:
    """Skip the calling test module without chromium; fail instead under CI, which installs it."""
    import pytest  # only the tests need it; the benchmarks import this module too

    if not Path(CHROMIUM).exists():
        if os.environ.get("CI"):  # .ci/run installs chromium: never let the browser tests vanish there
            raise RuntimeError("CI=true but Debian's chromium is not installed")
        pytest.skip("Debian's chromium is not installed", allow_module_level=True)


def project_to_page(page: Any, cam: Any, p_world: Any) -> Any:
    """A world point -> page CSS pixels through a viser client's camera (OpenCV convention)."""
    import numpy as np
    from viser import transforms as vtf

    R_world_cam = vtf.SO3(np.asarray(cam.wxyz)).as_matrix()
    p = R_world_cam.T @ (np.asarray(p_world, dtype=float) - np.asarray(cam.position))
    f = 0.5 * cam.image_height / np.tan(0.5 * cam.fov)
    uv = np.array([f * p[0] / p[2] + 0.5 * cam.image_width, f * p[1] / p[2] + 0.5 * cam.image_height])
    box = page.locator("canvas").first.bounding_box()
    scale = np.array([box["width"] / cam.image_width, box["height"] / cam.image_height])
    return np.array([box["x"], box["y"]]) + uv * scale
