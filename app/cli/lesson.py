"""The entry point of a lesson file: `--headless` checks its claim, otherwise the app opens on it."""

from __future__ import annotations

from collections.abc import Sequence

from app.cli.common import Parser
from app.cli.serve import check_serve_options
from app.errors import MMLabError
from app.lesson import Lesson, report


def lesson_main(lesson: Lesson, argv: Sequence[str] | None = None) -> int:
    """Entry point of a lesson file: --headless checks the claim, otherwise the app opens on it."""
    parser = Parser(description=f"Lesson {lesson.number}: {lesson.title}")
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
