"""Reading recordings back (app.sim.recording_io): exact round trips, and one clear error per bad file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.sim.recorder import COLUMNS, Recording
from app.sim.recording_io import RecordingFileError, parse_recording, read_recording
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.ui.panel.export import _recording as live_download


@pytest.fixture(scope="module")
def recording() -> Recording:
    """A short Theorem 3 run under a square force (its F jumps: values of every sign and size)."""
    return Simulation(Scenario(duration=1.5, force="square", force_period=1.0)).run()


@pytest.fixture(scope="module")
def csv_bytes(recording: Recording, tmp_path_factory: pytest.TempPathFactory) -> bytes:
    path = tmp_path_factory.mktemp("rec") / "run.csv"
    recording.write_csv(path)
    return path.read_bytes()


def _written(tmp_path: Path, rec: Recording, name: str = "run.csv") -> Path:
    path = tmp_path / name
    rec.write_csv(path)
    return path


def test_round_trip_gives_the_rows_and_scenario_exactly(recording: Recording, tmp_path: Path) -> None:
    path = _written(tmp_path, recording)
    run = read_recording(path)
    # the file holds each value to 10 significant digits: what is read is exactly what was written
    assert run.recording.data.shape == recording.data.shape
    expected = np.vectorize(lambda v: float(f"{v:.10g}"))(recording.data)
    assert np.array_equal(run.recording.data, expected)
    assert np.allclose(run.recording.data, recording.data, rtol=1e-9, atol=1e-300)
    assert run.recording.scenario == json.loads(json.dumps(recording.scenario))  # tuples come back as lists
    assert run.scenario == Scenario.from_dict(recording.scenario)
    assert (run.recording.status, run.recording.message) == (recording.status, recording.message)
    assert run.duration == pytest.approx(1.5)
    # and writing what was read reproduces the file byte for byte
    again = _written(tmp_path, run.recording, "again.csv")
    assert again.read_bytes() == path.read_bytes()


def test_app_download_and_stopped_runs_read_back(recording: Recording, tmp_path: Path) -> None:
    """The app's Download CSV (a rolling window, t0 > 0) and a run that stopped early are recordings too."""
    rows = recording.data[50:]
    download = live_download(rows, Scenario.from_dict(recording.scenario), None, "live run", np.ones(8))
    run = read_recording(_written(tmp_path, download, "live.csv"))
    assert run.recording.data[0, 0] == pytest.approx(0.5) and run.recording.message == download.message
    stopped = Recording(recording.data[:40], recording.scenario, "diverged", "K too stiff for RK4")
    run = read_recording(_written(tmp_path, stopped, "stopped.csv"))
    assert run.recording.status == "diverged" and run.recording.data.shape[0] == 40


def _lines(data: bytes) -> list[str]:
    return data.decode().split("\n")


def _header_index(data: bytes) -> int:
    return next(i for i, line in enumerate(_lines(data)) if line.startswith("t,"))


def _edit(data: bytes, i: int, new: str) -> bytes:
    lines = _lines(data)
    lines[i] = new
    return "\n".join(lines).encode()


BAD_FILES = {
    "binary": lambda d: bytes(range(256)) * 4,
    "not a recording": lambda d: b"name,age\nada,36\n",
    "empty": lambda d: b"",
    "no scenario line": lambda d: b"\n".join(line for line in d.split(b"\n") if not line.startswith(b"# scenario")),
    "scenario not JSON": lambda d: d.replace(b'# scenario: {"K"', b'# scenario: {K"'),
    "scenario not valid": lambda d: d.replace(b'"controller": "adaptive"', b'"controller": "psychic"'),
    "renamed column": lambda d: d.replace(b",tau_1,", b",tau_one,", 1),
    "missing columns": lambda d: _edit(d, _header_index(d), ",".join(COLUMNS[:-3])),
    "reordered columns": lambda d: _edit(d, _header_index(d), ",".join((COLUMNS[1], COLUMNS[0], *COLUMNS[2:]))),
    "header only": lambda d: b"\n".join(d.split(b"\n")[: _header_index(d) + 1]) + b"\n",
    "cut mid-row": lambda d: d[: len(d) - 300],
    "cut at a row's end": lambda d: b"\n".join(d.split(b"\n")[: _header_index(d) + 20]) + b"\n",
    "short row": lambda d: _edit(d, _header_index(d) + 5, ",".join(_lines(d)[_header_index(d) + 5].split(",")[:30])),
    "not a number": lambda d: _edit(d, _header_index(d) + 5, "x" + _lines(d)[_header_index(d) + 5][1:]),
    "time going back": lambda d: _edit(d, _header_index(d) + 5, _lines(d)[_header_index(d) + 2]),
}


@pytest.mark.parametrize("kind", BAD_FILES)
def test_bad_files_give_one_clear_error(kind: str, csv_bytes: bytes) -> None:
    with pytest.raises(RecordingFileError) as info:
        parse_recording(BAD_FILES[kind](csv_bytes), "bad.csv")
    message = str(info.value)
    assert "bad.csv" in message and "\n" not in message and len(message) < 240, message


@pytest.mark.parametrize("kind", ["binary", "no scenario line", "cut mid-row", "renamed column"])
def test_publish_exits_2_with_one_line(
    kind: str, csv_bytes: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.csv"
    path.write_bytes(BAD_FILES[kind](csv_bytes))
    with pytest.raises(SystemExit) as info:
        main(["publish", str(path), "--out", str(tmp_path / "page.html")])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("mm-lab: error:") and "bad.csv" in err, err
    assert not (tmp_path / "page.html").exists()


def test_publish_refuses_a_missing_file_and_overwriting_the_csv(
    csv_bytes: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = tmp_path / "r.csv"
    csv.write_bytes(csv_bytes)
    for argv in (["publish", str(tmp_path / "nope.csv")], ["publish", str(csv), "--out", str(csv)]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert csv.read_bytes() == csv_bytes
