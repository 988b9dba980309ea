"""`mm-lab publish`: a recording CSV as one self-contained HTML page (3D replay, charts, scenario)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from app.atomic import write_bytes
from app.cli.common import check_writable
from app.errors import MMLabError


def register(sub: Any) -> None:
    """Add `publish` to the subcommands."""
    pub = sub.add_parser(
        "publish", help="write a recording as one HTML page that plays offline: 3D replay, charts, scenario"
    )
    pub.add_argument("csv", metavar="FILE.csv", help="a CSV of `mm-lab run --out` or the app's Download CSV")
    pub.add_argument("--out", metavar="FILE.html", help="the page to write (default: FILE.html beside the CSV)")
    pub.add_argument("--urdf", metavar="FILE", help="draw this robot description (default: the paper's robot)")
    pub.add_argument("--quiet", action="store_true", help="print nothing but errors")
    pub.set_defaults(func=cmd_publish)


def cmd_publish(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab publish."""
    from app.model.robot import load_robot
    from app.sim.recording_io import read_recording

    out = Path(args.out) if args.out else Path(args.csv).with_suffix(".html")
    try:
        run = read_recording(args.csv)
        if out.resolve() == Path(args.csv).resolve():
            raise MMLabError(f"--out {out} would overwrite the recording")
        robot = load_robot(args.urdf)
        check_writable(out)
    except MMLabError as exc:
        parser.error(str(exc))
    from app.ui.publish import publish_html

    page = publish_html(run.recording, robot, Path(args.csv).name, run.cut)
    write_bytes(out, page)
    if not args.quiet:
        print(f"wrote {out}: {len(page) / 1e6:.2f} MB, {run.duration:.2f} s simulated; open it in a browser")
        if run.cut:
            print(f"note: {Path(args.csv).name}: {run.cut}")
    return 0
