"""The clock's goal book (people's goal changes, restore on rejoin, goals unmet), driven
with scripted control and requests messages: no event loop, no transport."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from distarch.runtime import messages as M
from distarch.runtime.protocol.goalbook import ADDED_POSITION_BASE, GoalBook

HEAD = {"v": M.PROTOCOL_VERSION, "host": "robot", "epoch": 1}
SPEC = {"name": "visit_green", "behavior": {"type": "corridor_go_to"}}


def ctl(request: str, op: str, **change: Any) -> M.Control:
    ch = None if op == "list" else M.GoalChange(op=op, **change)  # type: ignore[arg-type]
    return M.Control(v=M.PROTOCOL_VERSION, host="alice", request=request, op=op, change=ch)  # type: ignore[arg-type]


def requests(host: str, goals: dict[str, str], unmet: list[str], **kw: Any) -> M.Requests:
    return M.Requests(v=M.PROTOCOL_VERSION, host=host, cycle=0, requests=[], goals=goals,
                      unmet=unmet, **kw)  # fmt: skip


def test_an_add_is_scheduled_at_the_next_cycle_and_ranked_after_the_file() -> None:
    book = GoalBook(["nav", "nav2"])
    book.due(0)  # cycle 0 has started
    r = book.on_control(ctl("r1", "add", goal="visit_green", spec=SPEC), HEAD)
    assert (r.ok, r.cycle, r.detail) == (True, 1, "add visit_green at cycle 1")
    assert book.adds_pending()
    (ch,) = book.due(1)
    assert (ch.host, ch.cycle, ch.position) == ("nav", 1, ADDED_POSITION_BASE + 1)
    assert not book.adds_pending() and book.due(2) == []


def test_a_request_sent_again_gets_the_same_reply_and_changes_once() -> None:
    book = GoalBook(["nav"])
    first = book.on_control(ctl("r1", "add", goal="g", spec=SPEC), HEAD)
    again = book.on_control(ctl("r1", "add", goal="g", spec=SPEC), HEAD)
    assert again is first and len(book.changes) == 1


def test_refusals_name_the_reason() -> None:
    book = GoalBook(["nav"], goal_builder=lambda spec: (_ for _ in ()).throw(ValueError("no")))
    book.due(5)
    cases = {
        "r1": ctl("r1", "add", goal="g", spec=SPEC),
        "r2": ctl("r2", "add", goal="g"),
        "r3": ctl("r3", "add", goal="g", spec=SPEC, host="elsewhere"),
        "r4": ctl("r4", "add", goal="g", spec=SPEC, cycle=2),
        "r5": ctl("r5", "remove", goal="nothing"),
    }
    details = {k: book.on_control(c, HEAD).detail for k, c in cases.items()}
    assert details == {
        "r1": "bad goal: no",
        "r2": "add needs a goal spec",
        "r3": "host 'elsewhere' is not a behavior host of this deployment",
        "r4": "cycle 2 has already started",
        "r5": "no goal 'nothing'",
    }
    assert book.changes == []


def test_a_listing_is_never_kept_and_shows_the_states() -> None:
    book = GoalBook(["nav"])
    book.reported(3, {"nav": requests("nav", {"visit": "active"}, ["visit"])})
    r = book.on_control(ctl("r1", "list"), HEAD)
    assert r.ok and [(g.goal, g.state, g.cycle) for g in r.goals] == [("visit", "active", 3)]
    assert book.replies == {}


def test_a_rejoining_host_is_told_its_met_goals_and_the_changes_it_took() -> None:
    book = GoalBook(["nav", "nav2"])
    book.reported(0, {"nav": requests("nav", {"visit": "met"}, []),
                      "nav2": requests("nav2", {"other": "met"}, [])})  # fmt: skip
    book.on_control(ctl("r1", "add", goal="g", spec=SPEC), HEAD)
    book.taken(book.due(0))
    restore = book.restore(["nav", "robot"])
    assert set(restore) == {"nav"}  # only behavior hosts
    assert restore["nav"].met == ["visit"] and [c.goal for c in restore["nav"].changes] == ["g"]


def test_a_silent_host_keeps_its_goals_unmet() -> None:
    book = GoalBook(["nav", "nav2"])
    assert book.reported(0, {}) == ["(the goals of nav)", "(the goals of nav2)"]
    book.reported(1, {"nav": requests("nav", {"a": "active"}, ["a"]),
                      "nav2": requests("nav2", {}, [])})  # fmt: skip
    assert book.reported(2, {"nav2": requests("nav2", {}, [])}) == ["a"]  # nav's last word
    removed = requests("nav", {}, [], events=[{"goal": "a", "event": "removed"}])
    book.reported(3, {"nav": removed})
    assert book.states["a"].state == "removed"


def test_an_added_goal_that_takes_a_name_in_use_is_refused_not_dropped_later() -> None:
    # The corridor's file: visit_red's behavior is go_to_red. An added goal whose
    # behavior has that name was answered "ok", then refused on its host (two behaviors
    # of one name), and the goal silently never ran.
    from distarch.runtime.deployment import load_deployment

    plan = load_deployment(Path(__file__).resolve().parents[2] / "deploy" / "corridor.yaml")
    names = plan.goal_names()
    assert names["behavior:go_to_red"] == "visit_red"
    assert names["goal:visit_blue"] == "visit_blue"
    book = GoalBook(["nav", "nav2"], goal_builder=plan.goal_builder, goal_names=names)
    clash = {
        "name": "visit_blue_too",
        "behavior": {"type": "corridor_go_to", "params": {"target": 3.0}},
        "behavior_name": "go_to_red",
    }
    r = book.on_control(ctl("r1", "add", goal="visit_blue_too", spec=clash), HEAD)
    assert not r.ok and "behavior name 'go_to_red' is taken by goal 'visit_red'" in r.detail
    fine = {**clash, "name": "visit_blue_2", "behavior_name": "go_to_blue_2"}
    assert book.on_control(ctl("r2", "add", goal="visit_blue_2", spec=fine), HEAD).ok
    # Its names are taken from now on.
    again = {**fine, "name": "visit_blue_3"}
    r3 = book.on_control(ctl("r3", "add", goal="visit_blue_3", spec=again), HEAD)
    assert not r3.ok and "taken by goal 'visit_blue_2'" in r3.detail

    # Two namespaces, as on a host: a goal may be named as another goal's behavior.
    ok = {**fine, "name": "go_to_red", "behavior_name": "fresh_behavior"}
    assert book.on_control(ctl("r4", "add", goal="go_to_red", spec=ok), HEAD).ok
