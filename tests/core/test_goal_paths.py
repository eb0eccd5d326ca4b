"""The goals phase has two paths for a user goal: ``visit()`` (any goal tree) and an
inlined copy for a user goal with no sub-goals (the hot path, which reuses its
``Running`` from cycle to cycle). Hypothesis drives twin goal sets, one with the
inlined path turned off, through the same cycles and checks that they agree on
everything the goal set says: events, who runs, faults, requests, commands, states,
unmet goals. Conditions, discovery rules and behavior hooks raise now and then.
"""

from __future__ import annotations

import inspect
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from distarch import Behavior, Snapshot
from distarch.goals import DiscoveryRule, Goal, GoalSet

MUTEXES = ("motor", "camera")
HOOKS = ("initialise", "distances", "act", "terminate")


class Boom(RuntimeError):
    pass


@dataclass(frozen=True)
class GoalSpec:
    """One user goal: its condition and its behavior's hooks, as drawn."""

    threshold: int | None  # met while the reading x >= threshold; None: standing
    raise_at: frozenset[int]  # readings at which the condition raises
    latch: bool
    mutex: int
    hook_raises: tuple[tuple[str, int], ...]  # (hook, reading) at which it raises
    prerequisite: int | None  # a prerequisite's threshold (a non-leaf goal), or None


class Drawn(Behavior):
    """A behavior whose distance is its distance to the reading, and whose hooks
    raise at the drawn readings."""

    def __init__(self, name: str, mutex: str, raises: Iterable[tuple[str, int]]) -> None:
        super().__init__(name)
        self.mutexes = (mutex,)
        self.raises = frozenset(raises)

    def _x(self, snap: Snapshot) -> int:
        return int(snap.readings["x"])  # type: ignore[call-overload]

    def _maybe(self, hook: str, snap: Snapshot) -> None:
        if (hook, self._x(snap)) in self.raises:
            raise Boom(f"{self.name} {hook} at x={self._x(snap)}")

    def initialise(self, snap: Snapshot) -> None:
        self._maybe("initialise", snap)

    def terminate(self, snap: Snapshot) -> None:
        self._maybe("terminate", snap)

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        self._maybe("distances", snap)
        return {"distance_m": float(abs(10 - self._x(snap)))}

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        self._maybe("act", snap)
        return {m: (self.name, snap.cycle) for m in owned}


def condition(threshold: int | None, raise_at: frozenset[int]) -> Any:
    if threshold is None and not raise_at:
        return None

    def met(snap: Snapshot) -> bool:
        x = int(snap.readings["x"])  # type: ignore[call-overload]
        if x in raise_at:
            raise Boom(f"condition at x={x}")
        return threshold is not None and x >= threshold

    return met


class Finder(DiscoveryRule):
    """Finds goal ``found_<x>`` at readings in ``finds``; raises at ``raise_at``."""

    def __init__(self, finds: frozenset[int], raise_at: frozenset[int]) -> None:
        super().__init__("finder")
        self.finds, self.raise_at = finds, raise_at

    def discover(self, snap: Snapshot) -> Iterable[Goal]:
        x = int(snap.readings["x"])  # type: ignore[call-overload]
        if x in self.raise_at:
            raise Boom(f"discovery at x={x}")
        if x in self.finds:
            # A leaf user goal from then on: the inlined path's too.
            b = Drawn(f"seek_{x}", "motor", [("distances", x + 1)])
            yield Goal(f"found_{x}", b, condition(x + 2, frozenset()), latch=True)


def build(specs: list[GoalSpec], finds: frozenset[int], dis_raise: frozenset[int]) -> GoalSet:
    goals = []
    for i, s in enumerate(specs):
        b = Drawn(f"b{i}", MUTEXES[s.mutex], s.hook_raises)
        pre = ()
        if s.prerequisite is not None:
            pb = Drawn(f"p{i}", MUTEXES[s.mutex], ())
            pre = (Goal(f"pre{i}", pb, condition(s.prerequisite, frozenset())),)
        goals.append(
            Goal(f"g{i}", b, condition(s.threshold, s.raise_at), prerequisites=pre, latch=s.latch)
        )
    return GoalSet(goals, [Finder(finds, dis_raise)], mutexes=MUTEXES)


readings = st.integers(0, 9)
goal_specs = st.builds(
    GoalSpec,
    threshold=st.one_of(st.none(), readings),
    raise_at=st.frozensets(readings, max_size=2),
    latch=st.booleans(),
    mutex=st.integers(0, 1),
    hook_raises=st.lists(st.tuples(st.sampled_from(HOOKS), readings), max_size=3).map(tuple),
    prerequisite=st.one_of(st.none(), st.none(), readings),
)


def observe(gs: GoalSet, n: int, x: int) -> tuple[Any, ...]:
    """Everything the goal set says about cycle ``n`` at reading ``x``."""
    phase = gs.evaluate(Snapshot(n, n * 0.1, {"x": x}))
    reqs = gs.requests(n)
    awards: dict[str, str | None] = {}
    for r in reqs:  # the first requester of each mutex wins
        awards.setdefault(r.mutex, r.behavior)
    cmds = gs.act(n, awards)
    return (
        phase.events,
        phase.running,
        [(r.behavior, r.mutex, dict(r.distances), r.rank) for r in reqs],
        [(c.mutex, c.behavior, c.via, c.payload) for c in cmds],
        gs.faults(n),
        gs.user_goal_states(),
        gs.unmet_user_goal_names(),
        gs.fault_count,
    )


@settings(max_examples=300, deadline=None)
@given(
    specs=st.lists(goal_specs, min_size=1, max_size=5),
    xs=st.lists(readings, min_size=1, max_size=25),
    finds=st.frozensets(readings, max_size=3),
    dis_raise=st.frozensets(readings, max_size=2),
    removals=st.lists(st.tuples(st.integers(0, 24), st.integers(0, 4)), max_size=2),
)
def test_the_inlined_leaf_path_agrees_with_visit(
    specs: list[GoalSpec],
    xs: list[int],
    finds: frozenset[int],
    dis_raise: frozenset[int],
    removals: list[tuple[int, int]],
) -> None:
    fast = build(specs, finds, dis_raise)
    slow = build(specs, finds, dis_raise)
    slow._inline_leaves = False
    for n, x in enumerate(xs):
        for at, i in removals:  # a person takes a goal away between cycles
            if at == n and f"g{i}" in fast.user_goals:
                fast.remove_goal(f"g{i}")
                slow.remove_goal(f"g{i}")
        assert observe(fast, n, x) == observe(slow, n, x), (n, x)


def test_both_paths_are_taken() -> None:
    # The property above means something only if the twin really takes visit() for
    # leaves: a goal that notes who asks it shows which path ran.
    callers: list[str] = []

    class Probe(Goal):
        def is_met(self, snap: Snapshot) -> bool:
            callers.append(inspect.stack()[1].function)
            return False

    for inline in (True, False):
        gs = GoalSet([Probe("g", Drawn("b", "motor", ()))], mutexes=MUTEXES)
        gs._inline_leaves = inline
        gs.evaluate(Snapshot(0, 0.0, {"x": 0}))
    assert callers == ["evaluate", "visit"]
