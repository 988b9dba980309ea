"""mm-lab where courses run: a real `jupyter server` with jupyter-server-proxy, a real kernel, a real browser.

One server for the module, under JupyterHub's prefix for a user (/user/ada/), with a token:
- its launcher entry: /user/ada/mm-lab/ opens mm-lab (started by the proxy) in Chromium, the robot
  moves, the charts fill, Download CSV gives the run;
- nbclient runs lessons/notebooks/05_force_estimation.ipynb on an ipykernel, the solution in the
  controller's cell: the run converges (every claim), `show()`'s URL (/user/ada/proxy/PORT/index.html) answers
  through the proxy, page and websocket, the grade is full marks; the cell run again with the
  estimator's sign flipped swaps in and loses points.
"""

from __future__ import annotations

import json
import os
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
from chromium import close_notices, launch_chromium, require_chromium
from jupyter_user_server import BASE_URL, JupyterServer, start
from polling import wait_for
from viser_wire import CAMERA, SUBPROTOCOL, decode_frame

from app.sim.recorder import COLUMNS, read_csv

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "lessons" / "notebooks" / "05_force_estimation.ipynb"
SOLUTION = (ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py").read_text()
TEMPLATE = (ROOT / "lessons" / "exercises" / "templates" / "05_force_estimation.py").read_text()
FLIPPED = SOLUTION.replace("F_hat_dot = -(obs.E_x.T @ s)", "F_hat_dot = +(obs.E_x.T @ s)")
#: Budget for one step on a loaded 2-core machine (the proxy's first mm-lab serve; a notebook cell) [s].
TIMEOUT = 180.0
VIEWPORT = {"width": 1024, "height": 700}


def need(module: str) -> Any:
    """An optional test dependency (the test extra has it: under CI a missing one fails instead of skipping)."""
    if os.environ.get("CI"):
        import importlib

        return importlib.import_module(module)
    return pytest.importorskip(module)


@pytest.fixture(scope="module")
def jupyter(tmp_path_factory: pytest.TempPathFactory) -> Iterator[JupyterServer]:
    for module in ("jupyter_server", "jupyter_server_proxy", "ipykernel"):
        need(module)
    server = start(tmp_path_factory.mktemp("jupyter"))
    try:
        yield server
    finally:
        server.stop()


def tagged(nb: Any, tag: str) -> tuple[int, Any]:
    """(index, cell) of the notebook's cell with this tag."""
    return next((i, c) for i, c in enumerate(nb.cells) if tag in c.metadata.get("tags", []))


def text_of(cell: Any) -> str:
    """Everything a cell printed and returned, as text."""
    parts = [o.get("text", "") or o.get("data", {}).get("text/plain", "") for o in cell.outputs]
    return "\n".join(parts)


def test_the_notebook_s_controller_cell_is_the_exercise_s_template() -> None:
    nbformat = need("nbformat")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    _, cell = tagged(nb, "controller")
    assert cell.source.strip() == TEMPLATE.split('"""', 2)[2].strip()  # the template file without its docstring
    assert [tag for c in nb.cells for tag in c.metadata.get("tags", [])] == [
        "controller",
        "check",
        "figure",
        "show",
        "grade",
    ]
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")  # committed without outputs


def test_the_root_of_the_launcher_entry_redirects_to_the_app_s_page(jupyter: JupyterServer) -> None:
    status, body, url = jupyter.get("mm-lab/", timeout=TIMEOUT)  # the proxy starts mm-lab serve
    assert status == 200 and url.endswith(f"{BASE_URL}mm-lab/index.html"), (status, url)
    assert b"Viser client" in body


@pytest.mark.browser
def test_a_browser_opens_mm_lab_from_the_launcher_through_the_proxy(jupyter: JupyterServer, tmp_path: Path) -> None:
    require_chromium()
    from playwright.sync_api import sync_playwright

    jupyter.get("mm-lab/", timeout=TIMEOUT)  # mm-lab serve started and answering
    with sync_playwright() as pw:
        browser = launch_chromium(pw)
        context = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(f"pageerror: {exc}"))
        try:
            page.goto(jupyter.url(f"api/status?token={jupyter.token}"))  # logs in: the server's cookie
            page.goto(jupyter.url("mm-lab/"), timeout=TIMEOUT * 1000)
            assert page.url == jupyter.url("mm-lab/index.html")
            t0 = wait_for(lambda: sim_time(page), timeout=TIMEOUT, what="the simulation running in the page")
            close_notices(page)
            view = canvas_box(page)
            before = page.screenshot(clip=view), chart_pixels(page)
            wait_for(lambda: sim_time(page) > t0 + 1.0, timeout=TIMEOUT, what="simulated time going on")
            after = page.screenshot(clip=view), chart_pixels(page)
            assert before[0] != after[0], "the 3D view did not change: the robot does not move"
            assert before[1] != after[1] and after[1], "the charts did not fill"
            with page.expect_download(timeout=TIMEOUT * 1000) as download:
                page.get_by_role("button", name="Download CSV").click(timeout=TIMEOUT * 1000)
            csv = tmp_path / download.value.suggested_filename
            download.value.save_as(csv)
            rec = read_csv(csv)
            assert rec.data.shape[1] == len(COLUMNS) and rec.column("t")[-1] > t0
            q = rec.columns("x_c", "y_c", "phi", "theta_r", "theta_l", "theta_1", "theta_2")
            assert abs(q[-1] - q[0]).sum() > 0.01, q[[0, -1]]  # the robot moved (wheels and arm)
            page.screenshot(path=str(tmp_path / "mm-lab-through-the-proxy.png"))
            # viser put ?websocket=... in the page's address (it is served under a path): no link notice for it
            assert "websocket=" in page.url and "unknown parameter" not in page.locator("body").inner_text()
            assert not errors, errors
        finally:
            context.close()
            browser.close()


