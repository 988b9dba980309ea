"""`mm-lab serve`: the live browser app, its classroom modes and the checks of their options."""

from __future__ import annotations

import argparse
import dataclasses
import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.cli.common import add_supervision_options, apply_supervision, trust_controller_file, warn_if_compiling
from app.cli.scenario_options import add_scenario_options, scenario_flags_given, scenario_from_args
from app.errors import MMLabError

if TYPE_CHECKING:
    from app.model.robot import RobotModel
    from app.sim.recording_io import SavedRun


#: Most processes --processes may start.
MAX_PROCESSES = 64


def register(sub: Any) -> None:
    """Add `serve` to the subcommands."""
    srv = sub.add_parser("serve", help="the live browser app (the paper's scenario by default)")
    srv.add_argument("--host", default="127.0.0.1", help="address to bind (0.0.0.0 for a classroom)")
    srv.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    srv.add_argument(
        "--lesson",
        metavar="LESSON",
        help="open on this lesson, by number, slug or file name (3, no_compensation, 03_no_compensation; "
        "see lessons/); it sets the scenario, so no scenario flags with it",
    )
    srv.add_argument(
        "--replay",
        metavar="FILE.csv",
        help="open on this recording (mm-lab run --out, the app's Download CSV): the robot and charts follow "
        "its rows on the timeline, no simulation runs, its settings are read only until 'Run this scenario "
        "live'; no scenario flags with it (--controller FILE.py only to name the controller file it ran)",
    )
    cls = srv.add_argument_group("classroom (default: open on 127.0.0.1, presenter on any other --host)")
    modes = cls.add_mutually_exclusive_group()
    modes.add_argument(
        "--open", dest="mode", action="store_const", const="open", help="anyone may drive the one simulation"
    )
    modes.add_argument(
        "--presenter",
        dest="mode",
        action="store_const",
        const="presenter",
        help="one simulation everyone watches; controls locked until the teacher types the passcode",
    )
    modes.add_argument(
        "--lab", dest="mode", action="store_const", const="lab", help="every browser gets its own simulation"
    )
    cls.add_argument(
        "--passcode", metavar="CODE", help="the teacher's passcode, presenter and lab modes (default: random, printed)"
    )
    cls.add_argument("--max-sims", type=int, metavar="N", help="--lab: simulations at once (default 30 per process)")
    cls.add_argument(
        "--processes",
        default="1",
        metavar="N|auto",
        help="--lab: serve the lab from N processes behind the one URL (auto: one per core; about 30 seats "
        "each): each new page is sent on to the one with the fewest seats (default 1)",
    )
    add_scenario_options(srv, many_controllers=True)
    add_supervision_options(srv)
    srv.set_defaults(func=cmd_serve, controllers=[])


def check_serve_options(
    host: str, port: int, mode: str | None = None, max_sims: int | None = None, passcode: str | None = None
) -> str | None:
    """The checks of serve's options, shared by mm-lab serve and lesson_main; returns the mode."""
    from app.ui.panel.lock import check_passcode

    if not 0 <= port <= 65535:
        raise MMLabError(f"--port must be 0-65535 (0: any free port), got {port}")
    _check_host(host)
    if max_sims is not None and not 1 <= max_sims <= 200:
        raise MMLabError(f"--max-sims must be 1-200, got {max_sims}")
    if max_sims is not None and mode != "lab":
        raise MMLabError("--max-sims applies to --lab only")
    if passcode is not None:
        if mode == "open":
            raise MMLabError("--passcode applies to presenter and lab modes, not --open")
        check_passcode(passcode)
        mode = mode or "presenter"
    return mode


def check_processes(value: str, mode: str | None) -> int:
    """The number --processes names ('auto': the cores this process may use); only lab mode takes more than 1."""
    import os

    if value == "auto":
        n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    elif value.isdigit():
        n = int(value)
    else:
        raise MMLabError(f"--processes must be a number or auto, got {value!r}")
    if not 1 <= n <= MAX_PROCESSES:
        raise MMLabError(f"--processes must be 1-{MAX_PROCESSES}, got {n}")
    if n > 1 and mode != "lab":
        raise MMLabError("--processes applies to --lab only (open and presenter modes share one simulation)")
    return n if mode == "lab" else 1


