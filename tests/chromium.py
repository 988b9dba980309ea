"""The one headless browser the tests and benchmarks drive: Debian's chromium on SwiftShader.

Never `playwright install` (its download fails here); playwright drives the apt package instead.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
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


#: Clicks each notification's close button from the page's own script (`.click()` in the page): a
#: playwright click waits for the renderer to take a real input event, which a loaded machine's
#: software renderer can hold off past any budget (seen here: 30 s at load average 12).
_CLOSE_NOTICES = """(only) => {
  let closed = 0;
  for (const note of document.querySelectorAll('.mantine-Notification-root')) {
    const button = note.querySelector('.mantine-Notification-closeButton');
    if (button && (!only || note.textContent.includes(only))) { button.click(); closed += 1; }
  }
  return closed;
}"""


def close_notices(page: Any, containing: str = "") -> int:
    """Close the page's notifications (only those whose text holds `containing`, if given); how many."""
    return int(page.evaluate(_CLOSE_NOTICES, containing))


def require_chromium() -> None:
    """Skip the calling test module without chromium; fail instead under CI, which installs it."""
    import pytest  # only the tests need it; the benchmarks import this module too

    if not Path(CHROMIUM).exists():
        if os.environ.get("CI"):  # .ci/run installs chromium: never let the browser tests vanish there
            raise RuntimeError("CI=true but Debian's chromium is not installed")
        pytest.skip("Debian's chromium is not installed", allow_module_level=True)


#: The page's largest canvas's box [CSS px]: the 3D view (charts' canvases are smaller).
_LARGEST_CANVAS = """() => {
  let best = null;
  for (const c of document.querySelectorAll('canvas')) {
    const r = c.getBoundingClientRect();
    if (best === null || r.width * r.height > best.width * best.height)
      best = {x: r.x, y: r.y, width: r.width, height: r.height};
  }
  return best;
}"""


def project_to_page(page: Any, cam: Any, p_world: Any) -> Any:
    """A world point -> page CSS pixels through a viser client's camera (OpenCV convention)."""
    import numpy as np
    from viser import transforms as vtf

    R_world_cam = vtf.SO3(np.asarray(cam.wxyz)).as_matrix()
    p = R_world_cam.T @ (np.asarray(p_world, dtype=float) - np.asarray(cam.position))
    f = 0.5 * cam.image_height / np.tan(0.5 * cam.fov)
    uv = np.array([f * p[0] / p[2] + 0.5 * cam.image_width, f * p[1] / p[2] + 0.5 * cam.image_height])
    box = page.evaluate(_LARGEST_CANVAS)  # the 3D view's (the first <canvas> can be an empty 0x0 one)
    scale = np.array([box["width"] / cam.image_width, box["height"] / cam.image_height])
    return np.array([box["x"], box["y"]]) + uv * scale


@contextlib.contextmanager
def app_page(
    lab: Any,
    viewport: dict[str, int],
    timeout: float,
    scale: float = 1.0,
    close_notice: bool = False,
    requests: list[str] | None = None,
) -> Iterator[tuple[Any, list[str]]]:
    """A chromium page on a started AppServer's URL, once its panel and camera are up: (page, errors).

    `errors` collects the page's uncaught exceptions and console errors; `close_notice` dismisses
    the first notification (SwiftShader's "software WebGL" warning covers part of the view);
    `requests`, if given, collects the URL of every request the page makes, from the first one on.
    """
    from playwright.sync_api import sync_playwright
    from polling import wait_for

    with sync_playwright() as pw:
        browser = launch_chromium(pw)
        context = browser.new_context(viewport=viewport, device_scale_factor=scale)
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(f"pageerror: {exc}"))
        page.on("console", lambda msg: errors.append(f"console: {msg.text}") if msg.type == "error" else None)
        if requests is not None:
            page.on("request", lambda request: requests.append(request.url))
        try:
            page.goto(lab.urls()[0], timeout=timeout * 1000)
            wait_for(lambda: lab.clients(), timeout=timeout, what="the page to connect")
            page.get_by_role("tab", name="Controller").wait_for(timeout=timeout * 1000)
            wait_for(lambda: _camera_ready(lab), timeout=timeout, what="the client camera")
            if close_notice:
                close_notices(page)
            yield page, errors
        finally:
            context.close()  # before the server stops: with the context open, stop takes seconds
            browser.close()


def _camera_ready(lab: Any) -> bool:
    clients = list(lab.clients().values())
    return bool(clients) and clients[0].camera._state.update_timestamp > 0


def input_for(page: Any, label_prefix: str, timeout: float = 30.0) -> Any:
    """The input a viser label points at (`<label for=uuid>`); waits up to `timeout` s for the label."""
    label = page.locator("label", has_text=label_prefix).first
    label.wait_for(timeout=timeout * 1000)
    return page.locator(f'[id="{label.get_attribute("for")}"]')


def sim_time(page: Any, timeout: float = 30.0) -> float:
    """The page's *sim time [s]* readout."""
    return float(input_for(page, "sim time [s]", timeout).input_value(timeout=timeout * 1000))


def platform_centroid(page: Any, timeout: float = 30.0, least: float = 0.0005) -> Any:
    """Where the platform's blue is on the 3D canvas [px] (fails if less than `least` of it is blue)."""
    import io

    import numpy as np
    from PIL import Image

    png = page.locator("canvas").first.screenshot(timeout=timeout * 1000)
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    blue = (img[..., 2] > img[..., 0] + 60) & (img[..., 2] > 120)
    assert blue.mean() > least, "no robot on the canvas"
    ys, xs = np.nonzero(blue)
    return np.array([xs.mean(), ys.mean()])
