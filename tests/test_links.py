"""Links set the scenario and lesson for one browser, validated like any input (class UX, B4).

Pure parsing and planning first; then the link applied by a running server to the run of the seat
whose page reported it, with raw websocket clients writing what the page script writes.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

import polling
from live_app import lab_mode, presenter, shared
from viser_wire import WireClient, WireSwarm

from app.lesson import discover_lessons
from app.sim import controller_files as student
from app.sim.scenario import Scenario
from app.ui.panel.link_panel import COPIED, HELD_NOTICE, LINK_LABEL, NOT_COPIED
from app.ui.panel.links import LINK_SETTINGS, MAX_QUERY, link_query, page_address, parse_link, plan_link
from app.ui.run.controller_choices import ControllerChoices
from app.ui.server import AppServer, Rates

LESSONS = discover_lessons()
SOLUTION = Path(__file__).resolve().parents[1] / "lessons" / "exercises" / "solutions" / "05_force_estimation.py"
wait_for = functools.partial(polling.wait_for, timeout=15.0)


def test_a_link_sets_the_scenario_and_the_lesson() -> None:
    link = parse_link("?lesson=5&controller=none&kf=0.001&force-x=30&lambda=1.5&sensor-bias=1,-2", Scenario())
    assert link.lesson == "5" and not link.notices
    assert link.changes == {
        "controller": "none",
        "Kf": (0.001,),
        "force_x": 30.0,
        "lam": (1.5,),
        "sensor_bias": (1.0, -2.0),
    }
    assert Scenario().replace(**link.changes).Kf == (0.001,)


def test_bad_parameters_are_ignored_with_a_notice_each() -> None:
    link = parse_link("controller=rm%20-rf&kf=abc&k=-5&dt=nan&gain=3&force=sine&kf=1e-9&lambda=1,2", Scenario())
    assert link.changes == {"force": "sine"}
    assert len(link.notices) == 7, link.notices
    assert "unknown controller" in link.notices[0] and "not a value for K_f" in link.notices[1]
    assert "outside K's range 10 to 10000" in link.notices[2] and "1e-08 to 0.1" in link.notices[5]
    assert "'dt'" in link.notices[3]  # a setting no widget changes live is not a link parameter
    assert "'gain'" in link.notices[4] and "takes 1 number" in link.notices[6]
    assert parse_link("a=" + "x" * MAX_QUERY, Scenario()).notices[0].startswith("link ignored")
    # the status line is markdown: a notice repeats no link, emphasis or markup from the link
    sneaky = parse_link("%5Bclick%5D(http%3A%2F%2Fevil)=1&force=%5Bx%5D(http%3A%2F%2Fe)&kf=**1**", Scenario()).notices
    assert not any(bad in n for n in sneaky for bad in ("](", "**", "://", "[click")), sneaky
    assert sneaky[0] == "unknown parameter '?click??http???evil?'" and sneaky[1].startswith("force='?x??http???e?' (")
    # a controller file is never named by a path; by its label only when the server was started with it
    assert "unknown controller" in parse_link(f"controller={SOLUTION}", Scenario()).notices[0]
    choices = ControllerChoices([student.trust(SOLUTION)])
    label = choices.labels()[-1]
    assert parse_link(link_query(Scenario(), base=Scenario(controller="none")), Scenario()).changes == {
        "controller": "adaptive"
    }
    sc = Scenario(controller=str(SOLUTION))
    query = link_query(sc, choices=choices)
    assert str(SOLUTION.parent) not in query and SOLUTION.name in query
    assert parse_link(query, Scenario(), choices).changes == {"controller": str(SOLUTION)}
    assert "unknown controller" in parse_link(query, Scenario()).notices[0]  # a server not started with it
    assert label.endswith(f"({SOLUTION.name})")


def test_copy_link_round_trips() -> None:
    sc = Scenario(controller="estimated", Kf=(1e-4,), force="square", force_period=4.0, sensor_bias=(1.0, -2.0))
    query = link_query(sc, lesson="6")
    link = parse_link(query, Scenario())
    assert link.lesson == "6" and not link.notices
    assert Scenario().replace(**link.changes) == sc
    assert link_query(Scenario()) == ""
    odd = Scenario(force_x=30.000000000000004, K=(123.456789012345,))  # a slider's float: reopened exactly
    assert Scenario().replace(**parse_link(link_query(odd), Scenario()).changes) == odd


def test_a_plan_opens_the_lesson_then_its_changes_and_names_what_it_ignored() -> None:
    five = next(lesson for lesson in LESSONS if lesson.number == 5)
    start = Scenario(force_x=20.0)  # what the server was started with
    plan = plan_link("?lesson=5&kf=0.001&gain=3&k=1e9", LESSONS, start)
    assert plan is not None and plan.lesson is five
    assert plan.target == five.scenario.replace(Kf=(0.001,))  # on the lesson's scenario, not on `start`
    assert plan.changed == ("Kf",)
    assert plan.notice() == (
        "link: lesson 5, K_f = 0.001; ignored unknown parameter 'gain'; k='1e9' (outside K's range 10 to 10000)"
    )
    by_slug = plan_link("lesson=force_estimation", LESSONS, start)
    assert by_slug is not None and by_slug.lesson is five and by_slug.target == five.scenario
    plan = plan_link("?lesson=99&controller=none", LESSONS, start)
    assert plan is not None and plan.lesson is None and plan.target == start.replace(controller="none")
    assert "lesson='99' (no such lesson: 1 to 9)" in plan.notice()
    assert plan_link("", LESSONS, start) is None and plan_link("?", LESSONS, start) is None
    # the round trip through a lesson: the link holds only what differs from the lesson
    changed = five.scenario.replace(force_x=-40.0, controller="adaptive")
    query = link_query(changed, "5", base=five.scenario)
    assert query == "?lesson=5&controller=adaptive&force-x=-40.0"
    again = plan_link(query, LESSONS, start)
    assert again is not None and again.target == changed and not again.ignored


def test_viser_s_own_websocket_parameter_is_no_link_parameter() -> None:
    """Under a path prefix (Jupyter's proxy) viser's page adds ?websocket=... to its address: no notice for it."""
    href = "http://127.0.0.1:8888/user/ada/mm-lab/index.html?websocket=ws://127.0.0.1:8888/user/ada/mm-lab/index.html"
    base, query = page_address(href)
    assert base == "http://127.0.0.1:8888/user/ada/mm-lab/index.html"
    assert parse_link(query, Scenario()) == parse_link("", Scenario())
    link = parse_link(query + "&kf=0.01&lesson=5", Scenario())
    assert link.changes == {"Kf": (0.01,)} and link.lesson == "5" and not link.notices


def test_the_page_address_gives_the_base_and_the_query() -> None:
    assert page_address("http://192.168.1.20:8080/?lesson=5") == ("http://192.168.1.20:8080/", "?lesson=5")
    assert page_address("https://lab.example.org/mm/") == ("https://lab.example.org/mm/", "")
    assert page_address("?kf=1") == (None, "?kf=1")
    for bad in ("javascript:alert(1)//?a=1", "http://a b/?x", "file:///etc/passwd", 'http://h/"><img>'):
        assert page_address(bad)[0] is None, bad


def test_the_page_channel_accepts_only_its_own_tokens() -> None:
    from app.ui.page.page_script import KEYS, parse_message, script_html

    assert parse_message("key:space|3") == ("key", "space")
    assert parse_message("url:?lesson=5|1") == ("url", "?lesson=5")
    assert parse_message("url:http://h:1/?a=1|b|2") == ("url", "http://h:1/?a=1|b")
    assert parse_message("copy:ok|4") == ("copy", "ok") and parse_message("copy:no|5") == ("copy", "no")
    for bad in ("key:rm -rf|1", "key:space", "exec:1|2", "__mm_page__", "x" * 3000, "key:space|x", "copy:x|1"):
        assert parse_message(bad) is None
    assert set(KEYS.values()) >= {"space", "right", "left", "r", "f", "p", "help"}
    page = script_html()
    assert page.startswith("<img") and "<script" not in page and '"' not in page[page.index("onerror=") + 9 : -2]


# -- a running server: the page script played by a websocket client -----------------------------
RATES = Rates(scene=10.0, camera=2.0, plots=2.0, paths=0.5, status=4.0)


def serving(**kwargs: object) -> AppServer:
    return AppServer(Scenario(), port=0, lessons=LESSONS, rates=RATES, **kwargs).start()  # type: ignore[arg-type]


def open_page(swarm: WireSwarm, lab: AppServer, query: str = "", n: int = 1) -> list[WireClient]:
    """n pages at `lab`'s address + query whose script has reported the address (as the page script does)."""
    clients = swarm.connect(lab.urls()[0], n)
    for i, c in enumerate(clients):
        box = wait_for(functools.partial(_find, c, "page"), what="the page channel")
        swarm.set_value(c, box, f"url:{lab.urls()[0]}/{query}|{i + 1}")
    return clients


def _find(c: WireClient, label: str) -> str | None:
    try:
        return c.find(label)
    except KeyError:
        return None


def test_open_mode_applies_a_link_to_the_shared_run_and_copies_it(swarm: WireSwarm) -> None:
    lab = serving(mode="open")
    try:
        (page,) = open_page(swarm, lab, "?lesson=5&kf=0.001&gain=3&force-x=999")
        commands, five = shared(lab).commands, next(lesson for lesson in LESSONS if lesson.number == 5)
        wait_for(lambda: commands.lesson is five and commands.scenario.Kf == (0.001,), what="the link applied")
        assert commands.scenario == five.scenario.replace(Kf=(0.001,))
        wait_for(lambda: shared(lab).runner.query(lambda s: s.scenario.Kf) == (0.001,), what="K_f in the simulation")
        text = wait_for(lambda: "ignored" in page.shown_text() and page.shown_text(), what="it")
        assert "link: lesson 5, K_f = 0.001; ignored unknown parameter 'gain'; force-x='999'" in text
        swarm.set_value(page, page.find("Copy link"), True)
        field = page.find(LINK_LABEL)
        wait_for(lambda: page.values.get(field), what="the link in its field")
        assert page.values[field] == f"{lab.urls()[0]}/?lesson=5&kf=0.001"
        swarm.set_value(page, field, "http://evil/")  # the field shows the server's link only
        wait_for(lambda: page.values[field] == f"{lab.urls()[0]}/?lesson=5&kf=0.001", what="the link put back")
        swarm.set_value(page, page.find("page"), "copy:no|9")
        wait_for(lambda: NOT_COPIED[:40] in page.shown_text(), what="the select-it-by-hand notice")
        swarm.set_value(page, page.find("page"), "copy:ok|10")
        wait_for(lambda: COPIED in page.shown_text(), what="the copied notice")
        # a second browser's link without a lesson: the lesson closes, its settings on the served ones from t = 0
        generation = shared(lab).runner.snapshot.generation
        open_page(swarm, lab, "?controller=none")
        wait_for(lambda: commands.lesson is None and commands.scenario == Scenario(controller="none"), what="no lesson")
        wait_for(lambda: shared(lab).runner.snapshot.generation > generation, what="the restart")
        wait_for(lambda: "lesson 5 closed" in page.shown_text(), what="the notice saying so")
    finally:
        lab.stop()


def test_presenter_mode_applies_only_the_unlocked_teachers_link(swarm: WireSwarm) -> None:
    lab = serving(mode="presenter", passcode="4321")
    try:
        commands = shared(lab).commands
        viewer, teacher = open_page(swarm, lab, "?lesson=4&controller=none", n=2)
        wait_for(lambda: HELD_NOTICE[:40] in viewer.shown_text(), what="the viewer told the link is not applied")
        wait_for(lambda: HELD_NOTICE[:40] in teacher.shown_text(), what="the locked teacher's page too")
        assert commands.lesson is None and commands.scenario == Scenario()
        swarm.set_value(teacher, teacher.find("passcode"), "4321")
        swarm.set_value(teacher, teacher.find("Unlock"), True)
        four = next(lesson for lesson in LESSONS if lesson.number == 4)
        wait_for(
            lambda: commands.lesson is four and commands.scenario == four.scenario.replace(controller="none"),
            what="the teacher's link applied on unlock",
        )
        wait_for(lambda: "link: lesson 4, controller = none" in teacher.shown_text(), what="the teacher's notice")
        version = commands.version
        swarm.set_value(teacher, teacher.find("Lock again"), True)
        swarm.set_value(teacher, teacher.find("passcode"), "4321")
        swarm.set_value(teacher, teacher.find("Unlock"), True)  # once per page load, not at every unlock
        wait_for(lambda: not teacher.disabled(teacher.find("F_x [N]")), what="unlocked again")
        assert commands.version == version
        assert len(presenter(lab).seats) == 2
    finally:
        lab.stop()


def test_lab_mode_applies_a_link_to_that_students_simulation_only(swarm: WireSwarm) -> None:
    lab = serving(mode="lab", max_sims=2)
    try:
        plain, linked = open_page(swarm, lab, "", n=1) + open_page(swarm, lab, "?controller=measured&kf=0.002")
        sessions = lab_mode(lab).by_client
        wait_for(lambda: len(sessions) == 2, what="two lab seats")
        wait_for(
            lambda: sorted(s.commands.scenario.controller for s in sessions.values()) == ["adaptive", "measured"],
            what="the linked seat on measured, the other one on the default",
        )
        wait_for(lambda: "link: controller = measured, K_f = 0.002" in linked.shown_text(), what="its notice")
        assert "link:" not in plain.shown_text()
    finally:
        lab.stop()


def test_the_docs_links_open_what_they_say() -> None:
    readme = (Path(__file__).resolve().parents[1] / "docs" / "classroom.md").read_text()
    part = readme[readme.index("## Links") :].split("\n#")[0]
    links = [line.strip() for line in part.splitlines() if line.strip().startswith("http://")]
    assert len(links) == 2
    names = set(re.findall(r"`\??([a-z-]+)(?:=[^`]*)?`", part[: part.index("Lesson 5 with")]))
    assert names == {"lesson"} | {s.flag.lstrip("-") for s in LINK_SETTINGS if s.flag}
    plans = [plan_link(page_address(link)[1], LESSONS, Scenario()) for link in links]
    assert all(plan is not None and not plan.ignored for plan in plans), [p.notice() for p in plans if p]
    assert plans[0] is not None and plans[0].lesson is not None and plans[0].lesson.number == 5
    assert plans[0].target.Kf == (0.0005,)
    assert plans[1] is not None and plans[1].target == Scenario(controller="none", Kf=(0.001,))
