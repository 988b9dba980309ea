"""The live app's *Download page*: the live run as `mm-lab publish`'s offline page, for viewers too.

Browsers are raw websocket clients (tests/viser_wire.py); the page's data is read back from its
JSON script element and compared with a CSV downloaded at the same paused instant.
"""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import polling
from live_app import shared
from viser_wire import Download, WireClient, WireSwarm

from app.sim.recorder import read_csv
from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

TEST_RATES = Rates(scene=15.0, camera=5.0, plots=4.0, paths=1.0, status=4.0)
wait_for = functools.partial(polling.wait_for, timeout=30.0)


def _serving(**kwargs: Any) -> AppServer:
    return AppServer(Scenario(), port=0, lessons=[], rates=TEST_RATES, **kwargs).start()


def _connected(lab: AppServer, swarm: WireSwarm, n: int) -> list[WireClient]:
    clients = swarm.connect(lab.urls()[0], n)
    for c in clients:
        for label in ("Download page", "F_x [N]"):
            wait_for(functools.partial(c.has, label), what=f"the panel ({label}) on a client")
    return clients


def _download(swarm: WireSwarm, client: WireClient, button: str, suffix: str) -> Download:
    """Click `button` and wait for the complete file whose name ends in `suffix`."""
    before = set(client.downloads)
    swarm.set_value(client, client.find(button), True)
    return wait_for(
        lambda: next(
            (d for k, d in client.downloads.items() if k not in before and d.complete and d.filename.endswith(suffix)),
            None,
        ),
        what=f"the {suffix} download",
    )


def _page_data(html: str) -> dict[str, Any]:
    found = re.search(r'<script type="application/json" id="mmlab-data">(.*?)</script>', html, re.S)
    assert found is not None, "no chart data in the page"
    return dict(json.loads(found.group(1)))


def test_download_page_holds_the_rows_of_the_live_run(swarm: WireSwarm, tmp_path: Path) -> None:
    """Paused, the page and the CSV hold the same rows; the page is the publish player with the charts."""
    lab = _serving(mode="open")
    try:
        (c,) = _connected(lab, swarm, 1)
        swarm.set_value(c, c.find("F_x [N]"), 30.0)
        wait_for(lambda: shared(lab).runner.snapshot.t > 1.5, what="1.5 s of simulation")
        shared(lab).commands.set_paused(True)
        wait_for(lambda: shared(lab).runner.paused, what="the pause")
        csv = _download(swarm, c, "Download CSV", ".csv")
        page = _download(swarm, c, "Download page", ".html")
        assert page.filename == csv.filename.removesuffix(".csv") + ".html"
        (tmp_path / csv.filename).write_bytes(csv.content)
        rec = read_csv(tmp_path / csv.filename)
        html = page.content.decode("utf-8")
        assert html.lstrip().lower().startswith("<!doctype html") and "window.__VISER_EMBED_DATA__=" in html
        data = _page_data(html)
        assert rec.data.shape[0] > 100 and np.array_equal(data["t"], np.round(rec.column("t"), 6))
        force = next(ch for ch in data["charts"] if ch["title"].startswith("Force"))
        assert np.allclose(force["series"][0]["y"], rec.column("f_x"), rtol=1e-4)
        f_x = np.round(force["series"][0]["y"], 6)  # 50 N (the paper's) until the panel's 30 N arrived
        assert set(f_x) == {50.0, 30.0} and f_x[-1] == 30.0
        assert data["status"].startswith("● Live run") and dict(data["scenario"])["controller"].startswith("adaptive")
        assert "download failed" not in c.shown_text()
        assert lab.render_loop.errors == 0
    finally:
        lab.stop()


def test_a_locked_presenter_viewer_downloads_the_page(swarm: WireSwarm) -> None:
    lab = _serving(mode="presenter", passcode="4321")
    try:
        (viewer,) = _connected(lab, swarm, 1)
        button = viewer.find("Download page")
        wait_for(lambda: viewer.disabled(viewer.find("F_x [N]")), what="the viewer's panel locked")
        assert not viewer.disabled(button)
        wait_for(lambda: shared(lab).runner.snapshot.t > 1.0, what="1 s of simulation")
        page = _download(swarm, viewer, "Download page", ".html")
        data = _page_data(page.content.decode("utf-8"))
        t = np.array(data["t"])
        assert t.shape[0] > 50 and np.allclose(np.diff(t), 0.01)
        wait_for(lambda: f"sent {page.filename}" in viewer.shown_text(), what="the viewer's 'sent' notice")
    finally:
        lab.stop()
