"""The documentation site: it builds with --strict, its generated parts follow the code, README stays a door."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli.reference import command_help, command_usage, expand, reference_markdown, subcommands

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def test_readme_is_a_door_not_the_house() -> None:
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    assert "mkdocs serve" in readme
    for target in re.findall(r"\]\((docs/[^)#]+)", readme):  # every page README sends a reader to exists
        assert (ROOT / target).is_file(), target


def test_every_page_is_in_the_nav_and_every_nav_entry_is_a_page() -> None:
    nav = re.findall(r":\s+([a-z_/]+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), re.M)
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")} - {"figures/report.md"}
    assert set(nav) == pages


def test_the_cli_reference_holds_every_command_and_flag() -> None:
    text = expand((DOCS / "cli.md").read_text())
    assert "<!-- mm-lab" not in text
    for name, parser in subcommands().items():
        assert f"## mm-lab {name}\n" in text
        assert command_help(name) in text.replace("```text\n", "").replace("\n```", "\n")
        for action in parser._actions:
            for flag in action.option_strings:
                assert flag in text, (name, flag)


def test_a_new_flag_appears_in_the_reference_by_itself(monkeypatch: pytest.MonkeyPatch) -> None:
    """The recipe that used to break a hand-kept synopsis: add a flag, and the pages show it."""
    from app.cli import run

    register = run.register

    def with_a_new_flag(sub: object) -> None:
        register(sub)
        parser = sub.choices["run"]  # type: ignore[attr-defined]
        parser.add_argument("--brand-new-flag", metavar="X", help="a flag no page was told about")

    monkeypatch.setattr(run, "register", with_a_new_flag)
    assert "--brand-new-flag X" in command_usage("run")
    assert "a flag no page was told about" in reference_markdown()
    assert "[--brand-new-flag X]" in expand((DOCS / "run.md").read_text())


@pytest.mark.skipif(
    not os.environ.get("CI") and subprocess.run([sys.executable, "-c", "import mkdocs"]).returncode != 0,
    reason="mkdocs is not installed (pip install '.[docs]'); CI installs it",
)
def test_the_site_builds_strict(tmp_path: Path) -> None:
    """`mkdocs build --strict`: a broken link, a missing anchor, a bad API reference fail the build."""
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    cli = (tmp_path / "site" / "cli" / "index.html").read_text()
    assert "--memory-limit" in cli and "&lt;!-- mm-lab" not in cli and "<!-- mm-lab" not in cli
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    for attribute in ("F_sensor", "psi_nominal", "state_dot", "regressor"):
        assert attribute in api
