"""Grading a class: one command grades a folder of submissions on 2 local workers or a 2-worker Dask cluster.

The folder mixes plain files and Gradescope's per-student `submission_ID/` folders: the Theorem 2
solution and the usual ways a submission fails (a flipped sign, raises at 2 s, NaN, loops,
allocates without bound, a syntax error, no `control`, a wrong shape, a missing module). A
teacher's criteria file adds a hidden and an after-due-date test. `--call-limit 0.5` and
`--memory-limit 300` keep the looping and allocating files' cost low.
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from dask_cluster import local_cluster

from app.cli import main
from app.csv_cells import text_cell
from app.sim import supervisor
from app.submissions import find_submissions

ROOT = Path(__file__).resolve().parents[1]
THEOREM_2 = (ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py").read_text()
ESTIMATOR = "F_hat_dot = -(obs.E_x.T @ s) / obs.Kf"
RETURN = '    return {"tau": obs.J_e.T @ tau_x, "state_dot": F_hat_dot, "F_hat": F_hat}\n'


def _with_return(text: str) -> str:
    assert THEOREM_2.count(RETURN) == 1
    return THEOREM_2.replace(RETURN, text)


#: id -> (where it goes in the folder, its text, its points of 10 + 3 hidden, a phrase of its reasons).
SUBMISSIONS: dict[str, tuple[str, str, float, str]] = {
    "correct": ("correct.py", THEOREM_2, 13, ""),
    "1001": (
        "submission_1001/my_theorem2.py",
        THEOREM_2.replace(ESTIMATOR, ESTIMATOR.replace("-(", "(")),
        1,
        "opposite sign",
    ),
    "raises": (
        "raises.py",
        _with_return('    if obs.t >= 2.0:\n        raise RuntimeError("at 2 s")\n' + RETURN),
        0,
        "control(obs) raised RuntimeError: at 2 s",
    ),
    "nan": (
        "nan.py",
        _with_return('    return {"tau": obs.J_e.T @ tau_x * float("nan"), "state_dot": F_hat_dot}\n'),
        0,
        "non-finite",
    ),
    # The loop on one line: the stack dump of the stuck worker names that line, whichever instruction it is on.
    "1002": (
        "submission_1002/loops.py",
        _with_return("    while obs.t > 0.5: pass\n" + RETURN),
        0,
        "control(obs) did not return within 0.5 s",
    ),
    "1004": (
        "submission_1004/allocates.py",
        "import numpy as np\n\nKEEP = []\n" + _with_return("    KEEP.append(np.ones(5_000_000))\n" + RETURN),
        0,
        "used more than 300 MB of memory",
    ),
    "syntax": ("syntax.py", "def control(obs)\n", 0, ":1: syntax error"),
    "no_control": ("no_control.py", "name = 'nothing here'\n", 0, "defines no function control(obs)"),
    "shape": ("shape.py", _with_return('    return {"tau": tau_x[:3], "state_dot": F_hat_dot}\n'), 0, "of shape (3,)"),
    "1003": (
        "submission_1003/x.py",
        "import not_a_module_mm_lab\n" + THEOREM_2,
        0,
        "ModuleNotFoundError: No module named 'not_a_module_mm_lab'",
    ),
}

#: The teacher's criteria: another force (hidden) and a payload (shown after the due date).
CRITERIA = """
from app.grading import Graded, estimates_force, tracks
from app.sim.scenario import Scenario

OTHER_FORCE = Scenario(controller="estimated", duration=3.5, force_x=-30.0, force_y=35.0)
CRITERIA = (
    Graded("F̂ converges under another force", 2, estimates_force(OTHER_FORCE, 3.0, 1.0, "see Eq. (34)"),
           visibility="hidden"),
    Graded("tracks under another force", 1, tracks(OTHER_FORCE, 3.0, 5e-3, "see Eq. (33)"),
           visibility="after_due_date"),
)
"""
ARGS = ["--lesson", "5", "--call-limit", "0.5", "--memory-limit", "300", "--time-limit", "60", "--quiet"]


@pytest.fixture(autouse=True)
def keep_limits() -> Iterator[None]:
    before = supervisor.current()
    yield
    supervisor.configure(before)


@pytest.fixture(scope="module")
def class_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The submissions, laid out in one folder; the criteria file beside it."""
    root = tmp_path_factory.mktemp("class")
    for where, text, _, _ in SUBMISSIONS.values():
        path = root / "submissions" / where
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    (root / "hidden_criteria.py").write_text(CRITERIA)
    return root


