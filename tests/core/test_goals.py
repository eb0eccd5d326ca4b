"""Goals: met/active, prerequisites and delegation, co-requisites, discovery."""

from __future__ import annotations

from collections.abc import Iterable

import pytest

from distarch import (
    AbstractBehavior,
    ConfigError,
    DiscoveryRule,
    Engine,
    Goal,
    GoalEventKind,
    RejectReason,
    Snapshot,
)

from .helpers import Flag, Scripted, snap


def test_a_met_goal_runs_nothing() -> None:
    b = Scripted("go")
    e = Engine([Goal("there", b, lambda s: True)], mutexes=["motor"])
    r = e.step(snap(0))
    assert r.running == ()
    assert r.auctions["motor"].bids == ()
    assert b.calls == []
    assert [(ev.goal, ev.event) for ev in r.events] == [
        ("there", GoalEventKind.ADDED),
        ("there", GoalEventKind.MET),
    ]


def test_an_active_goal_runs_and_acts_with_its_award() -> None:
    b = Scripted("go")
    e = Engine([Goal("there", b)], mutexes=["motor"])
    r = e.step(snap(0))
    assert r.winner("motor") == "go"
    assert r.owner("motor") == "go"
    assert r.applied["motor"].payload == "go@0"
    assert b.acted() == [(0, frozenset({"motor"}))]


def test_latched_goal_stays_met_and_its_behavior_terminates() -> None:
    flag = Flag()
    b = Scripted("go")
    e = Engine([Goal("visit", b, flag, latch=True)], mutexes=["motor"])
    e.step(snap(0))
    flag.value = True
    e.step(snap(1))
    flag.value = False  # the robot left the target: still visited
    r = e.step(snap(2))
    assert r.running == ()
    assert ("initialise", 0, frozenset()) in b.calls
    assert ("terminate", 1, frozenset()) in b.calls


def _wander_setup() -> tuple[Engine, Scripted, Scripted, Scripted, Flag]:
    clear = Flag(False)
    wander = Scripted("smart_wander", dist={})
    go_red = Scripted("go_to_red", dist={"distance_m": 2.0})
    go_blue = Scripted("go_to_blue", dist={"distance_m": 4.0})
    goals = [
        Goal("visit_red", go_red, prerequisites=[Goal("clear_red", wander, clear)]),
        Goal("visit_blue", go_blue),
    ]
    return Engine(goals, mutexes=["motor"]), go_red, go_blue, wander, clear


def test_unmet_prerequisite_acts_with_the_parents_ownership() -> None:
    e, go_red, go_blue, wander, _ = _wander_setup()
    r = e.step(snap(0))
    # The prerequisite does not compete: only the two parents bid.
    assert [b.behavior for b in r.auctions["motor"].bids] == ["go_to_red", "go_to_blue"]
    assert r.winner("motor") == "go_to_red"
    assert r.owner("motor") == "smart_wander"
    assert r.applied["motor"].via == "go_to_red"
    assert wander.acted() == [(0, frozenset({"motor"}))]
    assert go_red.acted() == []  # blocked by its prerequisite


def test_prerequisite_gets_nothing_while_the_parent_does_not_own() -> None:
    e, go_red, go_blue, wander, _ = _wander_setup()
    go_red.dist = {"distance_m": 9.0}  # now blue is closer and wins
    r = e.step(snap(0))
    assert r.winner("motor") == "go_to_blue"
    assert r.owner("motor") == "go_to_blue"
    assert "smart_wander" in r.running
    assert wander.acted() == [(0, frozenset())]  # it runs, owning nothing
    assert go_red.acted() == []


def test_met_prerequisite_hands_back_to_the_parent() -> None:
    e, go_red, _, wander, clear = _wander_setup()
    e.step(snap(0))
    clear.value = True
    r = e.step(snap(1))
    assert r.owner("motor") == "go_to_red"
    assert "smart_wander" not in r.running
    assert ("terminate", 1, frozenset()) in wander.calls


