"""`mm-lab figures`: the paper's Figs. 3-9 from fresh runs, and a markdown report."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from app.cli.common import check_writable
from app.errors import MMLabError


def register(sub: Any) -> None:
    """Add `figures` to the subcommands."""
    fig = sub.add_parser("figures", help="regenerate the paper's Figs. 3-9 as PNG plus a markdown report")
    fig.add_argument("--out", default="figures", metavar="DIR", help="output folder (default: figures)")
    fig.add_argument("--duration", type=float, default=30.0, metavar="S", help="simulated time per run [s]")
    fig.set_defaults(func=cmd_figures)


def cmd_figures(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab figures."""
    from app.paper_figures import write_paper_figures

    if not args.duration > 0:
        parser.error(f"--duration must be > 0, got {args.duration}")
    try:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        check_writable(Path(args.out) / "report.md")
    except (OSError, MMLabError) as exc:
        parser.error(f"--out: {exc}")
    report = write_paper_figures(Path(args.out), duration=args.duration)
    print(f"wrote {len(report.figures)} figures and {report.markdown} to {args.out}")
    return 0
