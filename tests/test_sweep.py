"""`mm-lab sweep`: points, metrics, the table, engines (serial, local processes, a real Dask cluster)."""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from ctrl_c import ctrl_c_default
from dask_cluster import ENV, free_port, local_cluster

from app.cli import build_parser, main
from app.cli.reference import expand
from app.cli.scenario_options import scenario_from_args
from app.cli.vary import ScenarioOptions
from app.errors import ConfigError
from app.sim.recorder import read_csv
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.sim.sweep import SweepTask, run_sweep
from app.sim.sweep_engines import SerialEngine
from app.sim.sweep_metrics import Tolerances, f_settle, run_metrics
from app.sim.sweep_space import RangeAxis, parse_axis, sweep_points
from app.sim.sweep_table import RESULT_COLUMNS, read_sweep

ROOT = Path(__file__).resolve().parents[1]

#: Columns that depend on where and how fast a run ran, not on what it computed.
WHERE = ("wall_s", "worker")


def _sweep(tmp_path: Path, *argv: str, name: str = "out.csv") -> tuple[int, Path]:
    out = tmp_path / name
    code = main(["sweep", "--duration", "2", "--quiet", "--out", str(out), *argv])
    return code, out


def _what(table_path: Path) -> list[dict[str, str]]:
    """The rows without the columns that say where and how fast they ran."""
    return [{k: v for k, v in r.items() if k not in WHERE} for r in read_sweep(table_path).rows]


# -- points ----------------------------------------------------------------------------------------
def test_grid_axes_cross_first_slowest_and_keep_values_as_typed() -> None:
    axes = [parse_axis("k=50,100"), parse_axis("kf=1e-3,5e-3,1e-2")]
    points = sweep_points(axes)
    assert [tuple(p.values()) for p in points] == [
        (k, kf) for k in ("50", "100") for kf in ("1e-3", "5e-3", "1e-2")
    ]  # fmt: skip


def test_ranges_are_seeded_in_bounds_and_shared_by_every_grid_point() -> None:
    axes = [parse_axis("controller=estimated,adaptive"), parse_axis("payload=0:2"), parse_axis("kf=1e-4:1e-1:log")]
    a, b = sweep_points(axes, samples=400, seed=7), sweep_points(axes, samples=400, seed=7)
    assert a == b and len(a) == 800
    assert a != sweep_points(axes, samples=400, seed=8)
    payload = np.array([float(p["payload"]) for p in a[:400]])
    kf = np.array([float(p["kf"]) for p in a[:400]])
    assert payload.min() >= 0 and payload.max() <= 2 and abs(payload.mean() - 1) < 0.1  # U(0, 2): sd/sqrt(n) ~ 0.03
    assert kf.min() >= 1e-4 and kf.max() <= 1e-1 and abs(np.log10(kf).mean() + 2.5) < 0.15  # log-uniform
    assert [p["payload"] for p in a[:400]] == [p["payload"] for p in a[400:]]  # common random numbers
    assert float(a[0]["payload"]) == float(repr(float(a[0]["payload"])))  # the text reproduces the draw


def test_integer_ranges_draw_every_whole_number() -> None:
    draws = {RangeAxis("seed", 0, 3, integer=True).value(u) for u in np.linspace(0, 0.999, 200)}
    assert draws == {"0", "1", "2", "3"}


