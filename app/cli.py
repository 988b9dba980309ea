"""`mm-lab run | figures | serve`: the command line (argparse, so flags are exactly the documented ones)."""

from __future__ import annotations

import argparse
import json
import math
import socket
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from app.errors import MMLabError
from app.lesson import Lesson, report

SCENARIO_FLAGS: dict[str, str] = {
    "controller": "controller",
    "trajectory": "trajectory",
    "force": "force",
    "force_x": "force_x",
    "force_y": "force_y",
    "force_period": "force_period",
    "duration": "duration",
    "dt": "dt",
    "log_dt": "log_dt",
    "lam": "lam",
    "k": "K",
    "kf": "Kf",
    "ku": "Ku",
    "payload": "payload",
    "param_scale": "param_scale",
    "sensor_noise": "sensor_noise",
    "sensor_bias": "sensor_bias",
    "torque_limit": "torque_limit",
    "seed": "seed",
    "psi_hat0": "psi_hat0",
}
#: Option strings whose dest is not the flag's name with '-' for '_'.
_OPTION_OF_DEST: dict[str, str] = {"lam": "--lambda", "from_file": "--from"}


class _Parser(argparse.ArgumentParser):
    """One-line errors and exit code 2 (argparse's default prints the whole usage)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _add_scenario_options(p: argparse.ArgumentParser) -> None:
    """The scenario flags shared by run and serve; None means 'scenario default'."""
    from app.control.controllers import CONTROLLERS
    from app.control.references import TRAJECTORIES
    from app.sim.forces import FORCE_TYPES

    g = p.add_argument_group("scenario (defaults: the paper's section 5)")
    g.add_argument("--controller", choices=list(CONTROLLERS), help="default: adaptive (Theorem 3)")
    g.add_argument("--trajectory", choices=list(TRAJECTORIES), help="default: paper")
    g.add_argument("--force", choices=list(FORCE_TYPES), help="default: constant")
    g.add_argument("--force-x", type=float, metavar="N", help="F_0 x [N], default 50")
    g.add_argument("--force-y", type=float, metavar="N", help="F_0 y [N], default 20")
    g.add_argument("--force-period", type=float, metavar="S", help="sine/square period [s], default 10")
    g.add_argument("--duration", type=float, metavar="S", help="simulated time [s], default 30")
    g.add_argument("--dt", type=float, metavar="S", help="RK4 step [s], default 0.001")
    g.add_argument("--log-dt", type=float, metavar="S", help="CSV row period [s], default 0.01")
    g.add_argument("--lambda", dest="lam", type=float, nargs="+", metavar="L", help="Lambda: 1 or 4 values, default 2")
    g.add_argument("--k", type=float, nargs="+", metavar="K", help="K: 1 or 4 values, default 100")
    g.add_argument("--kf", type=float, nargs="+", metavar="KF", help="K_f: 1 or 2 values, default 5e-3")
    g.add_argument("--ku", type=float, nargs="+", metavar="KU", help="K_u: 1 or 8 values, default 2")
    g.add_argument("--payload", type=float, metavar="KG", help="unknown end-effector payload [kg], default 0")
    g.add_argument("--param-scale", type=float, metavar="X", help="plant masses/inertias x X, default 1")
    g.add_argument(
        "--sensor-noise",
        type=float,
        metavar="N",
        help="force sensor noise sigma per axis [N], default 0; only the measured controller reads the sensor",
    )
    g.add_argument(
        "--sensor-bias",
        type=float,
        nargs=2,
        metavar=("FX", "FY"),
        help="force sensor bias [N], default 0 0; only the measured controller reads the sensor",
    )
    g.add_argument("--torque-limit", type=float, metavar="NM", help="per-motor torque limit [N m], default none")
    g.add_argument("--seed", type=int, help="sensor-noise seed, default 0")
    g.add_argument(
        "--psi-hat0", type=float, nargs=8, metavar="P", help="initial Psi_hat (adaptive), Psi order; default zeros"
    )
    g.add_argument("--from", dest="from_file", metavar="FILE", help="start from the scenario of a CSV or JSON output")
    g.add_argument("--urdf", metavar="FILE", help="robot description (default: the paper's robot, shipped)")


def scenario_from_args(args: argparse.Namespace) -> Any:
    """The Scenario the flags describe (a --from file first, explicit flags over it)."""
    from app.sim.scenario import Scenario

    base: dict[str, Any] = {}
    if getattr(args, "from_file", None):
        base = load_scenario_dict(Path(args.from_file))
    for flag, field in SCENARIO_FLAGS.items():
        value = getattr(args, flag, None)
        if value is None:
            continue
        if field in ("lam", "K", "Kf", "Ku", "sensor_bias", "psi_hat0"):
            value = tuple(value)
        base[field] = value
    if base.get("force") in ("external", "callable") and getattr(args, "command", "") == "run":
        raise MMLabError(
            f"--from: that run was pushed by a {base['force']} force (the live drag or a script), which a "
            "headless run cannot replay; choose a force with --force"
        )
    if getattr(args, "dt", None) is not None and getattr(args, "log_dt", None) is None:
        dt = float(args.dt)  # keep rows ~10 ms apart, on a whole number of steps
        base["log_dt"] = dt * max(1, round(0.01 / dt)) if dt > 0 else 0.01
    return Scenario.from_dict(base)


def load_scenario_dict(path: Path) -> dict[str, Any]:
    """The scenario stored in an mm-lab CSV ('# scenario:' line) or summary JSON."""
    if not path.is_file():
        raise MMLabError(f"--from: no such file {path}")
    try:
        text = path.read_text()
        if path.suffix == ".json":
            data = json.loads(text)
            found = data.get("scenario", data) if isinstance(data, dict) else None
        else:
            line = next((ln for ln in text.splitlines()[:20] if ln.startswith("# scenario: ")), None)
            found = json.loads(line[len("# scenario: ") :]) if line else None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MMLabError(f"--from: cannot read a scenario from {path}: {exc}") from None
    if not isinstance(found, dict):
        raise MMLabError(f"--from: {path} holds no scenario (an mm-lab CSV has a '# scenario:' line)")
    return dict(found)


def _warn_if_compiling(quiet: bool = False) -> None:
    """Say so when the first run after installing compiles the simulation kernels."""
    from app.sim.closed_loop import kernels_cached

    if not quiet and not kernels_cached():
        print("mm-lab: compiling the simulation kernels (first run after install only, 10-30 s)…", file=sys.stderr)


def _check_writable(path: Path) -> None:
    """Fail before a long run, not after it, when an output file cannot be written."""
    try:
        with path.open("a"):
            pass
    except OSError as exc:
        raise MMLabError(f"cannot write {path}: {exc.strerror}") from None


def _progress_bar(fraction: float) -> None:
    width = 30
    filled = round(width * fraction)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f}%")
    if fraction >= 1.0:
        sys.stderr.write("\n")
    sys.stderr.flush()


def _print_summary(summary: dict[str, Any], criteria: Sequence[Any], window: float) -> None:
    print(f"status: {summary['status']} ({summary['message']})")
    print(f"end-effector error: final {summary['final_e_ee']:.3e} m, RMS {summary['rms_e_ee']:.3e} m")
    print(f"platform error:     final {summary['final_e_p']:.3e} m, RMS {summary['rms_e_p']:.3e} m")
    fx, fy = summary["final_f_hat"]
    print(f"force used F_hat:   [{fx:.3f}, {fy:.3f}] N, final |F - F_hat| {summary['final_force_error']:.3e} N")
    psi = ", ".join(f"{k}={v:.4g}" for k, v in summary["final_psi_hat"].items())
    print(f"model Psi:          {psi}")
    print(f"the controller's claims, judged on the last {window:g} s (--assert-converged: exit 1 on a FAIL):")
    for c in criteria:
        print(f"claim: {c.describe()}")


def cmd_run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab run."""
    from app.model.robot import load_robot
    from app.sim.runner import Tolerances, convergence, summarize
    from app.sim.simulation import Simulation

    try:
        scenario = scenario_from_args(args)
        robot = load_robot(args.urdf)
        for out_path in (args.out, args.summary):
            if out_path:
                _check_writable(Path(out_path))
        tol = Tolerances(args.tol_position, args.tol_force, args.tol_psi_rate, args.tol_window)
        if min(tol.position, tol.force, tol.psi_rate, tol.window) <= 0:
            raise MMLabError("tolerances must be > 0")
    except MMLabError as exc:
        parser.error(str(exc))
    show = sys.stderr.isatty() and not args.quiet
    _warn_if_compiling(args.quiet)
    rec = Simulation(scenario, robot).run(progress=_progress_bar if show else None)
    stopped = rec.status != "ok"
    if show and stopped:
        sys.stderr.write("\n")  # the progress bar stopped short of 100 %
    summary = summarize(rec)
    criteria = convergence(rec, tol)
    summary["claims"] = [c.__dict__ for c in criteria]
    summary["scenario"] = rec.scenario
    if args.out:
        rec.write_csv(args.out)
    if args.summary:
        Path(args.summary).write_text(json.dumps(summary, indent=2, sort_keys=True, default=_json_default))
    if not args.quiet:
        _print_summary(summary, criteria, tol.window)
    if stopped:  # after the outputs are written: nothing of the run is lost
        print(f"mm-lab: run stopped early ({rec.status}): {rec.message}", file=sys.stderr)
    if args.assert_converged:
        failed = [c for c in criteria if not c.passed]
        if failed:
            for c in failed:
                print(f"not converged: {c.describe()}", file=sys.stderr)
            return 1
    return 1 if stopped else 0


