"""The teacher's class view in lab mode, through the real server and raw websocket students (`viser_wire`).

One teacher (a seat that typed the passcode) and 10 students: rows come and go with the students,
a diverged student shows as stopped with its reason within 2 s, *Send lesson* reaches every seat,
the class table has a row per seat ever connected, and a student's forged messages aimed at the
teacher's widgets (or another seat's) change nothing.
"""

from __future__ import annotations

import csv
import functools
import io
import re
import time
import zipfile
from typing import Any

import polling
import pytest
from live_app import lab_mode
from viser_wire import WireClient, WireSwarm, shown

from app.lesson import discover_lessons
from app.sim.scenario import Scenario
from app.ui.modes.class_roll import NAME_MAX, ClassRoll, class_csv, clean_name, pick_seats, read_row
from app.ui.modes.class_table import row_markdown
from app.ui.panel.links import link_name, parse_link
from app.ui.server import AppServer, Rates

RATES = Rates(scene=8.0, camera=2.0, plots=1.0, paths=0.5, status=2.0)
PASSCODE = "2718"
STUDENTS = 10

wait_for = functools.partial(polling.wait_for, timeout=20.0, poll=0.05)


def start_lab(**kwargs: Any) -> AppServer:
    kwargs.setdefault("lessons", discover_lessons())
    return AppServer(Scenario(), port=0, mode="lab", passcode=PASSCODE, rates=RATES, **kwargs).start()


def join(lab: AppServer, swarm: WireSwarm, n: int) -> list[WireClient]:
    clients = swarm.connect(lab.urls()[0], n)
    for c in clients:
        wait_for(functools.partial(c.has, "Unlock"), what="a seat's panel")
    return clients


def unlock(swarm: WireSwarm, teacher: WireClient, passcode: str = PASSCODE) -> None:
    # the teacher box comes after the seat's panel, possibly in a later frame than the widget waited for
    wait_for(lambda: teacher.has("passcode") and teacher.has("Unlock"), what="the teacher box")
    swarm.set_value(teacher, teacher.find("passcode"), passcode)
    swarm.set_value(teacher, teacher.find("Unlock"), True)


def table(teacher: WireClient) -> str:
    """The class table's markdown as the teacher's page shows its characters."""
    for text in teacher.markdown.values():
        if text.startswith("| # | name"):
            return shown(text)
    return ""


def table_rows(teacher: WireClient) -> list[str]:
    return [line for line in table(teacher).splitlines()[2:] if line.startswith("|")]


def by_label_prefix(client: WireClient, prefix: str) -> str:
    hits = [u for u, m in client.widgets.items() if str(m["props"].get("label", "")).startswith(prefix)]
    assert hits, prefix
    return hits[-1]


@pytest.fixture
def lab() -> Any:
    app = start_lab()
    try:
        yield app
    finally:
        app.stop()


def test_names_are_cleaned_and_seats_picked() -> None:
    assert clean_name("  Ada\n\tLovelace\x00 ") == "Ada Lovelace"
    assert len(clean_name("x" * 500)) == NAME_MAX and clean_name(None) == "" and clean_name(42) == ""
    assert pick_seats("all", [1, 2, 3]) == [1, 2, 3] and pick_seats("", [1, 2]) == [1, 2]
    assert pick_seats("1, 3 9 x", [1, 2, 3]) == [1, 3] and pick_seats(None, [4]) == [4]
    roll = ClassRoll()
    record = roll.join(7, None, None)
    assert record.label == "Seat 1" and roll.rename(7, "![x](http://h/i.png)") == "![x](http://h/i.png)"
    line = row_markdown(read_row(record))
    assert "](" not in line and "http://" not in line  # shown literally, never a link or an image
    roll.leave(7)
    assert [r.number for r in roll.ever()] == [1] and not roll.connected()
    data = class_csv([read_row(r) for r in roll.ever()]).decode()
    assert data.splitlines()[0].startswith("seat,name,state")


def test_a_link_gives_a_name_and_is_not_a_setting() -> None:
    assert link_name("?lesson=5&name=Ada%20L") == "Ada L" and link_name("?lesson=5") is None
    assert link_name("name=" + "x" * 3000) is None  # longer than any link read
    assert parse_link("?name=Ada&kf=0.001", Scenario()).notices == ()  # not an unknown parameter


def test_lab_takes_a_passcode_and_prints_where() -> None:
    app = AppServer(mode="lab")
    assert app.passcode is not None and len(app.passcode) == 6
    assert AppServer(mode="lab", passcode="s3cret").passcode == "s3cret"


