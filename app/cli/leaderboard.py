"""`mm-lab leaderboard SUBMISSIONS... --lesson N`: every submission on the same scenarios, ranked.

The scenarios are the lesson's, varied as a sweep varies them (`--vary NAME=LO:HI`, `--samples K`,
`--seed S`: the same draws for every submission) or read from `--scenarios FILE.json` (a list of
scenarios as `mm-lab run --summary` writes them). Each submission runs supervised, on the sweeps'
engines; writes a CSV and one offline HTML page.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.atomic import atomic_open, write_bytes, write_text
from app.cli.common import add_supervision_options, apply_supervision, check_writable, engine_for, warn_if_compiling
from app.csv_cells import text_cell
from app.errors import MMLabError

if TYPE_CHECKING:
    from app.leaderboard import Entry, LeaderJob
    from app.sim.scenario import Scenario

#: What --vary draws from when not told: the force's two components.
DEFAULT_VARY = ("force-x=20:80", "force-y=-40:40")


def register(sub: Any) -> None:
    """Add `leaderboard` to the subcommands."""
    from app.leaderboard import RANK_METRICS

    p = sub.add_parser("leaderboard", help="run every submission on the same scenarios and rank them")
    p.add_argument(
        "files", nargs="+", metavar="SUBMISSION", help="controller files, folders (Gradescope's export), globs"
    )
    p.add_argument("--lesson", required=True, metavar="LESSON", help="the lesson whose scenario is varied")
    p.add_argument("--scenarios", metavar="FILE.json", help="a JSON list of scenarios instead of drawn ones")
    p.add_argument(
        "--vary",
        action="append",
        metavar="NAME=SPEC",
        help=f"as mm-lab sweep --vary (default: {' '.join(DEFAULT_VARY)})",
    )
    p.add_argument("--samples", type=int, default=4, metavar="K", help="scenarios drawn; default %(default)s")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the draws; default %(default)s")
    p.add_argument("--duration", type=float, default=4.0, metavar="S", help="each run's; default %(default)g s")
    p.add_argument("--metric", choices=RANK_METRICS, default="e_ee_rms", help="what ranks (mean over the runs)")
    p.add_argument("--tie-metric", choices=RANK_METRICS, default="e_ee_final", help="what breaks ties")
    p.add_argument("--out", metavar="FILE.csv", help="the ranked table")
    p.add_argument("--html", metavar="FILE.html", help="one offline page: the table and a chart")
    p.add_argument("--anonymise", action="store_true", help="the page names submissions by number, not id")
    p.add_argument(
        "--replays",
        type=int,
        default=3,
        metavar="N",
        help="with --html, publish the first scenario's run of the top N as replays beside it; default %(default)s",
    )
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=int, metavar="N", help="local processes (default: all cores)")
    engine.add_argument("--dask", metavar="tcp://HOST:PORT", help="run on a running Dask distributed scheduler")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    add_supervision_options(p)
    p.set_defaults(func=cmd_leaderboard)


def _base(args: argparse.Namespace) -> Scenario:
    from app.cli.serve import resolve_lesson
    from app.lesson import discover_lessons

    slug = resolve_lesson(args.lesson)
    lesson = next(lesson for lesson in discover_lessons() if lesson.slug == slug)
    if not args.duration > 0:
        raise MMLabError(f"--duration must be > 0, got {args.duration:g}")
    return lesson.scenario.replace(duration=args.duration)


def scenarios_of(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The scenarios every submission runs, as dicts: read, or drawn over the lesson's."""
    from app.cli.vary import ScenarioOptions
    from app.errors import ConfigError
    from app.sim.scenario import Scenario
    from app.sim.sweep_space import check_plan, iter_points, parse_axis

    if args.scenarios:
        try:
            found = json.loads(Path(args.scenarios).read_text())
            return [Scenario.from_dict(d.get("scenario", d)).to_dict() for d in found]
        except (OSError, ValueError, TypeError, AttributeError, ConfigError) as exc:
            raise MMLabError(f"--scenarios: {args.scenarios}: not a JSON list of scenarios ({exc})") from None
    base = _base(args).to_dict()
    options = ScenarioOptions()
    try:
        axes = [options.check_axis(parse_axis(spec)) for spec in (args.vary or DEFAULT_VARY)]
        check_plan(axes, args.samples)
        paper = Scenario().to_dict()
        drawn = []
        for point in iter_points(axes, args.samples, args.seed):
            changed = options.run(options.empty(), point)[0].to_dict()
            drawn.append(Scenario.from_dict({**base, **{k: v for k, v in changed.items() if v != paper[k]}}).to_dict())
    except ConfigError as exc:
        raise MMLabError(str(exc)) from None
    return drawn


