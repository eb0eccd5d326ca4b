"""``act: with_requests``: behaviors offer their commands with their requests.

The mode must give the awards and applied commands of the paper's order
(``after_award``) for behaviors whose command for a mutex depends only on holding
it; what differs is what ``act`` is told (the mutexes it would hold) and that the
losers' offers are dropped, not rejected.
"""

from __future__ import annotations

import pytest

from distarch import (
    ActMode,
    Command,
    ConfigError,
    Engine,
    Goal,
    RejectReason,
    gate,
    select_offered,
)

from .helpers import Flag, Scripted, snap

OFFER = ActMode.WITH_REQUESTS


def _rivals(act: ActMode) -> tuple[Engine, Scripted, Scripted]:
    near = Scripted("near", dist={"distance_m": 1.0})
    far = Scripted("far", dist={"distance_m": 3.0})
    e = Engine([Goal("a", near), Goal("b", far)], mutexes=["motor"], act=act)
    return e, near, far


def test_every_requester_acts_once_as_if_it_won_and_the_winners_offer_is_applied() -> None:
    e, near, far = _rivals(OFFER)
    r = e.step(snap(0))
    assert r.winner("motor") == "near"
    assert r.applied["motor"] == Command(0, "motor", "near", "near", "near@0")
    # Both were told they would hold the motor; the loser's offer is not a rejection.
    assert near.acted() == [(0, frozenset({"motor"}))]
    assert far.acted() == [(0, frozenset({"motor"}))]
    assert r.rejected == ()


def test_both_modes_award_and_apply_the_same() -> None:
    a, _, _ = _rivals(ActMode.AFTER_AWARD)
    b, _, far = _rivals(OFFER)
    for c in range(5):
        if c == 3:
            for e in (a, b):
                e.goals.behavior("far").dist = {"distance_m": 0.5}  # type: ignore[attr-defined]
        ra, rb = a.step(snap(c)), b.step(snap(c))
        assert ra.auctions == rb.auctions
        assert ra.applied == rb.applied
    assert far.acted()[-1] == (4, frozenset({"motor"}))


def test_a_prerequisite_offers_with_its_parents_request() -> None:
    wander = Scripted("smart_wander", dist={})
    go_red = Scripted("go_to_red", dist={"distance_m": 2.0})
    go_blue = Scripted("go_to_blue", dist={"distance_m": 4.0})
    goals = [
        Goal("visit_red", go_red, prerequisites=[Goal("clear_red", wander, Flag(False))]),
        Goal("visit_blue", go_blue),
    ]
    r = Engine(goals, mutexes=["motor"], act=OFFER).step(snap(0))
    assert r.winner("motor") == "go_to_red"
    assert r.owner("motor") == "smart_wander"
    assert r.applied["motor"].via == "go_to_red"
    assert wander.acted() == [(0, frozenset({"motor"}))]
    assert go_red.acted() == []  # blocked: its prerequisite acts for it


def test_a_nested_prerequisite_offers_down_the_chain() -> None:
    leaf = Scripted("leaf", dist={})
    mid = Scripted("mid", dist={})
    top = Scripted("top")
    g = Goal("top", top, prerequisites=[Goal("mid", mid, prerequisites=[Goal("leaf", leaf)])])
    r = Engine([g], mutexes=["motor"], act=OFFER).step(snap(0))
    assert r.owner("motor") == "leaf"
    assert r.applied["motor"].via == "top"


def test_a_behavior_with_two_mutexes_is_told_both_and_each_is_awarded_apart() -> None:
    both = Scripted("both", mutexes=("motor", "camera"), dist={"distance_m": 3.0})
    cam = Scripted("cam", mutexes=("camera",), dist={"distance_m": 1.0})
    e = Engine([Goal("g", both), Goal("c", cam)], mutexes=["motor", "camera"], act=OFFER)
    r = e.step(snap(0))
    assert both.acted() == [(0, frozenset({"motor", "camera"}))]
    assert r.owner("motor") == "both"
    assert r.owner("camera") == "cam"
    assert r.rejected == ()


def test_commands_for_a_mutex_not_requested_are_still_rejected() -> None:
    class Rogue(Scripted):
        def act(self, s, owned):  # type: ignore[no-untyped-def]
            return {"camera": "grab"}

    rogue = Rogue("rogue", dist={"distance_m": 1.0})
    e = Engine([Goal("g", rogue)], mutexes=["motor", "camera"], act=OFFER)
    r = e.step(snap(0))
    assert [(j.command.mutex, j.reason) for j in r.rejected] == [
        ("camera", RejectReason.NO_AWARD)
    ]
    assert e.statistics().rejected_commands == 1


def test_a_behavior_raising_in_act_offers_nothing_and_is_counted() -> None:
    bad = Scripted("bad", dist={"distance_m": 1.0}, raise_in="act")
    good = Scripted("good", dist={"distance_m": 2.0})
    e = Engine([Goal("a", bad), Goal("b", good)], mutexes=["motor"], act=OFFER)
    r = e.step(snap(0))
    assert r.winner("motor") == "bad"  # it still bid: its request went first
    assert "motor" not in r.applied  # but offered no command: the motor idles
    assert [(f.behavior, f.hook) for f in r.faults] == [("bad", "act")]


def test_select_offered_drops_the_losers_offers_and_gates_the_rest() -> None:
    offers = [
        Command(4, "motor", "a", "a", 1),
        Command(4, "motor", "b", "b", 2),
        Command(4, "motor", "c", None, 3),
    ]
    chosen, rejected = select_offered(4, "motor", "b", offers)
    assert chosen == offers[1]
    assert [(j.command.behavior, j.reason) for j in rejected] == [("c", RejectReason.NOT_OWNER)]
    # gate() would have rejected the loser's offer too: that is the difference.
    _, rejected_by_gate = gate(4, "motor", "b", offers)
    assert len(rejected_by_gate) == 2
    assert select_offered(4, "motor", None, offers[:2]) == (None, [])


def test_an_unknown_act_mode_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="act must be one of"):
        Engine([], mutexes=["motor"], act="sometimes")
