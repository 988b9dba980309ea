"""`mm-lab sweep`: `mm-lab run` over a grid or random draws of its options, on local cores or a Dask cluster."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import itertools
import re
import sys
import time
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from app.atomic import atomic_open
from app.cli.common import check_output_dir, check_writable, engine_for, warn_if_compiling
from app.cli.scenario_options import add_scenario_options
from app.errors import MMLabError

if TYPE_CHECKING:
    from app.cli.vary import ScenarioOptions
    from app.sim.sweep import PlannedTasks, SweepTask, TaskList
    from app.sim.sweep_space import Axis

#: Points made at planning time to check them (a bad combination of values: exit 2 before anything
#: runs); the others are made as they run, and one that is bad after all is an error row.
CHECKED_POINTS = 200
#: Columns --metric may map (converged as 0/1).
FIGURE_METRICS: tuple[str, ...] = ("e_ee_final", "e_ee_rms", "e_ee_max_tail", "f_err_final", "f_settle", "converged")


def register(sub: Any) -> None:
    """Add `sweep` to the subcommands."""
    from app.sim.sweep_metrics import Tolerances

    p = sub.add_parser("sweep", help="many runs over a grid or random draws of run options; a table and a figure")
    add_scenario_options(p)
    g = p.add_argument_group("sweep (the scenario options above give the base)")
    g.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="NAME=SPEC",
        help="NAME: a scenario option without its dashes (kf, k, lambda, force-x, payload, controller, ...); "
        "SPEC V1,V2,... adds a grid axis, LO:HI or LO:HI:log a range drawn --samples times",
    )
    g.add_argument("--samples", type=int, metavar="N", help="draws from the LO:HI ranges, seeded by --seed")
    g.add_argument("--out", metavar="FILE.csv", help="results, one row per run (default: standard output)")
    g.add_argument("--runs-dir", metavar="DIR", help="also write every run's CSV (as mm-lab run --out) there")
    engine = g.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=int, metavar="N", help="local processes (default: all cores)")
    engine.add_argument("--dask", metavar="tcp://HOST:PORT", help="run on a running Dask distributed scheduler")
    g.add_argument("--figure", metavar="FILE.png", help="heatmap of --metric over two varied options, line for one")
    g.add_argument("--metric", choices=FIGURE_METRICS, default="e_ee_rms", help="what --figure maps")
    tol = Tolerances()
    g.add_argument("--tol-position", type=float, default=tol.position, metavar="M", help="converged: |e| [m]")
    g.add_argument("--tol-force", type=float, default=tol.force, metavar="N", help="f_settle, converged [N]")
    g.add_argument("--tol-psi-rate", type=float, default=tol.psi_rate, metavar="R", help="converged: |dPsi_hat/dt|")
    g.add_argument("--tol-window", type=float, default=tol.window, metavar="S", help="e_ee_max_tail, converged [s]")
    g.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_sweep)


@dataclass(frozen=True)
class Plan:
    """A checked sweep: its tasks (made as they run), varied names, `# sweep:` record, figure marks and labels."""

    tasks: TaskList
    names: tuple[str, ...]
    record: dict[str, Any]
    marks: dict[str, float | str | None]
    labels: dict[str, str]


def _plan(args: argparse.Namespace) -> Plan:
    """Check the sweep and plan its runs without making them (their number first: too many is refused at once)."""
    from app.cli.vary import ScenarioOptions, namespace_of
    from app.sim.sweep import SweepTask
    from app.sim.sweep_metrics import Tolerances
    from app.sim.sweep_space import GridAxis, check_plan, parse_axis

    parsed = [parse_axis(spec) for spec in args.vary]
    runs = check_plan(parsed, args.samples)  # before any value is parsed or drawn
    options = ScenarioOptions()
    axes = [options.check_axis(axis) for axis in parsed]
    tol = Tolerances(args.tol_position, args.tol_force, args.tol_psi_rate, args.tol_window)
    if min(tol.position, tol.force, tol.psi_rate, tol.window) <= 0:
        raise MMLabError("tolerances must be > 0")
    base_ns = namespace_of(args, options)
    base, _ = options.run(base_ns, {})
    files = _controller_files(base.controller, axes)
    template = SweepTask(-1, {}, base, None, tol, bool(args.runs_dir), files=files)
    tasks = _tasks(args, options, base_ns, axes, runs, template)
    names = tuple(a.name for a in axes)
    if args.figure and len(names) > 2:
        raise MMLabError(f"--figure maps one or two varied options, not {len(names)}")
    marks = {
        a.name: options.paper_value(a.name, list(a.values) if isinstance(a, GridAxis) else [a.value(0.0)]) for a in axes
    }
    record = {
        "scenario": base.to_dict(),
        "urdf": args.urdf,
        "vary": list(args.vary),
        "samples": args.samples,
        "seed": args.seed or 0,
        "tolerances": dataclasses.asdict(tol),
        "runs": runs,
    }
    return Plan(tasks, names, record, marks, {n: options.label(n) for n in names})


def _check_unmade(
    options: ScenarioOptions, base_ns: argparse.Namespace, axes: list[Axis], first: Iterable[dict[str, str]]
) -> None:
    """What can be checked without making every run: each range's ends, the first points, every robot description.

    (Every grid value was checked by `check_axis`; an unreadable description: exit 2 now, not a
    column of failed runs.)
    """
    from app.model.robot import load_robot
    from app.sim.sweep_space import GridAxis, RangeAxis

    for axis in axes:
        if isinstance(axis, RangeAxis):
            for end in (axis.value(0.0), str(int(axis.hi)) if axis.integer else repr(float(axis.hi))):
                options.run(base_ns, {axis.name: end})
    for point in first:
        options.run(base_ns, point)
    urdfs = {getattr(base_ns, "urdf", None)}
    for axis in axes:
        if isinstance(axis, GridAxis):
            urdfs |= {getattr(options.namespace(base_ns, {axis.name: v}), "urdf", None) for v in axis.values}
    for urdf in urdfs:
        load_robot(urdf)


def _tasks(
    args: argparse.Namespace,
    options: ScenarioOptions,
    base_ns: argparse.Namespace,
    axes: list[Axis],
    runs: int,
    template: SweepTask,
) -> PlannedTasks:
    """The runs, each made as the engine takes it (planning 100 000 runs makes none); checked as far as can be first.

    A point whose values are valid alone but not together makes an error row; the others run.
    """
    from app.sim.sweep import PlannedTasks
    from app.sim.sweep_space import iter_points

    seed = args.seed or 0
    _check_unmade(options, base_ns, axes, itertools.islice(iter_points(axes, args.samples, seed), CHECKED_POINTS))

    def make(index: int, point: dict[str, str]) -> SweepTask:
        try:
            scenario, urdf = options.run(base_ns, point)
        except MMLabError as exc:  # values valid alone, not together: this row is an error, the others run
            return dataclasses.replace(template, index=index, point=point, refused=str(exc))
        return dataclasses.replace(template, index=index, point=point, scenario=scenario, urdf=urdf)

    return PlannedTasks(runs, lambda: iter_points(axes, args.samples, seed), make)


def _controller_files(base: str, axes: list[Any]) -> tuple[str, ...]:
    """The controller files this command line names (base and --vary controller=...), each checked to load."""
    from app.cli.common import trust_controller_file
    from app.control.controllers import is_controller_file
    from app.sim.sweep_space import GridAxis

    named = [base] + [v for a in axes if a.name == "controller" and isinstance(a, GridAxis) for v in a.values]
    files = dict.fromkeys(str(Path(n).resolve()) for n in named if is_controller_file(n))
    for path in files:
        trust_controller_file(path)  # exit 2 now, with the file's error, rather than a sweep of error rows
    return tuple(files)


def _run_file(runs_dir: Path, row: Any, width: int) -> Path:
    slug = "_".join(f"{k}-{v}" for k, v in row.point.items())
    return runs_dir / f"{row.index:0{width}d}_{re.sub(r'[^A-Za-z0-9.+-]+', '_', slug)[:120]}.csv"


def _check_outputs(args: argparse.Namespace) -> None:
    for out in (args.out, args.figure):
        if out:
            check_writable(Path(out))
    if args.runs_dir:
        check_output_dir("--runs-dir", args.runs_dir, "0.csv")


def cmd_sweep(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab sweep."""
    stack = contextlib.ExitStack()
    try:
        plan = _plan(args)
        _check_outputs(args)
        engine = engine_for("sweep", args, len(plan.tasks))
        if not args.dask:
            from app.control.controllers import is_controller_file

            files = "controller" in plan.names or is_controller_file(str(getattr(args, "controller", None) or ""))
            warn_if_compiling(args.quiet, controller_file=files)
        stack.enter_context(engine)  # a scheduler that does not answer: exit 2 within seconds
    except MMLabError as exc:
        parser.error(str(exc))
    with stack:
        if args.out:
            with atomic_open(args.out, newline="") as fh:  # an interrupted sweep keeps its finished rows
                result, counts, wall = _execute(args, plan, engine, fh)
        else:
            result, counts, wall = _execute(args, plan, engine, sys.stdout)
    if args.figure and result.rows:
        _draw(args, plan, result.rows)
    if not args.quiet:
        _report(len(result.rows), len(plan.tasks), counts, wall, engine.name, args)
    return 130 if result.interrupted else 0