def _jobs(args: argparse.Namespace, scenarios: list[dict[str, Any]]) -> list[LeaderJob]:
    from app.grading import find_exercise
    from app.leaderboard import LeaderJob
    from app.submissions import find_submissions

    try:  # a student folder's file: the one named as the lesson's template, if it has an exercise
        template = find_exercise(args.lesson).template.name
    except MMLabError:
        template = "controller.py"
    subs = find_submissions(args.files, template)
    return [
        LeaderJob(
            i,
            s.id,
            None if s.path is None else str(s.path),
            s.problem,
            tuple(scenarios),
            args.call_limit,
            args.memory_limit,
            bool(args.html and args.replays > 0),
        )
        for i, s in enumerate(subs)
    ]


def _write_csv(path: str, entries: list[Entry], metric: str, tie: str) -> None:
    with atomic_open(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["rank", "id", "file", "completed", "runs", metric, f"{tie} (ties)", "reason", "wall_s"])
        for rank, e in enumerate(entries, 1):
            values = [f"{e.mean(m):.6g}" if e.mean(m) != float("inf") else "" for m in (metric, tie)]
            texts = [text_cell(t) for t in (e.id, e.file, e.reason)]  # students name their files
            w.writerow([rank, texts[0], texts[1], e.completed, len(e.metrics), *values, texts[2], f"{e.wall_s:.2f}"])


def _publish_replays(html_path: Path, entries: list[Entry], top: int, anonymise: bool) -> dict[int, str]:
    """The top entries' first runs as published pages in FILE_replays/ (rank -> path relative to the page)."""
    import dataclasses

    from app.model.robot import load_robot
    from app.ui.publish import publish_html

    chosen = [(rank, e) for rank, e in enumerate(entries[:top], 1) if e.recording is not None and not e.reason]
    if not chosen:
        return {}
    folder = html_path.with_name(f"{html_path.stem}_replays")
    folder.mkdir(exist_ok=True)
    robot = load_robot()
    links = {}
    for rank, e in chosen:
        rec = e.recording
        assert rec is not None
        if anonymise:  # no path, no `name` of the file: the page shows the rows of `submission N`
            rec = dataclasses.replace(
                rec, scenario={**rec.scenario, "controller": f"submission_{e.index + 1}.py"}, spec=None
            )
        write_bytes(folder / f"{rank}.html", publish_html(rec, robot, f"{rank}.csv"))
        links[rank] = f"{folder.name}/{rank}.html"
    return links


def cmd_leaderboard(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab leaderboard."""
    from app.leaderboard import Entry, ranked, run_entry
    from app.leaderboard_page import name_of, page

    stack = contextlib.ExitStack()
    try:
        apply_supervision(args)
        scenarios = scenarios_of(args)
        jobs = _jobs(args, scenarios)
        for out in (args.out, args.html):
            if out:
                check_writable(Path(out))
        if args.replays < 0:
            raise MMLabError(f"--replays must be >= 0, got {args.replays}")
        from app.grade_jobs import prepare_worker

        engine = engine_for("leaderboard", args, len(jobs), prepare_worker)
        if not args.dask:
            warn_if_compiling(args.quiet)
        stack.enter_context(engine)
    except MMLabError as exc:
        parser.error(str(exc))
    got: list[Entry] = []
    with stack:
        try:
            for job, entry in engine.imap(run_entry, jobs):
                if not isinstance(entry, Entry):
                    none = (None,) * len(scenarios)
                    entry = Entry(job.index, job.id, job.path or "", none, f"not run: {entry}", 0.0)
                got.append(entry)
                if not args.quiet:
                    print(f"ran {len(got)}/{len(jobs)}: {entry.id}", file=sys.stderr, flush=True)
        except KeyboardInterrupt:  # Ctrl-C: the runs in progress are dropped, the workers end now
            engine.stop()
            raise
    entries = ranked(got, args.metric, args.tie_metric)
    what = f"{len(scenarios)} scenarios of lesson {args.lesson}"
    if args.out:
        _write_csv(args.out, entries, args.metric, args.tie_metric)
    if args.html:
        title = f"Leaderboard: lesson {args.lesson}"
        replays = _publish_replays(Path(args.html), entries, args.replays, args.anonymise)
        write_text(args.html, page(entries, args.metric, args.tie_metric, title, what, args.anonymise, replays))
    if not args.quiet:
        print(f"{what}, ranked by the mean {args.metric}:")
        for rank, e in enumerate(entries, 1):
            score = e.mean(args.metric)
            text = f"{score:.4g}" if score != float("inf") else f"stopped early: {e.reason}"
            print(f"{rank:>3}. {name_of(e, False)}  {e.completed}/{len(e.metrics)} runs  {text}")
    return 0
