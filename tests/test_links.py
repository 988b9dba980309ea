"""Links set the scenario and lesson for one browser, validated like any input (class UX, B4)."""

from __future__ import annotations

from app.sim.scenario import Scenario
from app.ui.links import MAX_QUERY, link_query, parse_link


def test_a_link_sets_the_scenario_and_the_lesson() -> None:
    link = parse_link("?lesson=5&controller=none&kf=0.001&force-x=30&lambda=1,2,3,4", Scenario())
    assert link.lesson == "5" and not link.notices
    assert link.changes == {"controller": "none", "Kf": (0.001,), "force_x": 30.0, "lam": (1.0, 2.0, 3.0, 4.0)}
    assert Scenario().replace(**link.changes).Kf == (0.001,)


def test_bad_parameters_are_ignored_with_a_notice_each() -> None:
    link = parse_link("controller=rm%20-rf&kf=abc&k=-5&dt=nan&gain=3&force=sine", Scenario())
    assert link.changes == {"force": "sine"}
    assert len(link.notices) == 5
    assert "unknown controller" in link.notices[0] and "'gain'" in link.notices[4]
    assert parse_link("a=" + "x" * MAX_QUERY, Scenario()).notices[0].startswith("link ignored")


def test_copy_link_round_trips() -> None:
    sc = Scenario(controller="estimated", Kf=(1e-4,), force="square", force_period=4.0, sensor_bias=(1.0, -2.0))
    query = link_query(sc, lesson="6")
    link = parse_link(query, Scenario())
    assert link.lesson == "6" and not link.notices
    assert Scenario().replace(**link.changes) == sc
    assert link_query(Scenario()) == ""


def test_the_page_channel_accepts_only_its_own_tokens() -> None:
    from app.ui.page_script import KEYS, parse_message, script_html

    assert parse_message("key:space|3") == ("key", "space")
    assert parse_message("url:?lesson=5|1") == ("url", "?lesson=5")
    for bad in ("key:rm -rf|1", "key:space", "exec:1|2", "__mm_page__", "x" * 3000, "key:space|x"):
        assert parse_message(bad) is None
    assert set(KEYS.values()) >= {"space", "right", "left", "r", "f", "p", "help"}
    page = script_html()
    assert page.startswith("<img") and "<script" not in page and '"' not in page[page.index("onerror=") + 9 : -2]