_SIM_TIME = re.compile(r"t = ([0-9.]+) s")


def sim_time(page: Any) -> float:
    """The simulated time the page's status line shows (0 before it shows one)."""
    found = _SIM_TIME.search(page.locator("body").inner_text())
    return float(found.group(1)) if found else 0.0


def canvas_box(page: Any) -> dict[str, float]:
    """The 3D view's box [CSS px]: the largest canvas outside the charts."""
    boxes = page.evaluate(
        "() => [...document.querySelectorAll('canvas')].map(c => { const r = c.getBoundingClientRect(); "
        "return {x: r.x, y: r.y, width: r.width, height: r.height, chart: !!c.closest('.uplot')}; })"
    )
    box = max((b for b in boxes if not b["chart"]), key=lambda b: b["width"] * b["height"])
    return {k: box[k] for k in ("x", "y", "width", "height")}


def chart_pixels(page: Any) -> str:
    """The charts' canvases as data URLs (uPlot draws on a 2D canvas)."""
    return str(page.evaluate("() => [...document.querySelectorAll('.uplot canvas')].map(c => c.toDataURL()).join()"))


def test_the_lesson_5_notebook_on_a_real_kernel(
    jupyter: JupyterServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    nbformat, nbclient = need("nbformat"), need("nbclient")
    monkeypatch.setenv("JUPYTERHUB_SERVICE_PREFIX", BASE_URL)  # the kernel runs under the user's hub server
    nb = nbformat.read(NOTEBOOK, as_version=4)
    index, controller = tagged(nb, "controller")
    controller.source = SOLUTION
    probe = nbformat.v4.new_code_cell(
        "import json\nprint(json.dumps({'converged': run.converged, 'force_error': run.summary['final_force_error'], "
        "'url': lab.show().url}))"
    )
    nb.cells.insert(tagged(nb, "show")[0] + 1, probe)
    client = nbclient.NotebookClient(
        nb, timeout=TIMEOUT, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    started = time.monotonic()
    with client.setup_kernel():
        for i, cell in enumerate(nb.cells):
            client.execute_cell(cell, i)
        found = json.loads(text_of(probe).strip().splitlines()[-1])
        assert found["converged"] and found["force_error"] < 0.1, found  # converges headless: every claim holds
        assert "image/png" in tagged(nb, "figure")[1].outputs[0]["data"]
        url = found["url"]
        assert re.fullmatch(rf"{BASE_URL}proxy/\d+/index.html", url), url
        status, body, _ = jupyter.get(url)
        assert status == 200 and b"Viser client" in body
        assert_live_through_the_proxy(jupyter, url)
        assert_live_through_the_proxy(jupyter, url.removesuffix("/index.html"))  # a page at .../proxy/PORT/
        _, grade = tagged(nb, "grade")
        assert "score: 10/10  (full marks)" in text_of(grade), text_of(grade)
        # the cell run again with the estimator's sign flipped: swapped in, points lost
        controller.source = FLIPPED
        client.execute_cell(controller, index)
        assert "swapped in (the live app restarts on it" in text_of(controller), text_of(controller)
        client.execute_cell(grade, tagged(nb, "grade")[0])
        score = re.search(r"score: ([0-9.]+)/10", text_of(grade))
        assert score is not None and float(score.group(1)) < 10, text_of(grade)
        assert "F̂ must move as dF̂/dt = −K_f⁻¹ E_xᵀ s" in text_of(grade)
    print(f"lesson-5 notebook on a real kernel: {time.monotonic() - started:.1f} s")


def assert_live_through_the_proxy(jupyter: JupyterServer, url: str) -> None:
    """The live app's websocket at `url` (the page's own address), through the proxy: the robot's frames arrive."""
    from websockets.sync.client import connect
    from websockets.typing import Subprotocol

    address = f"ws://127.0.0.1:{jupyter.port}{url}"
    headers = {"Authorization": f"token {jupyter.token}"}
    with connect(address, subprotocols=[Subprotocol(SUBPROTOCOL)], additional_headers=headers) as ws:
        ws.send(msgpack(CAMERA))
        deadline = time.monotonic() + TIMEOUT
        robot = 0
        while robot < 3 and time.monotonic() < deadline:
            frame = ws.recv(timeout=TIMEOUT)
            assert isinstance(frame, bytes)
            robot += sum(str(m.get("name", "")).startswith("/robot") for m in decode_frame(frame))
        assert robot >= 3, "no robot frames through the proxy's websocket"


def msgpack(message: dict[str, Any]) -> bytes:
    return msgspec.msgpack.encode(message)