def _check_host(host: str) -> None:
    """Fail at once on an address this machine cannot bind (viser would fail in its own thread and hang)."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)[0]
        with socket.socket(family, kind, proto) as probe:
            probe.bind(address)
    except OSError as exc:
        raise MMLabError(f"--host: cannot bind {host!r}: {exc.strerror or exc}") from None


def resolve_lesson(name: str) -> str:
    """The slug of the lesson a --lesson value names: its slug, number or file stem (03_no_compensation)."""
    from app.lesson import discover_lessons

    try:
        lessons = discover_lessons()
    except Exception as exc:  # a broken lesson file: say so rather than 'unknown lesson'
        raise MMLabError(f"--lesson: the lessons cannot be loaded: {exc}") from None
    key = Path(name).name.removesuffix(".py")  # lessons/03_no_compensation.py works too; 3.9 does not
    for lesson in lessons:
        number = key.isdigit() and int(key) == lesson.number
        if number or key in (lesson.slug, f"{lesson.number:02d}_{lesson.slug}"):
            return lesson.slug
    raise MMLabError(
        f"--lesson: unknown lesson {name!r}; choose one of {[lesson.slug for lesson in lessons]} "
        "(or its number or file name, e.g. 3 or 03_no_compensation)"
    )


def cmd_serve(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab serve."""
    from app.control.controllers import is_controller_file
    from app.model.robot import load_robot

    replay = None
    try:
        if args.replay is not None:
            replay = replay_from_args(args)
        if args.lesson is not None:
            given = scenario_flags_given(args)
            if given:
                raise MMLabError(
                    f"--lesson loads the lesson's own scenario, so {' '.join(given)} would be ignored; "
                    "drop --lesson or those flags"
                )
            args.lesson = resolve_lesson(args.lesson)
        scenario = scenario_from_args(args) if replay is None else replay.scenario
        apply_supervision(args)
        # before a file loads: its worker's first start compiles the kernels (app.sim.worker_preload)
        warn_if_compiling(controller_file=is_controller_file(scenario.controller))
        if replay is None or args.controller is not None:
            trust_controller_file(scenario.controller)  # the only file the app may run; exit 2 if it does not load
        offer_controller_files(args.controllers, replay is not None)
        robot = load_robot(args.urdf)
        if replay is not None:
            warn_if_other_plant(replay, robot)
        args.mode = check_serve_options(args.host, args.port, args.mode, args.max_sims, args.passcode)
        processes = check_processes(args.processes, args.mode)
        if processes > 1 and replay is not None:
            raise MMLabError("--processes serves a live lab; a --replay is served from one process")
        if args.max_sims is not None and args.max_sims < processes:
            raise MMLabError(
                f"--max-sims {args.max_sims} is fewer than --processes {processes}: one seat each at least"
            )
    except MMLabError as exc:
        parser.error(str(exc))
    from app.ui.server import serve

    serve(
        scenario,
        host=args.host,
        port=args.port,
        lesson=args.lesson,
        mode=args.mode,
        passcode=args.passcode,
        max_sims=args.max_sims,
        robot=robot,
        replay=replay,
        processes=processes,
    )
    return 0


def offer_controller_files(controllers: list[str], replay: bool) -> None:
    """Every controller file of a repeated --controller in the dropdowns; exit 2 if one does not load."""
    from app.control.controllers import is_controller_file
    from app.sim.controller_files import offer

    files = [c for c in controllers if is_controller_file(c)]
    if len(controllers) > 1 and replay:
        raise MMLabError("--replay takes one --controller (the controller file the recording ran)")
    for file in files:
        trust_controller_file(file)  # the file and the line of one that does not load
    offer(list(dict.fromkeys(files)))


def replay_from_args(args: argparse.Namespace) -> SavedRun:
    """The recording `--replay` names, read strictly (one-line error), with the options that go with it checked.

    A replay takes its scenario from the file, so no scenario flag nor --lesson goes with it, except
    --controller FILE.py naming the controller file the recording ran (same file name): the file a
    live run of it may then run, as `mm-lab run --from` asks.
    """
    from app.control.controllers import is_controller_file
    from app.sim.recording_io import read_recording

    if args.lesson is not None:
        raise MMLabError("--replay opens on the recording's own scenario, --lesson on the lesson's: choose one")
    run = read_recording(args.replay)
    recorded = run.scenario.controller
    given = [flag for flag in scenario_flags_given(args) if flag != "--controller"]
    if given:
        raise MMLabError(
            f"--replay replays {Path(args.replay).name} with its own scenario, so {' '.join(given)} would be "
            "ignored; drop them (change settings after 'Run this scenario live')"
        )
    if args.controller is None:
        return run
    if not (is_controller_file(recorded) and Path(args.controller).name == Path(recorded).name):
        what = f"the controller file {recorded}" if is_controller_file(recorded) else f"the built-in {recorded!r}"
        raise MMLabError(
            f"--replay: {Path(args.replay).name} ran {what}; with --replay, --controller only names the "
            "controller file a recording ran (so that 'Run this scenario live' may run it)"
        )
    return dataclasses.replace(run, scenario=run.scenario.replace(controller=args.controller))


def warn_if_other_plant(run: SavedRun, robot: RobotModel) -> None:
    """Say so when the recording's plant (its '# plant:' Psi) is not the one this robot gives its scenario."""
    import numpy as np

    from app.model.parameters import psi_from_model

    recorded = run.recording.psi_true
    if recorded is None:
        return  # an older file: nothing to compare
    here = psi_from_model(robot.model) * run.scenario.param_scale  # as app.sim.simulation builds the plant
    if not np.allclose(recorded, here, rtol=1e-6, atol=1e-12):
        print(
            f"mm-lab: warning: {Path(run.name).name} was simulated on a robot whose parameters Ψ differ from "
            "this one's (recorded with another --urdf?): its rows are replayed as recorded, drawn on this robot, "
            "and 'Run this scenario live' runs this robot; pass the --urdf it was made with",
            file=sys.stderr,
        )