@pytest.mark.parametrize(
    ("specs", "samples", "message"),
    [
        (["kf="], None, "empty grid"),
        (["kf=1,,2"], None, "empty grid"),
        (["kf"], None, "expected NAME="),
        (["kf=1:x"], None, "not a number"),
        (["kf=2:1"], 3, "range is empty"),
        (["kf=0:1:log"], 3, "LO > 0"),
        (["kf=0:1"], None, "give --samples"),
        (["kf=1,2"], 3, "--samples needs a range"),
        (["kf=1,2", "kf=3"], None, "given twice"),
        ([], None, "nothing to sweep"),
    ],
)
def test_bad_axes_say_what_is_wrong(specs: list[str], samples: int | None, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        sweep_points([parse_axis(s) for s in specs], samples)


# -- names: the run parser's scenario options ---------------------------------------------------
def test_vary_names_are_the_run_options_and_mean_what_run_means() -> None:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    run = sub.choices["run"]
    run_options = {s[2:] for a in run._actions for s in a.option_strings[:1] if s.startswith("--")}
    options = ScenarioOptions()
    assert set(options.actions) <= run_options
    assert {"kf", "k", "lambda", "ku", "force-x", "force-y", "force-period", "payload", "param-scale"} <= set(
        options.actions
    )
    assert {"sensor-noise", "controller", "force", "trajectory"} <= set(options.actions)
    assert not set(options.actions) & {"out", "summary", "quiet", "tol-window"}  # outputs are not scenario options
    base = options.empty()
    for name, value, argv in [
        ("kf", "1e-3", ["--kf", "1e-3"]),
        ("lambda", "1 2 3 4", ["--lambda", "1", "2", "3", "4"]),
        ("force-x", "-30", ["--force-x", "-30"]),
        ("controller", "estimated", ["--controller", "estimated"]),
    ]:
        expected = scenario_from_args(run.parse_args(argv))
        assert options.run(base, {name: value})[0] == expected


def test_the_paper_values_are_found_from_the_scenario_defaults() -> None:
    options = ScenarioOptions()
    assert options.paper_value("k", ["50", "200"]) == 100.0
    assert options.paper_value("kf", ["1e-3"]) == 5e-3
    assert options.paper_value("controller", ["estimated"]) == "adaptive"
    assert options.label("kf").startswith("K_f")


# -- metrics ---------------------------------------------------------------------------------------
def test_f_settle_is_the_first_time_after_which_the_error_stays_small() -> None:
    t = np.arange(6.0)
    assert f_settle(t, np.array([5, 0.5, 2, 0.5, 0.2, 0.1]), 1.0) == 3.0
    assert f_settle(t, np.array([0.5, 0.5, 0.2, 0.5, 0.2, 0.1]), 1.0) == 0.0
    assert f_settle(t, np.array([5, 0.5, 0.2, 0.5, 0.2, 3]), 1.0) is None


def test_run_metrics_agree_with_the_recording() -> None:
    tol = Tolerances(window=1.0)
    rec = Simulation(Scenario(controller="estimated", duration=3.0)).run()
    m = run_metrics(rec, tol)
    t = rec.column("t")
    e_ee = np.hypot(rec.column("e_x_ee"), rec.column("e_y_ee"))
    f_err = np.hypot(rec.column("f_x") - rec.column("f_x_hat"), rec.column("f_y") - rec.column("f_y_hat"))
    assert m["e_ee_max_tail"] == pytest.approx(e_ee[t >= 2.0].max(), rel=1e-12)
    settle = m["f_settle"]
    assert isinstance(settle, float) and 0.5 < settle < 3.0  # Theorem 2: F_hat settles within 1 N in ~2 s
    assert f_err[t >= settle].max() <= 1.0 < f_err[t < settle].max()


# -- the command -----------------------------------------------------------------------------------
def test_a_gain_map_writes_rows_runs_and_a_figure(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    code, out = _sweep(
        tmp_path,
        *("--controller", "estimated", "--vary", "k=50,100", "--vary", "kf=1e-3,5e-3", "--workers", "1"),
        *("--runs-dir", str(runs), "--figure", str(tmp_path / "map.png"), "--metric", "f_settle"),
    )
    assert code == 0
    lines = out.read_text().splitlines()
    assert lines[1].startswith("# sweep: ") and '"vary": ["k=50,100", "kf=1e-3,5e-3"]' in lines[1]
    header = next(line for line in lines if not line.startswith("#"))
    assert header.split(",") == ["k", "kf", *RESULT_COLUMNS]
    table = read_sweep(out)
    assert table.sweep["scenario"]["controller"] == "estimated" and table.sweep["runs"] == 4
    assert [(r["k"], r["kf"]) for r in table.rows] == [("50", "1e-3"), ("50", "5e-3"), ("100", "1e-3"), ("100", "5e-3")]
    files = sorted(runs.glob("*.csv"))
    assert len(files) == 4 and files[3].name == "3_k-100_kf-5e-3.csv"
    rec = read_csv(files[3])
    assert rec.scenario["K"] == [100.0] and rec.scenario["Kf"] == [0.005]
    row = table.rows[3]
    e_ee = np.hypot(rec.column("e_x_ee"), rec.column("e_y_ee"))
    assert float(row["e_ee_final"]) == pytest.approx(e_ee[-1], rel=1e-8)
    assert all(r["status"] == "ok" and r["worker"] for r in table.rows)
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the file's base scenario replays with mm-lab run --from
    args = build_parser().parse_args(["run", "--from", str(out)])
    assert scenario_from_args(args) == Scenario(controller="estimated", duration=2.0)


def test_a_failed_run_is_a_row_and_the_sweep_goes_on(tmp_path: Path) -> None:
    code, out = _sweep(tmp_path, "--controller", "estimated", "--vary", "k=100,1e6", "--workers", "1")
    assert code == 0
    rows = read_sweep(out).rows
    assert [r["status"] for r in rows] == ["ok", "diverged"]
    assert rows[1]["f_settle"] == "" and rows[1]["converged"] == "false"


def test_monte_carlo_over_the_payload(tmp_path: Path) -> None:
    argv = (
        "--vary",
        "payload=0:2",
        "--samples",
        "3",
        "--seed",
        "4",
        "--workers",
        "1",
        "--figure",
        str(tmp_path / "mc.png"),
    )
    code, out = _sweep(tmp_path, *argv)
    assert code == 0
    payloads = [float(r["payload"]) for r in read_sweep(out).rows]
    assert len(payloads) == 3 and all(0 <= p <= 2 for p in payloads) and len(set(payloads)) == 3
    assert _what(out) == _what(_sweep(tmp_path, *argv, name="again.csv")[1])


def test_should_stop_ends_a_sweep_with_the_rows_done() -> None:
    tasks = [SweepTask(i, {"k": str(i)}, Scenario(duration=0.05)) for i in range(5)]
    seen: list[int] = []
    with SerialEngine() as engine:
        result = run_sweep(tasks, engine, on_row=lambda r: seen.append(r.index), should_stop=lambda: len(seen) >= 2)
    assert result.interrupted and [r.index for r in result.rows] == [0, 1] == seen


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--vary", "bogus=1,2"], "choose one of controller, trajectory, force, force-x"),
        (["--vary", "kf=abc,1"], "invalid float value: 'abc'"),
        (["--vary", "kf="], "empty grid"),
        (["--vary", "controller=0:1", "--samples", "2"], "LO:HI needs a numeric option"),
        (["--vary", "k=-1,2"], "K must be > 0"),
        (["--vary", "k=1,2", "--workers", "0"], "--workers must be >= 1"),
        (["--vary", "k=1,2", "--dask", "localhost"], "expected a scheduler address"),
        (["--vary", "k=1", "--vary", "kf=1", "--vary", "ku=1", "--figure", "x.png"], "one or two varied options"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv: list[str], says: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["sweep", *argv])
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and len(err.splitlines()) == 1 and says in err, err


def test_an_unreachable_scheduler_exits_2_with_one_line(tmp_path: Path) -> None:
    argv = ["-m", "app", "sweep", "--vary", "k=1,2", "--dask", f"tcp://127.0.0.1:{free_port()}"]
    out = subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=ENV, timeout=60, cwd=tmp_path)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "cannot reach a Dask scheduler" in out.stderr


def test_ctrl_c_keeps_the_rows_done(tmp_path: Path) -> None:
    out, runs = tmp_path / "cut.csv", tmp_path / "runs"
    # 12 runs of 200 s (about a second each here): the first run's file comes seconds before the last
    # (with 8 runs of 20 s the whole sweep took 0.4 s and sometimes ended before the Ctrl-C)
    values = ",".join(str(k) for k in range(50, 170, 10))
    argv = ["-m", "app", "sweep", "--vary", f"k={values}", "--duration", "200", "--workers", "2"]
    proc = subprocess.Popen(
        [sys.executable, *argv, "--out", str(out), "--runs-dir", str(runs)],
        env=ENV,
        start_new_session=True,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=ctrl_c_default,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not list(runs.glob("*.csv")):
            time.sleep(0.2)  # until the first run is done (--out appears whole when the sweep ends)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole process group
        _, err = proc.communicate(timeout=90)  # the workers end first; on a loaded machine that took > 30 s once
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    rows = read_sweep(out).rows
    assert proc.returncode == 130 and "interrupted" in err
    assert 1 <= len(rows) < 12 and all(r["status"] == "ok" for r in rows)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.csv", "runs"]  # no temporary file left


# -- engines: the same rows on every engine ----------------------------------------------------------
GRID = ("--controller", "estimated", "--vary", "kf=1e-3,5e-3", "--vary", "force-x=20,50", "--sensor-noise", "0.5")


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, str]]:
    code, out = _sweep(tmp_path_factory.mktemp("serial"), *GRID, "--workers", "1")
    assert code == 0
    return _what(out)