def test_prerequisite_needing_another_mutex_requests_it_itself() -> None:
    look = Scripted("look", mutexes=("camera",), dist={"pan_rad": 1.0})
    go = Scripted("go")
    e = Engine([Goal("visit", go, prerequisites=[Goal("seen", look)])], mutexes=["motor", "camera"])
    r = e.step(snap(0))
    assert r.winner("camera") == "look"
    assert r.owner("camera") == "look"
    assert r.winner("motor") == "go"
    assert "motor" not in r.applied  # the parent waits for its prerequisite


def test_nested_prerequisites_delegate_down_the_chain() -> None:
    leaf = Scripted("leaf", dist={})
    mid = Scripted("mid", dist={})
    top = Scripted("top")
    g = Goal("top", top, prerequisites=[Goal("mid", mid, prerequisites=[Goal("leaf", leaf)])])
    r = Engine([g], mutexes=["motor"]).step(snap(0))
    assert r.owner("motor") == "leaf"
    assert r.applied["motor"].via == "top"


def test_corequisite_runs_beside_the_parent_and_competes() -> None:
    track = Scripted("track", mutexes=("camera",), dist={"pan_rad": 0.3})
    go = Scripted("go")
    e = Engine(
        [Goal("visit", go, corequisites=[Goal("tracked", track)])], mutexes=["motor", "camera"]
    )
    r = e.step(snap(0))
    assert r.owner("motor") == "go"
    assert r.owner("camera") == "track"


def test_non_conflicting_goals_act_in_the_same_cycle() -> None:
    go = Scripted("go")
    sweep = Scripted("sweep", mutexes=("camera",), dist={"pan_rad": 1.0})
    e = Engine([Goal("visit", go), Goal("scan", sweep)], mutexes=["motor", "camera"])
    for c in range(3):
        r = e.step(snap(c))
        assert r.owner("motor") == "go"
        assert r.owner("camera") == "sweep"


def test_abstract_behavior_activates_its_subgoals() -> None:
    go = Scripted("go")
    sweep = Scripted("sweep", mutexes=("camera",), dist={"pan_rad": 1.0})
    patrol = Goal(
        "patrol",
        AbstractBehavior("patrol"),
        corequisites=[Goal("visit", go), Goal("scan", sweep)],
    )
    r = Engine([patrol], mutexes=["motor", "camera"]).step(snap(0))
    assert set(r.running) == {"patrol", "go", "sweep"}
    assert r.owner("motor") == "go" and r.owner("camera") == "sweep"


class SeeGreen(DiscoveryRule):
    """Adds a goal per green object in the 'blobs' reading (a list of ids)."""

    def __init__(self) -> None:
        super().__init__("see_green")
        self.made: list[Scripted] = []

    def discover(self, s: Snapshot) -> Iterable[Goal]:
        for oid in s.readings.get("blobs", []):  # type: ignore[attr-defined]
            b = Scripted(f"face_{oid}", dist={"distance_m": 0.1})
            self.made.append(b)
            yield Goal(f"face_{oid}", b, latch=True)


def test_a_discovered_goal_joins_next_cycle_and_is_not_discovered_twice() -> None:
    rule = SeeGreen()
    go = Scripted("go", dist={"distance_m": 5.0})
    e = Engine([Goal("visit", go)], mutexes=["motor"], discovery=[rule])
    r0 = e.step(snap(0, blobs=["g1"]))
    assert ("face_g1", GoalEventKind.ADDED) in [(ev.goal, ev.event) for ev in r0.events]
    assert "face_g1" not in r0.running
    assert r0.winner("motor") == "go"
    r1 = e.step(snap(1, blobs=["g1"]))
    assert "face_g1" in r1.running
    assert r1.winner("motor") == "face_g1"  # closer: 0.1 against 5
    added = [ev for ev in r1.events if ev.event is GoalEventKind.ADDED]
    assert added == []
    # Discovered goals are ranked after the deployment's and carry their join cycle.
    assert r1.auctions["motor"].bid("face_g1").rank[0] == 1