def _execute(args: argparse.Namespace, plan: Plan, engine: Any, out: TextIO) -> tuple[Any, Counter[str], float]:
    """Run the plan on the (entered) engine, writing rows as they come; the result, statuses, wall time."""
    from app.sim.sweep import run_sweep
    from app.sim.sweep_table import SweepWriter

    writer = SweepWriter(out, plan.names, plan.record)
    show = sys.stderr.isatty() and not args.quiet
    counts: Counter[str] = Counter()
    width = len(str(len(plan.tasks) - 1))
    t0 = time.perf_counter()

    def on_row(row: Any) -> None:
        counts[row.status] += 1
        if row.recording is not None:
            row.recording.write_csv(_run_file(Path(args.runs_dir), row, width))
        writer.add(dataclasses.replace(row, recording=None))
        if show:
            _progress(sum(counts.values()), len(plan.tasks), counts)

    result = run_sweep(plan.tasks, engine, on_row=on_row)
    errors = Counter(r.message.splitlines()[0] for r in result.rows if r.status == "error" and r.message)
    for message, n in errors.most_common(3):  # an error row has no message column: say it once here
        print(f"mm-lab sweep: {n} run(s) failed: {message}", file=sys.stderr)
    writer.close()
    if show and result.interrupted:
        sys.stderr.write("\n")
    return result, counts, time.perf_counter() - t0