def _json_default(value: Any) -> Any:
    if isinstance(value, float) and math.isinf(value):
        return None
    return str(value)


def cmd_figures(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab figures."""
    from app.figures import write_paper_figures

    if not args.duration > 0:
        parser.error(f"--duration must be > 0, got {args.duration}")
    try:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        _check_writable(Path(args.out) / "report.md")
    except (OSError, MMLabError) as exc:
        parser.error(f"--out: {exc}")
    report = write_paper_figures(Path(args.out), duration=args.duration)
    print(f"wrote {len(report.figures)} figures and {report.markdown} to {args.out}")
    return 0


def check_serve_options(
    host: str, port: int, mode: str | None = None, max_sims: int | None = None, passcode: str | None = None
) -> str | None:
    """The checks of serve's options, shared by mm-lab serve and lesson_main; returns the mode."""
    from app.ui.lock import check_passcode

    if not 0 <= port <= 65535:
        raise MMLabError(f"--port must be 0-65535 (0: any free port), got {port}")
    _check_host(host)
    if max_sims is not None and not 1 <= max_sims <= 200:
        raise MMLabError(f"--max-sims must be 1-200, got {max_sims}")
    if max_sims is not None and mode != "lab":
        raise MMLabError("--max-sims applies to --lab only")
    if passcode is not None:
        if mode in ("open", "lab"):
            raise MMLabError(f"--passcode applies to presenter mode, not --{mode}")
        check_passcode(passcode)
        mode = "presenter"
    return mode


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


def _scenario_flags_given(args: argparse.Namespace) -> list[str]:
    """The scenario flags on the command line (their defaults are None), as typed; --urdf is not one."""
    dests = [*SCENARIO_FLAGS, "from_file"]
    return [_OPTION_OF_DEST.get(d, "--" + d.replace("_", "-")) for d in dests if getattr(args, d, None) is not None]


def cmd_serve(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab serve."""
    from app.model.robot import load_robot

    try:
        if args.lesson is not None:
            given = _scenario_flags_given(args)
            if given:
                raise MMLabError(
                    f"--lesson loads the lesson's own scenario, so {' '.join(given)} would be ignored; "
                    "drop --lesson or those flags"
                )
            args.lesson = resolve_lesson(args.lesson)
        scenario = scenario_from_args(args)
        robot = load_robot(args.urdf)
        args.mode = check_serve_options(args.host, args.port, args.mode, args.max_sims, args.passcode)
    except MMLabError as exc:
        parser.error(str(exc))
    from app.ui.server import serve

    _warn_if_compiling()

    serve(
        scenario,
        host=args.host,
        port=args.port,
        lesson=args.lesson,
        mode=args.mode,
        passcode=args.passcode,
        max_sims=args.max_sims,
        robot=robot,
    )
    return 0


def lesson_main(lesson: Lesson, argv: Sequence[str] | None = None) -> int:
    """Entry point of a lesson file: --headless checks the claim, otherwise the app opens on it."""
    parser = _Parser(description=f"Lesson {lesson.number}: {lesson.title}")
    parser.add_argument("--headless", action="store_true", help="measure and assert the claim, no browser")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (0.0.0.0 for a classroom)")
    parser.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    args = parser.parse_args(argv)
    if args.headless:
        verdict = lesson.check()
        print(report(lesson, verdict))
        return 0 if verdict.passed else 1
    try:
        check_serve_options(args.host, args.port)
        from app.ui.server import serve

        serve(lesson.scenario, host=args.host, port=args.port, lesson=lesson.slug)
    except MMLabError as exc:
        parser.error(str(exc))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The mm-lab parser with its subcommands."""
    parser = _Parser(prog="mm-lab", description="Adaptive motion/force control of a mobile manipulator")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run one scenario headless; CSV, summary, convergence check")
    _add_scenario_options(run)
    out = run.add_argument_group("output")
    out.add_argument("--out", metavar="FILE.csv", help="write every signal, one row per log_dt")
    out.add_argument("--summary", metavar="FILE.json", help="write the summary and scenario as JSON")
    out.add_argument("--assert-converged", action="store_true", help="exit 1 if the controller's claim fails")
    out.add_argument("--tol-position", type=float, default=5e-3, metavar="M", help="position tolerance [m]")
    out.add_argument("--tol-force", type=float, default=1.0, metavar="N", help="force-estimate tolerance [N]")
    out.add_argument("--tol-psi-rate", type=float, default=0.05, metavar="R", help="max |dPsi_hat/dt|")
    out.add_argument("--tol-window", type=float, default=2.0, metavar="S", help="final window judged [s]")
    out.add_argument("--quiet", action="store_true", help="print nothing but errors")
    run.set_defaults(func=cmd_run)
    srv = sub.add_parser("serve", help="the live browser app (the paper's scenario by default)")
    srv.add_argument("--host", default="127.0.0.1", help="address to bind (0.0.0.0 for a classroom)")
    srv.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    srv.add_argument(
        "--lesson",
        metavar="LESSON",
        help="open on this lesson, by number, slug or file name (3, no_compensation, 03_no_compensation; "
        "see lessons/); it sets the scenario, so no scenario flags with it",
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
    cls.add_argument("--passcode", metavar="CODE", help="presenter mode's passcode (default: random, printed)")
    cls.add_argument("--max-sims", type=int, metavar="N", help="--lab: simulations at once (default 20)")
    _add_scenario_options(srv)
    srv.set_defaults(func=cmd_serve)
    fig = sub.add_parser("figures", help="regenerate the paper's Figs. 3-9 as PNG plus a markdown report")
    fig.add_argument("--out", default="figures", metavar="DIR", help="output folder (default: figures)")
    fig.add_argument("--duration", type=float, default=30.0, metavar="S", help="simulated time per run [s]")
    fig.set_defaults(func=cmd_figures)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the mm-lab console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args, parser))
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `mm-lab run | head`: the reader left, nothing is wrong
        sys.stderr.close()
        return 0
    except MMLabError as exc:
        print(f"mm-lab: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