def test_class_view_follows_the_room(lab: AppServer, swarm: WireSwarm) -> None:
    (teacher,) = join(lab, swarm, 1)
    students = join(lab, swarm, STUDENTS)
    mode = lab_mode(lab)
    wait_for(lambda: len(mode.roll.connected()) == STUDENTS + 1, what="every seat in the roll")
    told = lambda c: any("teacher can see your run" in n.get("body", "") for n in c.notifications)  # noqa: E731
    wait_for(lambda: all(map(told, students)), what="every student told, once, that the teacher sees their run")
    assert all(sum("teacher can see" in n.get("body", "") for n in c.notifications) == 1 for c in students)
    # a wrong passcode is refused (and rate-limited as in presenter mode); the right one opens the Class tab
    unlock(swarm, teacher, "nope")
    wait_for(lambda: "wrong passcode" in teacher.shown_text(), what="the refusal")
    assert not teacher.has("Download class table")
    unlock(swarm, teacher)
    wait_for(lambda: len(table_rows(teacher)) == STUDENTS + 1, what="one row per seat")
    assert teacher.has("F_x [N]")  # the teacher keeps a seat of their own
    for c in students:  # no student is sent the class view, its names or its controls
        assert not c.has("Download class table") and not c.has("Send lesson") and "| # | name" not in c.markdown_text()
    # names: typed in the box, or from the link; shown literally, to the teacher only
    swarm.set_value(students[0], students[0].find("your name"), "Ada <img src=x onerror=alert(1)> **b**")
    swarm.set_value(students[1], students[1].find("page"), f"url:{lab.urls()[0]}/?name=Grace%20H&lesson=2|1")
    wait_for(lambda: "Grace H" in table(teacher) and "Ada <img" in table(teacher), what="both names")
    raw = next(t for t in teacher.markdown.values() if t.startswith("| # | name"))
    assert "<img" not in raw and "**b**" not in raw and "Ada <img src=x onerror=alert(1)> **b**" in table(teacher)
    assert all("Grace H" not in c.shown_text() for c in students[2:])
    # the others keep their default names, Seat N in join order (which N each got depends on build order)
    assert len(re.findall(r"\| Seat \d+ \|", table(teacher))) == STUDENTS + 1 - 2
    # a student driven to diverge over the wire: stopped, with its reason, within 2 s
    victim = students[2]
    pushed = time.monotonic()
    swarm.set_value(victim, by_label_prefix(victim, "K = "), 4.0)  # log10 K = 4: K = 10000
    wait_for(lambda: "■ stopped" in table(teacher) and "diverged" in table(teacher), timeout=10.0, what="stopped")
    took = time.monotonic() - pushed
    assert took < 2.0, f"the class view showed the divergence after {took:.2f} s"
    assert "1 stopped" in shown(teacher.markdown_text()) or "**1 stopped**" in teacher.markdown_text()
    # rows go when students leave
    swarm.disconnect(students[-2:])
    wait_for(lambda: len(table_rows(teacher)) == STUDENTS - 1, what="two rows gone")
    # send lesson 5 to every seat
    label = next(o for o in teacher.widgets[teacher.find("lesson to send")]["props"]["options"] if o.startswith("5."))
    swarm.set_value(teacher, teacher.find("lesson to send"), label)
    swarm.set_value(teacher, teacher.find("Send lesson"), True)
    own = mode.by_client[min(mode.by_client)]
    others = [s for s in mode.by_client.values() if s is not own]
    fifth = lambda s: s.commands.lesson is not None and s.commands.lesson.number == 5  # noqa: E731
    wait_for(lambda: all(map(fifth, others)), what="lesson 5 on every student's seat")
    assert own.commands.lesson is None or own.commands.lesson.number != 5  # 'all' is every student
    wait_for(lambda: all(s.runner.snapshot.generation > 0 for s in others), what="every student's run restarted")
    # pause all, resume all
    swarm.set_value(teacher, teacher.find("Pause"), True)
    wait_for(lambda: all(s.runner.paused for s in others), what="every student paused")
    assert not own.runner.paused
    swarm.set_value(teacher, teacher.find("Resume"), True)
    wait_for(lambda: not any(s.runner.paused for s in others), what="every student running again")
    # the teacher's own settings to seats 3 and 4 only (as the teacher's link would carry them)
    swarm.set_value(teacher, teacher.find("F_x [N]"), -30.0)
    wait_for(lambda: own.commands.scenario.force_x == -30.0, what="the teacher's own F_x")
    numbers = {r.session: r.number for r in mode.roll.connected()}
    # two seats still connected (which join numbers left depends on the order sessions were built)
    pick = sorted(numbers[s] for s in others)[1:3]
    swarm.set_value(teacher, teacher.find("to seats"), f"{pick[0]}, {pick[1]}")
    swarm.set_value(teacher, teacher.find("Send my settings"), True)
    chosen = [s for s in others if numbers[s] in pick]
    wait_for(lambda: all(s.commands.scenario.force_x == -30.0 for s in chosen), what="the chosen seats at F_x = -30")
    assert all(s.commands.scenario.force_x == 50.0 for s in others if s not in chosen) and len(chosen) == 2
    swarm.set_value(teacher, teacher.find("to seats"), "all")
    # a message to every student
    swarm.set_value(teacher, teacher.find("message"), "Look at the board")
    swarm.set_value(teacher, teacher.find("Send message"), True)
    live = students[:-2]
    wait_for(lambda: all(any(n.get("body") == "Look at the board" for n in c.notifications) for c in live), what="msg")
    # the class table: a row per seat ever connected (the two who left too)
    swarm.set_value(teacher, teacher.find("Download class table"), True)
    got = wait_for(lambda: next((d for d in teacher.downloads.values() if d.complete), None), what="the class table")
    rows = list(csv.DictReader(io.StringIO(got.content.decode())))
    assert got.filename.endswith(".csv") and len(rows) == STUDENTS + 1
    assert sum(r["state"] == "left" for r in rows) == 2 and any(r["name"].startswith("Ada <img") for r in rows)
    assert {r["lesson"] for r in rows if r["state"] != "left"} >= {"5"}
    # every run, zipped
    swarm.set_value(teacher, teacher.find("Download every run"), True)
    zipped = wait_for(
        lambda: next((d for d in teacher.downloads.values() if d.complete and d.filename.endswith(".zip")), None),
        what="the zip",
    )
    names = zipfile.ZipFile(io.BytesIO(zipped.content)).namelist()
    assert len(names) == STUDENTS - 1 and all(n.startswith("seat") and n.endswith(".csv") for n in names)
    assert lab.render_loop.errors == 0 and mode.watch.errors == 0


