"""Bounded sweeps (issue 17, item 7): a plan too big is refused at once, planning is cheap, workers fit the cores.

Planning is counted, not timed: the test counts the scenarios `mm-lab sweep` makes before its
first run (each costs ~0.15 ms, so 10 000 of them were the ~1.5 s a 10 000-run plan took), and a
plan over the limit must make none.
"""

from __future__ import annotations

import argparse
import itertools
import os
import time
from collections.abc import Iterator
from typing import Any

import pytest

from app.cli import build_parser, main
from app.cli import sweep as sweep_cli
from app.cli.common import engine_for
from app.cli.vary import ScenarioOptions
from app.sim.sweep import run_sweep
from app.sim.sweep_engines import AHEAD_PER_WORKER, LocalEngine, SerialEngine, available_cores
from app.sim.sweep_space import MAX_RUNS, count_runs, parse_axis, sweep_points

#: Scenarios a plan may make before its first run: the checked points and each range's two ends.
PLANNED_AT_MOST = sweep_cli.CHECKED_POINTS + 10


def grid(name: str, n: int) -> str:
    """--vary NAME=V1,...,Vn with n distinct positive values."""
    return f"{name}=" + ",".join(f"{1 + k / n:.6f}" for k in range(n))


@pytest.fixture
def made(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[int]]:
    """Counts the scenarios the sweep makes; past 1000 a plan is being materialised: fail at once."""
    calls = [0]
    run = ScenarioOptions.run

    def counted(self: ScenarioOptions, base: argparse.Namespace, point: dict[str, str]) -> Any:
        calls[0] += 1
        if calls[0] > 1000:
            raise AssertionError("the plan is being made point by point")
        return run(self, base, point)

    monkeypatch.setattr(ScenarioOptions, "run", counted)
    yield calls


@pytest.mark.parametrize(
    ("vary", "runs"),
    [
        (["kf=1e-4:1e-2:log", "--samples", "1000000"], 1_000_000),  # the typo
        ([grid("k", 1000), "--vary", grid("kf", 1000)], 1_000_000),  # the 1000 x 1000 grid
        ([grid("k", 300), "--vary", "kf=1e-4:1e-2", "--samples", "400"], 120_000),
    ],
    ids=["a million draws", "1000 x 1000 grid", "grid x draws"],
)
def test_a_plan_over_the_limit_is_refused_before_anything_runs(
    vary: list[str], runs: int, made: list[int], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["sweep", "--vary", *vary])
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and len(err.splitlines()) == 1, err
    assert f"{runs:,} runs" in err and f"{MAX_RUNS:,}" in err, err
    assert made[0] == 0  # not one scenario made, let alone run


def test_the_count_needs_no_points() -> None:
    axes = [parse_axis(grid("k", 1000)), parse_axis(grid("kf", 1000)), parse_axis("ku=0.1:1")]
    assert count_runs(axes, 10**9) == 10**15  # counted, never made
    assert count_runs(axes[:1]) == 1000
    assert len(sweep_points(axes[:1], limit=1000)) == 1000
    with pytest.raises(Exception, match="1,001 runs"):
        sweep_points([parse_axis(grid("k", 1001))], limit=1000)


@pytest.mark.parametrize(
    "vary",
    [["kf=1e-4:1e-2:log", "--samples", "10000"], [grid("k", 100), "--vary", grid("kf", 100)]],
    ids=["10 000 draws", "100 x 100 grid"],
)
def test_planning_10000_runs_makes_only_the_points_it_checks(
    vary: list[str], made: list[int], capsys: pytest.CaptureFixture[str]
) -> None:
    args = build_parser().parse_args(["sweep", "--vary", *vary])
    start = time.perf_counter()
    plan = sweep_cli._plan(args)
    planned = time.perf_counter() - start
    assert len(plan.tasks) == 10_000 and plan.record["runs"] == 10_000
    assert made[0] <= PLANNED_AT_MOST, f"{made[0]} scenarios made to plan 10 000 runs"
    # the tasks, made as they are taken, are the points in order
    points = sweep_points([parse_axis(v) for v in vary if "=" in v], args.samples, 0)
    first = list(itertools.islice(iter(plan.tasks), 3))
    assert [t.point for t in first] == points[:3] and [t.index for t in first] == [0, 1, 2]
    assert first[2].scenario.Kf != first[0].scenario.Kf or first[2].scenario.K != first[0].scenario.K
    with capsys.disabled():
        print(f"\n  planned 10 000 runs ({' '.join(vary)[:40]}...) in {planned:.3f} s, {made[0]} scenarios made")


def test_a_point_bad_only_in_combination_past_the_checked_ones_is_an_error_row() -> None:
    """Values checked alone and in the first points; a later bad combination is a row, the sweep goes on."""
    # each value is valid with the base; only the last point has force_period 0.005 s < 2 dt = 0.008 s
    args = build_parser().parse_args(
        ["sweep", "--duration", "0.05", "--vary", "force-period=1,0.005", "--vary", "dt=0.001,0.004"]
    )
    saved = sweep_cli.CHECKED_POINTS
    try:
        sweep_cli.CHECKED_POINTS = 1
        tasks = list(sweep_cli._plan(args).tasks)
    finally:
        sweep_cli.CHECKED_POINTS = saved
    assert [t.refused is None for t in tasks] == [True, True, True, False]
    assert "must be at least 2 dt" in str(tasks[3].refused)
    with SerialEngine() as engine:
        rows = run_sweep(tasks, engine).rows
    assert [r.status for r in rows] == ["ok", "ok", "ok", "error"] and "2 dt" in rows[3].message


def test_workers_above_the_cores_are_clamped_with_a_notice(capsys: pytest.CaptureFixture[str]) -> None:
    cores = available_cores()
    args = build_parser().parse_args(["sweep", "--vary", "k=1,2", "--workers", "1000"])
    engine = engine_for("sweep", args, 10_000)  # not entered: no process starts
    err = capsys.readouterr().err.strip()
    assert isinstance(engine, SerialEngine if cores == 1 else LocalEngine)
    assert getattr(engine, "workers", 1) == cores
    assert err == f"mm-lab sweep: --workers 1000 is more than the {cores} cores here; using {cores}"
    args = build_parser().parse_args(["sweep", "--vary", "k=1,2", "--workers", str(cores)])
    engine_for("sweep", args, 10_000)
    assert capsys.readouterr().err == ""  # as many as the cores: nothing to say


def _square(x: int) -> int:
    return x * x


def _die_at_3(x: int) -> int:
    if x == 3:
        os._exit(1)  # the worker process dies mid-sweep
    return x * x


def test_local_workers_take_runs_a_few_ahead_and_a_dead_worker_makes_error_rows() -> None:
    taken: list[int] = []

    def items() -> Iterator[int]:
        for i in range(40):
            taken.append(i)
            yield i

    with LocalEngine(2) as engine:
        results = engine.imap(_square, items())
        first = next(results)
        assert len(taken) <= AHEAD_PER_WORKER * 2  # not the whole plan at once
        done = [first, *results]
    assert sorted(done) == [(i, i * i) for i in range(40)]
    taken.clear()
    with LocalEngine(2) as engine:
        done = list(engine.imap(_die_at_3, items()))
    assert sorted(i for i, _ in done) == list(range(40))  # every run has its row, failed or not
    assert any(isinstance(r, Exception) for _, r in done)