def test_two_local_processes_give_the_same_rows(tmp_path: Path, serial_rows: list[dict[str, str]]) -> None:
    code, out = _sweep(tmp_path, *GRID, "--workers", "2")
    assert code == 0 and _what(out) == serial_rows
    workers = {r["worker"] for r in read_sweep(out).rows}
    assert len(workers) == 2 and not any(w.endswith(f":{os.getpid()}") for w in workers)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A real scheduler and one `dask worker` with two worker processes on loopback; stopped scheduler last."""
    pytest.importorskip("distributed")
    with (tmp_path_factory.mktemp("dask") / "cluster.log").open("wb") as log, local_cluster(2, log) as address:
        yield address


def test_a_dask_cluster_gives_the_same_rows(
    tmp_path: Path, serial_rows: list[dict[str, str]], dask_cluster: str
) -> None:
    code, out = _sweep(tmp_path, *GRID, "--dask", dask_cluster)
    assert code == 0 and _what(out) == serial_rows
    workers = {r["worker"] for r in read_sweep(out).rows}
    assert len(workers) == 2 and not any(w.endswith(f":{os.getpid()}") for w in workers)
    table = read_sweep(out)
    assert all(math.isfinite(table.number(r, "e_ee_rms")) for r in table.rows)


def test_docs_synopsis_lists_every_sweep_flag_and_metric(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    usage = capsys.readouterr().out.split("options:")[0]
    scenario = {"--" + n for n in ScenarioOptions().actions}
    flags = set(re.findall(r"(--[a-z][a-z0-9-]*)", usage)) - {"--help"} - scenario
    synopsis = expand((ROOT / "docs" / "sweeps.md").read_text()).split("```text\n")[1].split("```")[0]
    assert flags == set(re.findall(r"(--[a-z][a-z0-9-]*)", synopsis)) - scenario
    metrics = re.search(r"--metric \{([a-z_,]+)\}", usage)
    assert metrics and f"[--metric {{{metrics.group(1)}}}]" in synopsis


def test_a_background_sweep_reports_progress_and_stops_between_runs() -> None:
    from app.sim.sweep_background import BackgroundSweep

    tasks = [SweepTask(i, {"k": str(50 + i)}, Scenario(K=(50.0 + i,), duration=0.2)) for i in range(3)]
    job = BackgroundSweep(tasks, SerialEngine()).start()
    assert job.join(timeout=60) and job.result is not None and not job.result.interrupted
    assert job.progress() == (3, 3) and [r.point["k"] for r in job.rows()] == ["50", "51", "52"]
    stopped = BackgroundSweep(tasks, SerialEngine())
    stopped.stop()  # before it starts: it ends after its first run
    stopped.start()
    assert stopped.join(timeout=60) and stopped.result is not None and stopped.result.interrupted
    assert stopped.progress() == (1, 3)


def test_a_seed_range_draws_whole_seeds_for_the_sensor_noise(tmp_path: Path) -> None:
    argv = ("--controller", "measured", "--sensor-noise", "2", "--vary", "seed=0:1000", "--samples", "3")
    code, out = _sweep(tmp_path, *argv, "--workers", "1")
    rows = read_sweep(out).rows
    assert code == 0 and all(r["seed"].isdigit() for r in rows)
    assert len({r["f_err_final"] for r in rows}) == 3  # different noise, different readings