def test_forged_messages_at_the_teacher_change_nothing(lab: AppServer, swarm: WireSwarm) -> None:
    teacher, student, other = join(lab, swarm, 3)
    unlock(swarm, teacher)
    wait_for(lambda: teacher.has("Download class table"), what="the Class tab")
    mode = lab_mode(lab)
    view = next(iter(mode.teachers.values()))
    sessions = dict(mode.by_client)
    # the student sends every teacher widget's message, and clicks another seat's Reset and F_x
    for label in ("Send lesson", "Pause", "Reset", "Send message", "Download class table", "Download every run"):
        swarm.set_value(student, teacher.find(label), True)
    swarm.set_value(student, teacher.find("to seats"), "all")
    swarm.set_value(student, teacher.find("spotlight"), "3. Seat 3")
    swarm.set_value(student, other.find("F_x [N]"), -99.0)
    swarm.set_value(student, other.find("Pause"), True)
    time.sleep(1.5)
    assert not any(s.runner.paused for s in sessions.values())
    assert all(s.commands.lesson is None and s.commands.scenario.force_x == 50.0 for s in sessions.values())
    assert not student.downloads and not teacher.downloads and all(s.spotlight is None for s in sessions.values())
    assert not any(n.get("title") == "From your teacher" for n in other.notifications)
    assert len(mode.teachers) == 1 and view.refused == 0  # not even delivered to the teacher's callbacks
    # a student's own passcode guesses are rate-limited like presenter mode's
    for _ in range(4):
        unlock(swarm, student, "0000")
    wait_for(lambda: "too many wrong passcodes" in student.shown_text(), what="the rate limit")
    unlock(swarm, student)
    time.sleep(1.0)
    assert not student.has("Download class table")


def test_spotlight_shows_a_student_to_the_teacher(lab: AppServer, swarm: WireSwarm) -> None:
    teacher, student = join(lab, swarm, 2)
    unlock(swarm, teacher)
    wait_for(lambda: teacher.has("spotlight"), what="the Class tab")
    mode = lab_mode(lab)
    spot = teacher.find("spotlight")
    option = wait_for(
        lambda: next((o for o in teacher.props.get(spot, {}).get("options", ())[1:]), None),
        what="the student among the spotlight's choices",
    )
    (cid,) = mode.teachers
    own, theirs = mode.by_client[cid], next(s for c, s in mode.by_client.items() if c != cid)
    swarm.set_value(student, student.find("F_x [N]"), -30.0)
    swarm.set_value(teacher, spot, option)
    wait_for(lambda: own.spotlight is theirs, what="the spotlight on the student's session")
    wait_for(lambda: any(n.get("title") == "Spotlight" for n in student.notifications), what="the notice")
    frames = teacher.robot_frames
    wait_for(lambda: teacher.robot_frames > frames + 5, what="the teacher's scene moving")
    assert theirs.commands.scenario.force_x == -30.0 and own.commands.scenario.force_x == 50.0
    swarm.disconnect([student])
    wait_for(lambda: own.spotlight is None, what="the spotlight back on the teacher's own run")


def test_a_seat_that_cannot_be_read_never_freezes_the_view(lab: AppServer, swarm: WireSwarm, monkeypatch: Any) -> None:
    teacher, _, _ = join(lab, swarm, 3)
    unlock(swarm, teacher)
    wait_for(lambda: len(table_rows(teacher)) == 3, what="three rows")
    mode = lab_mode(lab)
    (view,) = mode.teachers.values()
    broken = next(s for c, s in mode.by_client.items() if c not in mode.teachers)

    def stuck() -> None:
        raise RuntimeError("a seat in a bad state")

    monkeypatch.setattr(broken.runner, "current", stuck)
    before, start = view.refreshes, time.monotonic()
    wait_for(lambda: "could not be read" in table(teacher), what="the broken seat shown as such")
    wait_for(lambda: view.refreshes >= before + 3, what="three more refreshes")
    rate = (view.refreshes - before) / (time.monotonic() - start)
    assert rate >= 1.0, f"the class view refreshed {rate:.2f} times a second"
    assert table(teacher).count("running") >= 2 and mode.watch.errors == 0