def _progress(done: int, total: int, counts: Counter[str]) -> None:
    width = 30
    filled = round(width * done / total)
    failed = done - counts["ok"]
    note = f", {failed} stopped early or failed" if failed else ""
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs{note}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def _report(done: int, total: int, counts: Counter[str], wall: float, engine: str, args: argparse.Namespace) -> None:
    others = ", ".join(f"{s} {n}" for s, n in sorted(counts.items()) if s != "ok")
    status = f" ({done - counts['ok']} not ok: {others})" if others else ""
    cut = f" of {total} (interrupted: the rows done are kept)" if done < total else ""
    rate = done / wall if wall > 0 else 0.0
    wrote = ", ".join(p for p in (args.out, args.figure, args.runs_dir) if p)
    print(
        f"mm-lab sweep: {done} runs{cut} in {wall:.1f} s ({rate:.2f} runs/s) on {engine}{status}"
        + (f"; wrote {wrote}" if wrote else ""),
        file=sys.stderr,
    )


def _draw(args: argparse.Namespace, plan: Plan, rows: list[Any]) -> None:
    from app.sim.sweep_table import table_of
    from app.sweep_figure import save_sweep_figure

    table = table_of(rows, plan.names, plan.record)
    save_sweep_figure(table, args.metric, Path(args.figure), plan.marks, plan.labels)
