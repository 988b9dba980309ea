"""A controller file's run publishes, and *Download page* works under `serve --controller` (issue 17, item 6).

The page names the file and its `name` as recorded and never loads it: the file is replaced, after
the run, by one that would leave a mark (and stop the process) if it were imported. Before: exit 2
`unknown controller '…/ctrl.py'` and a 0-byte page.
"""

from __future__ import annotations

import functools
import json
import re
import shutil
from pathlib import Path
from typing import Any

import polling
from viser_wire import WireSwarm

from app.cli import main
from app.sim import controller_files
from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

SOLUTION = Path(__file__).parents[1] / "lessons" / "exercises" / "solutions" / "05_force_estimation.py"
NAME = "my force estimator (Theorem 2)"  #: the solution file's `name`
wait_for = functools.partial(polling.wait_for, timeout=30.0)


def _page_data(html: str) -> dict[str, Any]:
    found = re.search(r'<script type="application/json" id="mmlab-data">(.*?)</script>', html, re.S)
    assert found is not None, "no page data"
    return dict(json.loads(found.group(1)))


def _booby_trap(path: Path) -> Path:
    """Replace a controller file by one that marks `path`.imported and exits if anything imports it."""
    mark = path.with_suffix(".imported")
    path.write_text(f"import pathlib, os\npathlib.Path({str(mark)!r}).write_text('loaded')\nos._exit(3)\n")
    return mark


def test_a_controller_file_run_publishes_without_loading_the_file(tmp_path: Path) -> None:
    ctrl = tmp_path / "ctrl.py"
    shutil.copy(SOLUTION, ctrl)
    csv, page = tmp_path / "s.csv", tmp_path / "s.html"
    assert main(["run", "--controller", str(ctrl), "--duration", "1", "--out", str(csv), "--quiet"]) == 0
    mark = _booby_trap(ctrl)
    assert main(["publish", str(csv), "--out", str(page), "--quiet"]) == 0
    assert not mark.exists()
    data = _page_data(page.read_text(encoding="utf-8"))
    controller = dict(data["scenario"])["controller"]
    assert controller == f"{NAME}: the controller file ctrl.py (as recorded; not loaded)"
    assert str(data["title"]).startswith(NAME) and str(data["status"]).startswith("✓ Run completed")
    assert len(data["t"]) == 101 and [c["title"][:8] for c in data["charts"]] == ["Tracking", "Force F ", "Torques "]


def test_a_recording_naming_a_file_without_its_name_line_still_publishes(tmp_path: Path) -> None:
    csv = tmp_path / "old.csv"
    assert main(["run", "--duration", "0.5", "--controller", "estimated", "--out", str(csv), "--quiet"]) == 0
    text = csv.read_text().replace(
        '"controller": "estimated"', f'"controller": {json.dumps(str(tmp_path / "gone.py"))}'
    )
    csv.write_text(text)
    assert main(["publish", str(csv), "--out", str(tmp_path / "old.html"), "--quiet"]) == 0
    data = _page_data((tmp_path / "old.html").read_text(encoding="utf-8"))
    assert "the controller file gone.py (as recorded; not loaded)" in dict(data["scenario"])["controller"]


def test_download_page_under_serve_controller(tmp_path: Path, swarm: WireSwarm) -> None:
    ctrl = tmp_path / "ctrl.py"
    shutil.copy(SOLUTION, ctrl)
    controller_files.trust(ctrl)  # what `mm-lab serve --controller ctrl.py` does first
    rates = Rates(scene=10.0, camera=5.0, plots=2.0, paths=1.0, status=4.0)
    lab = AppServer(Scenario(controller=str(ctrl)), port=0, lessons=[], rates=rates).start()
    try:
        (client,) = swarm.connect(lab.urls()[0], 1)
        wait_for(lambda: client.has("Download page"), what="the panel")
        wait_for(lambda: lab.mode.sessions()[0].runner.snapshot.t > 0.5, what="0.5 s of the file's run")
        before = set(client.downloads)
        swarm.set_value(client, client.find("Download page"), True)
        page = wait_for(
            lambda: next((d for k, d in client.downloads.items() if k not in before and d.complete), None),
            what="the page",
        )
        assert page.filename.endswith(".html")
        data = _page_data(page.content.decode("utf-8"))
        assert dict(data["scenario"])["controller"] == f"{NAME}: the controller file ctrl.py (as recorded; not loaded)"
        assert str(data["status"]).startswith("● Live run") and len(data["t"]) > 40
        assert "download failed" not in client.shown_text() and lab.render_loop.errors == 0
    finally:
        lab.stop()
