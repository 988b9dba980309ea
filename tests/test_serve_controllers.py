"""`mm-lab serve --controller a.py --controller b.py`: both files in both dropdowns, each reloaded on save.

A teacher runs one submission and another as the twin. Without a browser: a raw websocket client
(tests/viser_wire.py) keeps the page open; the simulation is read with `runner.query`.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator
from pathlib import Path

import polling
import pytest
from live_app import panel, shared
from viser_wire import WireClient, WireSwarm

from app.cli import build_parser, main
from app.sim import controller_files
from app.sim.scenario import Scenario
from app.ui.panel.panels import set_value
from app.ui.server import AppServer

ROOT = Path(__file__).resolve().parents[1]
THEOREM_2 = (ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py").read_text()
wait_for = functools.partial(polling.wait_for, timeout=15.0)
ALICE, BOB = "alice's Theorem 2", "bob's Theorem 2"


def save(path: Path, source: str) -> None:
    """Write the file as an editor saves it (a new modification time, even within one clock tick)."""
    before = path.stat().st_mtime_ns if path.exists() else 0
    path.write_text(source)
    if path.stat().st_mtime_ns == before:
        os.utime(path, ns=(before + 1_000_000, before + 1_000_000))


def options(client: WireClient, label: str) -> tuple[str, ...]:
    """A dropdown's options as the browser has them (creation message, then updates)."""
    try:
        uuid = client.find(label, "GuiDropdownMessage")
    except KeyError:  # not received yet
        return ()
    return tuple(client.props.get(uuid, {}).get("options", client.widgets[uuid]["props"]["options"]))


@pytest.fixture
def two(tmp_path: Path) -> Iterator[tuple[Path, Path]]:
    """Two submissions offered as serve offers them; nothing offered after the test."""
    a, b = tmp_path / "alice.py", tmp_path / "bob.py"
    save(a, THEOREM_2.replace("my force estimator (Theorem 2)", ALICE))
    save(b, THEOREM_2.replace("my force estimator (Theorem 2)", BOB))
    controller_files.offer([a, b])
    yield a, b
    controller_files.offer([])


def test_both_files_are_in_both_dropdowns_and_the_twin_reloads_on_save(
    two: tuple[Path, Path], swarm: WireSwarm
) -> None:
    a, b = two
    app = AppServer(Scenario(controller=str(a)), port=0, lessons=[], wait_for_client=False).start()
    try:
        (client,) = swarm.connect(app.urls()[0])
        labels = (f"{ALICE} (alice.py)", f"{BOB} (bob.py)")
        for dropdown in ("controller", "compare with"):
            offered = functools.partial(lambda d: set(labels) <= set(options(client, d)), dropdown)
            wait_for(offered, what=f"both files in {dropdown}")
        session, p = shared(app), panel(app).panels
        set_value(p.compare, labels[1])
        wait_for(lambda: (tw := session.runner.snapshot.twin) is not None and tw.row[0] > 0.5, what="bob as the twin")
        assert session.commands.compare == str(b) and session.commands.scenario.controller == str(a)
        generation = session.runner.snapshot.generation
        save(b, THEOREM_2.replace("my force estimator (Theorem 2)", "bob's second try"))
        wait_for(lambda: "bob's second try (bob.py)" in options(client, "compare with"), what="bob's new name")
        wait_for(lambda: session.runner.snapshot.generation > generation, what="the restart on bob's save")
        generation = session.runner.snapshot.generation
        save(a, THEOREM_2.replace("my force estimator (Theorem 2)", "alice's second try"))
        wait_for(lambda: session.runner.snapshot.generation > generation, what="the restart on alice's save")
        wait_for(lambda: "alice's second try (alice.py)" in options(client, "controller"), what="alice's new name")
    finally:
        app.stop()


def test_serve_takes_controller_again_and_again_and_refuses_a_file_that_does_not_load(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good, broken = tmp_path / "good.py", tmp_path / "broken.py"
    save(good, THEOREM_2)
    broken.write_text("def control(obs)\n")
    args = build_parser().parse_args(["serve", "--controller", str(good), "--controller", "adaptive"])
    assert args.controller == str(good) and args.controllers == [str(good), "adaptive"]
    run_args = build_parser().parse_args(["run", "--controller", str(good), "--controller", "adaptive"])
    assert run_args.controller == "adaptive"  # run keeps one controller: the last given, as before
    try:
        with pytest.raises(SystemExit) as info:
            main(["serve", "--controller", str(good), "--controller", str(broken), "--port", "0"])
        assert info.value.code == 2 and f"{broken}:1: syntax error" in capsys.readouterr().err
    finally:
        controller_files.offer([])
