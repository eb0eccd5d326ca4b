"""A behavior host's decisions (stale awards, custom activation levels), driven with
scripted messages and a goal set: no event loop, no transport."""

from __future__ import annotations

from collections.abc import Mapping

from distarch import Behavior, Snapshot
from distarch.auction import Request
from distarch.goals import Goal, GoalSet
from distarch.runtime import messages as M
from distarch.runtime.protocol.behavior import acts_on, custom_hosts, scores


class Own(Behavior):
    """A behavior with its own activation: the distance over its maximum, squared."""

    mutexes = ("camera",)

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        return {"pan_rad": 0.5}

    def activation(self, distances, counters, maxima):  # type: ignore[no-untyped-def]
        return (distances["pan_rad"] / maxima["pan_rad"]) ** 2

    @property
    def custom_activation(self) -> bool:
        return True


def test_a_host_that_fell_behind_does_not_act_on_old_awards() -> None:
    assert acts_on(newest_tick=5, cycle=5)
    assert not acts_on(newest_tick=6, cycle=5)


def test_levels_are_answered_with_the_mutexes_maxima_and_none_for_a_stranger() -> None:
    gs = GoalSet([Goal("look", Own("own"))])
    gs.evaluate(Snapshot(0, 0.0, {}))
    reqs = gs.requests(0)
    assert custom_hosts(reqs, {"camera": "camhost", "motor": "robot"}) == ["camhost"]
    plain = Request("go", "motor", {}, rank=(0, 0, "go"))
    assert custom_hosts([plain], {"motor": "robot"}) == []
    wanted = [
        M.ScoreRequest(mutex="camera", behavior="own", counters={}, maxima={"pan_rad": 2.0}),
        M.ScoreRequest(mutex="camera", behavior="ghost", counters={}, maxima={"pan_rad": 2.0}),
    ]
    got = scores(gs, 0, wanted)
    assert [(s.behavior, s.activation) for s in got] == [("own", 0.0625), ("ghost", None)]