def test_a_met_discovered_goal_is_not_discovered_again() -> None:
    rule = SeeGreen()
    e = Engine([], mutexes=["motor"], discovery=[rule])
    e.step(snap(0, blobs=["g1"]))
    e.goals._goals["face_g1"].condition = lambda s: True  # the robot now faces it
    e.step(snap(1, blobs=["g1"]))
    r = e.step(snap(2, blobs=["g1"]))
    assert r.running == ()
    assert len(rule.made) == 1 or all(not b.calls for b in rule.made[1:])
    assert e.goals.is_met("face_g1")


def test_goal_added_by_a_person_joins_at_the_named_cycle() -> None:
    e = Engine([], mutexes=["motor"])
    e.step(snap(0))
    e.add_goal(Goal("later", Scripted("late")), at_cycle=3)
    assert e.step(snap(1)).running == ()
    assert e.step(snap(2)).running == ()
    assert e.step(snap(3)).running == ("late",)
    e.remove_goal("later")
    assert e.step(snap(4)).running == ()


def test_names_and_mutexes_are_checked_at_set_up() -> None:
    with pytest.raises(ConfigError, match="needs mutex 'gripper', which no host provides"):
        Engine([Goal("grab", Scripted("g", mutexes=("gripper",)))], mutexes=["motor"])
    with pytest.raises(ConfigError, match="two different behaviors are named 'x'"):
        Engine([Goal("a", Scripted("x")), Goal("b", Scripted("x"))], mutexes=["motor"])
    with pytest.raises(ConfigError, match="needs a behavior"):
        Goal("nothing", None)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="not valid"):
        Goal("has space", Scripted("x"))
    with pytest.raises(ConfigError, match="already"):
        g = Goal("a", Scripted("x"))
        Engine([g, g], mutexes=["motor"])


def test_commands_from_a_non_owner_are_rejected_and_counted() -> None:
    class Pushy(Scripted):
        def act(self, snap, owned):  # type: ignore[no-untyped-def]
            self.calls.append(("act", snap.cycle, owned))
            return {"motor": "go anyway"}

    near = Scripted("near", dist={"distance_m": 1.0})
    far = Pushy("far", dist={"distance_m": 3.0})
    e = Engine([Goal("a", near), Goal("b", far)], mutexes=["motor"])
    r = e.step(snap(0))
    assert r.owner("motor") == "near"
    assert [(x.command.behavior, x.reason) for x in r.rejected] == [("far", RejectReason.NOT_OWNER)]
    assert e.statistics().rejected_commands == 1


def test_user_goal_states_follow_every_change() -> None:
    """The states a behavior host reports each cycle (cached between changes) follow
    goals becoming met, idle again, added and removed."""
    flag = Flag()
    goals = [Goal("visit", Scripted("go"), flag), Goal("wait", Scripted("w"))]
    e = Engine(goals, mutexes=["motor"])
    assert e.goals.user_goal_states() == {"visit": "idle", "wait": "idle"}
    e.step(snap(0))
    assert e.goals.user_goal_states() == {"visit": "active", "wait": "active"}
    flag.value = True
    e.step(snap(1))
    assert e.goals.user_goal_states() == {"visit": "met", "wait": "active"}
    flag.value = False
    e.step(snap(2))
    assert e.goals.user_goal_states() == {"visit": "active", "wait": "active"}
    e.add_goal(Goal("later", Scripted("l")))
    assert e.goals.user_goal_states() == {"visit": "active", "wait": "active", "later": "idle"}
    e.remove_goal("wait")
    states = e.goals.user_goal_states()
    assert states == {"visit": "active", "later": "idle"}
    states["visit"] = "changed by a caller"  # a copy: the goal set's own is untouched
    assert e.goals.user_goal_states()["visit"] == "active"
