"""A recording whose last rows hold nan or inf (a diverged run) replays and publishes (issue 17, item 5).

The rows from the first one whose pose is not finite are dropped when the file is read, with a note
(replay box, published page, publish's output); a file with nothing finite to draw is refused with
one line. Before: `ValueError: math domain error` in `scene.update_robot` and `status.warnings_for`
on every frame of such a row, and publish's traceback after a 0-byte page.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from live_app import panel, shared

from app.cli import main
from app.sim.recorder import COLUMN_INDEX as C
from app.sim.recording_io import RecordingFileError, read_recording
from app.ui.panel.status import status_markdown, warnings_for
from app.ui.run.replay import ReplayThread
from app.ui.server import AppServer

#: The first row (0-based, of 101) that is not finite, and its time [s].
FIRST_BAD, T_BAD = 80, 0.8


def _poisoned(path: Path, source: Path, column: str, value: str, first: int = FIRST_BAD) -> Path:
    """`source`'s rows with `column` = value from row `first` on (as a run that blew up writes them)."""
    lines = source.read_text().split("\n")
    header = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    k = lines[header].split(",").index(column)
    for i in range(header + 1 + first, len(lines) - 1):
        fields = lines[i].split(",")
        fields[k] = value
        lines[i] = ",".join(fields)
    path.write_text("\n".join(lines))
    return path


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("diverged") / "clean.csv"
    assert main(["run", "--duration", "1", "--out", str(path), "--quiet"]) == 0
    return path


@pytest.fixture(scope="module")
def diverged(clean: Path) -> Path:
    path = _poisoned(clean.with_name("diverged.csv"), clean, "theta_1", "inf")
    return _poisoned(path, path, "x_c", "nan", FIRST_BAD + 5)


def test_the_rows_up_to_the_first_that_is_not_finite_are_kept_with_a_note(clean: Path, diverged: Path) -> None:
    run = read_recording(diverged)
    data, whole = run.recording.data, read_recording(clean).recording.data
    assert data.shape[0] == FIRST_BAD and np.array_equal(data, whole[:FIRST_BAD])
    assert run.cut is not None and f"t = {T_BAD:.3f} s" in run.cut and "theta_1 = inf" in run.cut
    assert read_recording(clean).cut is None


def test_a_file_with_nothing_finite_to_draw_is_refused_with_one_line(clean: Path, tmp_path: Path) -> None:
    bad = _poisoned(tmp_path / "nothing.csv", clean, "y_ee", "-inf", first=0)
    with pytest.raises(RecordingFileError, match=r"nothing.csv line \d+: y_ee = -inf in its first row") as info:
        read_recording(bad)
    assert "\n" not in str(info.value)


def test_the_status_line_warns_of_nothing_on_a_row_that_is_not_finite(clean: Path) -> None:
    server = AppServer(port=0, lessons=[], wait_for_client=False, replay=read_recording(clean)).start()
    try:
        snap = shared(server).runner.snapshot
        row = snap.row.copy()
        row[C["theta_2"]] = np.inf
        limits = shared(server).arm_limits
        assert warnings_for(dataclasses.replace(snap, row=row), limits) == []
        shared(server).scene.update_robot(dataclasses.replace(snap, row=row))  # the pose last drawn stays
    finally:
        server.stop()


def test_a_diverged_recording_replays_to_its_end_without_an_error(diverged: Path) -> None:
    server = AppServer(port=0, lessons=[], wait_for_client=False, replay=read_recording(diverged)).start()
    try:
        session, seat = shared(server), panel(server)
        runner = session.runner
        assert isinstance(runner, ReplayThread)
        assert runner.span[1] == pytest.approx(T_BAD - 0.01)
        for t in (0.5, T_BAD, 10.0):  # scrubs: the last one past the file's end, clamped to its last finite row
            session.commands.timeline.scrub(t)
            session.render()
            seat.update_status(runner.snapshot, session.arm_limits)
        assert np.isfinite(runner.snapshot.row).all()
        assert "End of the recording" in str(seat.panels.status.content)
        assert seat.replay is not None and "not finite" in str(seat.replay.text.content)
        line = status_markdown(runner.snapshot, session.arm_limits)
        assert "0.79 s of 0.79 s" in line and server.render_loop.errors == 0
    finally:
        server.stop()


def _page_data(html: str) -> dict[str, object]:
    found = re.search(r'<script type="application/json" id="mmlab-data">(.*?)</script>', html, re.S)
    assert found is not None
    return dict(json.loads(found.group(1)))


def test_publish_draws_what_is_finite_and_says_what_it_left_out(
    diverged: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "diverged.html"
    assert main(["publish", str(diverged), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert re.search(
        r"note: diverged.csv: its rows from t = 0.800 s on are not finite \(line \d+: theta_1 = inf\)", printed
    )
    data = _page_data(out.read_text(encoding="utf-8"))
    t = np.array(data["t"])
    assert t.shape == (FIRST_BAD,) and t[-1] == pytest.approx(T_BAD - 0.01)
    assert "not finite" in str(data["status"])
