"""`mm-lab run`: one scenario headless; CSV, summary and the controller's claim."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from app.atomic import write_text
from app.cli.common import (
    add_supervision_options,
    apply_supervision,
    check_writable,
    json_default,
    progress_bar,
    trust_controller_file,
    warn_if_compiling,
)
from app.cli.scenario_options import add_scenario_options, scenario_from_args
from app.errors import MMLabError
from app.sim.claims import Tolerances

#: Say what a run will cost before it starts when it takes longer than this [s of wall time] or
#: writes a CSV larger than this [bytes].
WARN_SECONDS, WARN_CSV_BYTES = 60.0, 200e6
#: Rough cost of one RK4 step of the compiled loop [s] (benchmarks/bench_closed_loop.py) and of one
#: CSV row [bytes] (about 53 numbers of ~20 characters).
STEP_SECONDS, CSV_ROW_BYTES = 12e-6, 1100
#: A controller file's Python RK4 step costs about this many compiled steps (benchmarks/bench_student.py).
FILE_STEP_FACTOR = 10.0


#: --tol-* flags: (Tolerances field, metavar, what it bounds).
_TOLERANCE_FLAGS = (
    ("position", "M", "|e_ee| and |e_p| tolerance [m]"),
    ("force", "N", "|F - F_hat| tolerance [N]"),
    ("psi_rate", "R", "largest |dPsi_hat/dt| [1/s]"),
    ("window", "S", "the final window the claims judge [s]"),
)


def register(sub: Any) -> None:
    """Add `run` to the subcommands."""
    run = sub.add_parser("run", help="run one scenario headless; CSV, summary, convergence check")
    add_scenario_options(run)
    out = run.add_argument_group("output")
    out.add_argument("--out", metavar="FILE.csv", help="write every signal, one row per log_dt")
    out.add_argument("--summary", metavar="FILE.json", help="write the summary and scenario as JSON")
    out.add_argument("--assert-converged", action="store_true", help="exit 1 if the controller's claim fails")
    tol = Tolerances()
    for field, metavar, what in _TOLERANCE_FLAGS:
        out.add_argument(
            f"--tol-{field.replace('_', '-')}",
            type=float,
            default=getattr(tol, field),
            metavar=metavar,
            help=f"{what}; default %(default)g",
        )
    out.add_argument("--quiet", action="store_true", help="print nothing but errors")
    add_supervision_options(run)
    run.set_defaults(func=cmd_run)


def _warn_if_large(scenario: Any, writes_csv: bool) -> None:
    """One line on stderr when a run will take long or write a large file (the user may want to stop it)."""
    seconds = scenario.duration / scenario.dt * STEP_SECONDS
    if scenario.controller.endswith(".py"):
        seconds *= FILE_STEP_FACTOR
    csv_bytes = scenario.rows() * CSV_ROW_BYTES if writes_csv else 0.0
    if seconds > WARN_SECONDS or csv_bytes > WARN_CSV_BYTES:
        print(
            f"mm-lab: this run simulates {scenario.duration:g} s in {scenario.duration / scenario.dt:.3g} steps "
            f"(about {seconds / 60:.1f} min here), logs {scenario.rows():.3g} rows"
            + (f" and writes ~{csv_bytes / 1e6:.0f} MB of CSV" if writes_csv else "")
            + "; Ctrl-C stops it",
            file=sys.stderr,
        )


def _print_summary(summary: dict[str, Any], criteria: Sequence[Any], window: float) -> None:
    if "controller_name" in summary:
        print(f"controller: {summary['controller_name']} ({summary['scenario']['controller']})")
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
    from app.control.controllers import is_controller_file
    from app.model.robot import load_robot
    from app.sim.claims import convergence, summarize
    from app.sim.simulation import Simulation

    try:
        scenario = scenario_from_args(args)
        apply_supervision(args)
        # before the file loads: its worker's first start compiles the kernels (app.sim.worker_preload)
        warn_if_compiling(args.quiet, controller_file=is_controller_file(scenario.controller))
        controller = trust_controller_file(scenario.controller)
        robot = load_robot(args.urdf)
        for out_path in (args.out, args.summary):
            if out_path:
                check_writable(Path(out_path))
        tol = Tolerances(args.tol_position, args.tol_force, args.tol_psi_rate, args.tol_window)
        if min(tol.position, tol.force, tol.psi_rate, tol.window) <= 0:
            raise MMLabError("tolerances must be > 0")
    except MMLabError as exc:
        parser.error(str(exc))
    show = sys.stderr.isatty() and not args.quiet
    if not args.quiet:
        _warn_if_large(scenario, bool(args.out))
    rec = Simulation(scenario, robot, controller=controller).run(progress=progress_bar if show else None)
    stopped = rec.status != "ok"
    if show and stopped:
        sys.stderr.write("\n")  # the progress bar stopped short of 100 %
    summary = summarize(rec)
    criteria = convergence(rec, tol)
    summary["claims"] = [c.__dict__ for c in criteria]
    summary["scenario"] = rec.scenario
    if rec.spec is not None and rec.spec.from_file:
        summary["controller_name"] = rec.spec.title
    if args.out:
        rec.write_csv(args.out)
    if args.summary:
        write_text(args.summary, json.dumps(summary, indent=2, sort_keys=True, default=json_default))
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