def _grade(class_dir: Path, out: Path, *engine: str) -> list[dict[str, str]]:
    argv = ["grade", str(class_dir / "submissions"), "--criteria", str(class_dir / "hidden_criteria.py")]
    assert main([*argv, *ARGS, "--out", str(out / "grades.csv"), "--results-dir", str(out / "results"), *engine]) == 0
    with (out / "grades.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def local_rows(class_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict[str, str]]]:
    out = tmp_path_factory.mktemp("local")
    before = supervisor.current()
    try:
        return out, _grade(class_dir, out, "--workers", "2")
    finally:
        supervisor.configure(before)


def test_a_folder_is_graded_by_one_command_with_the_expected_points_and_reasons(
    local_rows: tuple[Path, list[dict[str, str]]],
) -> None:
    _, rows = local_rows
    by_id = {r["id"]: r for r in rows}
    assert set(by_id) == set(SUBMISSIONS)
    for sid, (where, _, points, reason) in SUBMISSIONS.items():
        row = by_id[sid]
        assert row["file"].endswith(where) and float(row["total"]) == points, (sid, row["lost"])
        assert reason in row["lost"], (sid, row["lost"])
        assert (row["lost"] == "") == (points == 13) and float(row["wall_s"]) >= 0
    flipped = by_id["1001"]
    assert flipped["runs 4 s without a Python error"] == "1" and flipped["F̂ converges under another force"] == "0"


def test_the_results_json_carries_each_criterions_visibility_and_hides_hidden_scenarios(
    local_rows: tuple[Path, list[dict[str, str]]],
) -> None:
    out, rows = local_rows
    correct = json.loads((out / "results" / "correct.json").read_text())
    assert correct["score"] == 13 and len(correct["tests"]) == 6
    visibility = [t.get("visibility", "visible") for t in correct["tests"]]
    assert visibility == ["visible"] * 4 + ["hidden", "after_due_date"]
    flipped = json.loads((out / "results" / "1001.json").read_text())
    for test in flipped["tests"][4:]:
        assert test["output"] == "not passed (a hidden test: what it runs is not shown)"
    shown = json.dumps(flipped["tests"][4:], ensure_ascii=False)
    assert "30" not in shown and "35" not in shown and "3 s" not in shown
    by_id = {r["id"]: r for r in rows}
    assert "F̂ converges under another force: " in by_id["1001"]["lost"]  # the teacher's table says why


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A real scheduler and one `dask worker` with two worker processes on loopback."""
    pytest.importorskip("distributed")
    with (tmp_path_factory.mktemp("dask") / "cluster.log").open("wb") as log, local_cluster(2, log) as address:
        yield address


def test_a_dask_cluster_gives_identical_grades(
    class_dir: Path,
    local_rows: tuple[Path, list[dict[str, str]]],
    dask_cluster: str,
    tmp_path: Path,
) -> None:
    rows = _grade(class_dir, tmp_path, "--dask", dask_cluster)
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in rows] == [
        {k: v for k, v in r.items() if k != "wall_s"} for r in local_rows[1]
    ]
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == sorted(f"{s}.json" for s in SUBMISSIONS)


def test_submissions_are_found_in_files_folders_globs_and_gradescope_exports(tmp_path: Path) -> None:
    export = tmp_path / "assignment_export"
    for where in ("submission_7/a.py", "submission_8/05_force_estimation.py", "submission_8/helper.py", "bob.py"):
        (export / where).parent.mkdir(parents=True, exist_ok=True)
        (export / where).write_text("def control(obs):\n    pass\n" if "helper" not in where else "X = 1\n")
    (export / "submission_9").mkdir()
    (export / "__pycache__").mkdir()
    found = find_submissions([str(export), str(export / "*.py")], "05_force_estimation.py")
    assert [(s.id, s.path.name if s.path else None) for s in found] == [
        ("bob", "bob.py"),
        ("7", "a.py"),
        ("8", "05_force_estimation.py"),
        ("9", None),
    ]
    assert "no .py file" in found[3].problem


def test_a_submission_without_a_file_is_a_row_and_bad_arguments_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "submission_5").mkdir()
    out = tmp_path / "grades.csv"
    assert main(["grade", str(tmp_path), "--lesson", "5", "--out", str(out), "--workers", "1", "--quiet"]) == 0
    rows = list(csv.DictReader(out.open(newline="")))
    assert [(r["id"], r["total"]) for r in rows] == [("5", "0")] and "no .py file" in rows[0]["lost"]
    for argv, message in (
        ([str(tmp_path / "nothing*.py")], "no file matches"),
        ([str(tmp_path), "--criteria", str(tmp_path / "none.py")], "no such criteria file"),
        ([str(tmp_path), "--results", str(tmp_path / "r.json")], "--results-dir"),
    ):
        with pytest.raises(SystemExit) as info:
            main(["grade", *argv, "--lesson", "5"])
        assert info.value.code == 2
        assert message in capsys.readouterr().err


def test_a_students_folder_name_is_never_a_spreadsheet_formula(tmp_path: Path) -> None:
    """A folder named like a formula (CSV injection) lands in grades.csv as text, quoted."""
    (tmp_path / '=HYPERLINK("x")').mkdir()
    out = tmp_path / "grades.csv"
    assert main(["grade", str(tmp_path), "--lesson", "5", "--out", str(out), "--workers", "1", "--quiet"]) == 0
    (row,) = list(csv.DictReader(out.open(newline="")))
    assert row["id"] == '\'=HYPERLINK("x")' and not row["lost"].startswith(("=", "+", "-", "@"))
    assert text_cell("-1") == "'-1" and text_cell("ada") == "ada"


def test_grade_one_file_with_the_teachers_criteria_writes_their_visibility(class_dir: Path, tmp_path: Path) -> None:
    results = tmp_path / "results.json"
    argv = ["grade", str(class_dir / "submissions" / "correct.py"), "--criteria", str(class_dir / "hidden_criteria.py")]
    assert main([*argv, "--lesson", "5", "--results", str(results), "--quiet"]) == 0
    tests = json.loads(results.read_text())["tests"]
    assert [t.get("visibility") for t in tests] == [None] * 4 + ["hidden", "after_due_date"]
    assert tests[4]["output"] == "passed (a hidden test: what it runs is not shown)"


def test_the_class_figure_and_statistics(tmp_path: Path) -> None:
    from app.class_report import save_figure, summary
    from app.grade_jobs import GradeRow
    from app.grading import Result

    def row(i: int, a: float, b: float) -> GradeRow:
        results = (Result("a", a, 1.0, "why a"), Result("b", b, 2.0, "why b", "hidden"))
        return GradeRow(i, f"s{i}", f"s{i}.py", results, 1.0)

    rows = [row(0, 1, 2), row(1, 0, 2), row(2, 0, 0)]
    text = summary(rows)
    assert "total: mean 1.67/3, median 2/3, full marks 1/3" in text
    assert "     33 %   0.333       0  a (1 points)" in text and "67 %" in text and "[hidden]" in text
    save_figure(rows, "a class", tmp_path / "class.png")
    assert (tmp_path / "class.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_leaderboard_ranks_theorem_3_above_no_compensation_and_a_looping_file_last(tmp_path: Path) -> None:
    solutions = ROOT / "lessons" / "exercises" / "solutions"
    theorem_3 = (solutions / "07_parameter_estimation.py").read_text()
    (tmp_path / "theorem3.py").write_text(theorem_3)
    (tmp_path / "none.py").write_text((solutions / "03_no_compensation.py").read_text())
    looping = "\n_good = control\n\n\ndef control(obs):\n    while obs.t > 0.5:\n        pass\n    return _good(obs)\n"
    (tmp_path / "loops.py").write_text(theorem_3 + looping)
    out, page = tmp_path / "board.csv", tmp_path / "board.html"
    argv = ["leaderboard", str(tmp_path / "*.py"), "--lesson", "7", "--samples", "1", "--duration", "3"]
    argv += ["--call-limit", "0.5", "--out", str(out), "--html", str(page), "--anonymise", "--replays", "1", "--quiet"]
    assert main(argv) == 0
    rows = list(csv.DictReader(out.open(newline="")))
    assert [r["id"] for r in rows] == ["theorem3", "none", "loops"]
    assert float(rows[0]["e_ee_rms"]) < float(rows[1]["e_ee_rms"]) and rows[2]["completed"] == "0"
    assert "loops.py:" in rows[2]["reason"] and "did not return within 0.5 s" in rows[2]["reason"]
    text = page.read_text()
    assert "loops" not in text and "theorem3" not in text and "submission 1" in text
    assert "src=" not in text and "<script" not in text  # offline: nothing fetched
    assert re.findall(r'href="([^"]*)"', text) == ["board_replays/1.html"]  # the winner's run, published
    replay = (tmp_path / "board_replays" / "1.html").read_text()
    assert "theorem3" not in replay and "submission_3.py" in replay  # the third named (sorted glob)


def test_the_leaderboard_page_shows_ids_and_reasons_literally() -> None:
    from app.leaderboard import Entry, ranked
    from app.leaderboard_page import page

    good = Entry(0, "<i>alice&", "a.py", ({"e_ee_rms": 0.1, "e_ee_final": 0.01},), "", 1.0)
    early = Entry(1, "bob", "b.py", (None,), "controller_error: b.py:3: <script>alert(1)</script>", 1.0)
    tied = Entry(2, "carol", "c.py", ({"e_ee_rms": 0.1, "e_ee_final": 0.001},), "", 1.0)
    entries = ranked([early, good, tied], "e_ee_rms", "e_ee_final")
    assert [e.id for e in entries] == ["carol", "<i>alice&", "bob"]  # the second metric breaks the tie
    text = page(entries, "e_ee_rms", "e_ee_final", "a <b>class</b>", "1 scenario", anonymise=False)
    assert "&lt;i&gt;alice&amp;" in text and "&lt;script&gt;" in text
    assert "<i>" not in text and "<script" not in text and "<b>" not in text


def test_the_grading_page_shows_the_generated_usage_of_a_class_grade_and_the_leaderboard() -> None:
    from app.cli.reference import expand

    page = expand((ROOT / "docs" / "grading.md").read_text())
    for flag in ("--results-dir", "--criteria", "--dask tcp://HOST:PORT", "--workers N"):
        assert flag in page.split("## Grading a class")[1].split("## Hidden tests")[0]
    board = page.split("## Leaderboard")[1].split("## Throughput")[0]
    assert "--anonymise" in board and "--scenarios FILE.json" in board
    assert "--replays N" in board and "--tie-metric" in board


def test_the_leaderboards_scenarios_are_seeded_draws_over_the_lesson_or_read_from_a_file(tmp_path: Path) -> None:
    from app.cli import build_parser
    from app.cli.leaderboard import scenarios_of
    from app.errors import MMLabError

    def drawn(*flags: str) -> list[dict[str, object]]:
        return scenarios_of(build_parser().parse_args(["leaderboard", "x.py", "--lesson", "7", *flags]))

    first = drawn("--samples", "3", "--seed", "4")
    assert first == drawn("--samples", "3", "--seed", "4") != drawn("--samples", "3", "--seed", "5")
    assert len(first) == 3 and all(s["duration"] == 4.0 for s in first)
    assert all(20 <= float(s["force_x"]) <= 80 and -40 <= float(s["force_y"]) <= 40 for s in first)  # type: ignore[arg-type]
    assert len({(s["force_x"], s["force_y"]) for s in first}) == 3
    listed = tmp_path / "scenarios.json"
    listed.write_text(json.dumps([first[0], {"scenario": first[1]}]))
    assert drawn("--scenarios", str(listed)) == first[:2]
    listed.write_text('{"not": "a list"}')
    with pytest.raises(MMLabError, match="not a JSON list of scenarios"):
        drawn("--scenarios", str(listed))


def test_grade_workers_above_the_cores_are_clamped_with_a_notice(capsys: pytest.CaptureFixture[str]) -> None:
    from app.cli import build_parser
    from app.cli.common import engine_for
    from app.sim.sweep_engines import available_cores

    cores = available_cores()
    args = build_parser().parse_args(["grade", "a.py", "b.py", "--lesson", "5", "--workers", "64"])
    engine = engine_for("grade", args, 100)  # not entered: no process starts
    assert getattr(engine, "workers", 1) == cores
    notice = f"mm-lab grade: --workers 64 is more than the {cores} cores here; using {cores}"
    assert capsys.readouterr().err.strip() == notice
