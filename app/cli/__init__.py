"""`mm-lab run | serve | figures | publish | sweep | exercise | grade | leaderboard`: the command line (argparse).

Each command is a module with `register(subparsers)`; `COMMANDS` lists them in `--help` order.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from types import ModuleType

from app.cli import exercise, figures, grade, leaderboard, publish, run, serve, sweep
from app.cli.common import Parser
from app.cli.lesson import lesson_main
from app.errors import MMLabError

COMMANDS: tuple[ModuleType, ...] = (run, serve, figures, publish, sweep, exercise, grade, leaderboard)

__all__ = ["COMMANDS", "build_parser", "lesson_main", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The mm-lab parser with its subcommands."""
    parser = Parser(prog="mm-lab", description="Adaptive motion/force control of a mobile manipulator")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.register(sub)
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
