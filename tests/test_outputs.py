"""No command leaves a 0-byte or half-written file (issue 17, item 5; classroom rule 6).

`app.atomic` writes every output under a temporary name beside it and renames it when complete;
`check_writable` tests the folder without creating the output. Each test fails on the code that
opened the output with "a" before the run and wrote it in place.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app import atomic
from app.cli import main
from app.errors import MMLabError
from app.sim.recorder import COLUMNS, Recording
from app.sim.scenario import Scenario


def _recording(n: int = 50) -> Recording:
    rows = np.zeros((n, len(COLUMNS)))
    rows[:, 0] = 0.01 * np.arange(n)
    return Recording(rows, Scenario(duration=0.5).to_dict(), "ok", "completed")


def test_a_write_that_fails_leaves_the_old_file_and_no_temporary_one(tmp_path: Path) -> None:
    out = tmp_path / "out.txt"
    out.write_text("the old contents\n")
    with pytest.raises(RuntimeError, match="disk full"), atomic.atomic_open(out) as fh:
        fh.write("half of the new")
        raise RuntimeError("disk full")
    assert out.read_text() == "the old contents\n" and sorted(tmp_path.iterdir()) == [out]


def test_a_complete_write_replaces_the_file_with_the_umasks_mode(tmp_path: Path) -> None:
    out = tmp_path / "page.html"
    atomic.write_bytes(out, b"<!doctype html>")
    plain = tmp_path / "plain"
    plain.write_bytes(b"")  # what open() makes under this process's umask
    assert out.read_bytes() == b"<!doctype html>" and sorted(p.name for p in tmp_path.iterdir()) == [
        "page.html",
        "plain",
    ]
    assert stat.S_IMODE(out.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)


def test_check_writable_creates_nothing_and_names_what_is_wrong(tmp_path: Path) -> None:
    atomic.check_writable(tmp_path / "run.csv")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(MMLabError, match="no folder"):
        atomic.check_writable(tmp_path / "missing" / "run.csv")
    with pytest.raises(MMLabError, match="it is a folder"):
        atomic.check_writable(tmp_path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_check_writable_refuses_a_read_only_folder(tmp_path: Path) -> None:
    tmp_path.chmod(0o500)
    try:
        with pytest.raises(MMLabError, match="cannot write"):
            atomic.check_writable(tmp_path / "run.csv")
    finally:
        tmp_path.chmod(0o700)


def test_a_csv_cut_by_an_error_mid_write_is_never_left(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "run.csv"

    def savetxt_then_fail(fh: Any, data: np.ndarray, **kwargs: Any) -> None:
        real_savetxt(fh, data[:10], **kwargs)
        raise OSError(28, "No space left on device")

    real_savetxt = np.savetxt
    monkeypatch.setattr(np, "savetxt", savetxt_then_fail)
    with pytest.raises(OSError, match="No space"):
        _recording().write_csv(out)
    assert list(tmp_path.iterdir()) == []


def test_run_refused_after_its_output_checks_leaves_no_file(tmp_path: Path) -> None:
    """`--tol-position -1` is refused after --out and --summary were checked: neither may exist then."""
    argv = ["run", "--duration", "0.1", "--out", str(tmp_path / "r.csv"), "--summary", str(tmp_path / "s.json")]
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--tol-position", "-1", "--quiet"])
    assert exit_.value.code == 2 and list(tmp_path.iterdir()) == []


def test_publish_that_fails_while_drawing_leaves_no_page(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _recording().write_csv(tmp_path / "run.csv")

    def broken(*args: object, **kwargs: object) -> bytes:
        raise RuntimeError("the page could not be drawn")

    monkeypatch.setattr("app.ui.publish.publish_html", broken)
    with pytest.raises(RuntimeError, match="could not be drawn"):
        main(["publish", str(tmp_path / "run.csv"), "--out", str(tmp_path / "run.html"), "--quiet"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]


def test_run_writes_whole_outputs(tmp_path: Path) -> None:
    argv = ["run", "--duration", "0.2", "--out", str(tmp_path / "r.csv"), "--summary", str(tmp_path / "s.json")]
    assert main([*argv, "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "s.json"]
    assert json.loads((tmp_path / "s.json").read_text())["scenario"]["duration"] == 0.2
    assert (tmp_path / "r.csv").read_text().rstrip("\n").split("\n")[-1].startswith("0.2,")


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["sweep", "--vary", "k=50,100", "--runs-dir"], "--runs-dir"),
        (["grade", "lessons/exercises/solutions", "--lesson", "5", "--results-dir"], "--results-dir"),
    ],
)
def test_an_output_folder_that_cannot_be_made_is_one_line_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], flag: str
) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as info:
        main([*argv, str(blocker / "runs"), "--out", str(tmp_path / "out.csv")])
    assert info.value.code == 2 and f"{flag}: cannot create {blocker / 'runs'}" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
