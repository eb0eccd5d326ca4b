"""Goals, discovery rules, and the goal set that one processor runs (paper III-A).

A :class:`Goal` is a condition over the world. While it holds the goal is *met*
and drives nothing; while it does not, it is *active* and its behavior runs.
Prerequisite goals must be met before the parent behavior acts: while the first
unmet one is unmet, its behavior runs and acts with the parent's ownership of the
mutexes they share (delegation). Co-requisite goals must hold while the parent
runs; their behaviors run beside it and compete like any other.

A :class:`GoalSet` holds the user goals of one processor (the whole robot, in the
in-process engine; one host, in the distributed runtime) and runs three of the
cycle's phases for them: goals, requests, act. It is pure: hooks are called,
results are returned, nothing is sent anywhere.

This module holds the goal set, its membership and the goals phase; the phases of
the behaviors it runs (requests, custom activations, act) are its base class's, in
:mod:`distarch.running`, and goals themselves (:class:`Goal`,
:class:`DiscoveryRule`, the events and faults reported) are in :mod:`distarch.goal`.
Both are re-exported here (``distarch.goals.Goal``, ``distarch.goals.Running``).
"""

from __future__ import annotations

import enum
import operator
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from .auction import Rank
from .behavior import Behavior, Snapshot
from .errors import ConfigError
from .goal import BehaviorFault, DiscoveryRule, Goal, GoalEvent, GoalEventKind
from .running import _NONE, BehaviorPhases, Running, _Cycle
from .variables import Vocabulary

__all__ = [
    "BehaviorFault",
    "DiscoveryRule",
    "Goal",
    "GoalEvent",
    "GoalEventKind",
    "GoalPhase",
    "GoalSet",
    "Running",
]


class _State(enum.Enum):
    IDLE = "idle"
    ACTIVE = "active"
    MET = "met"


@dataclass(slots=True)
class GoalPhase:
    """What the goals phase found: events, the running behaviors, faults (a value)."""

    cycle: int
    events: tuple[GoalEvent, ...]
    running: tuple[str, ...]
    faults: tuple[BehaviorFault, ...]


@dataclass
class _UserGoal:
    goal: Goal
    join_cycle: int
    position: int
    run: Running | None = None
    """Its behavior's :class:`Running` when it ran as a leaf user goal (reused)."""


_GOAL_IS_MET = Goal.is_met


def _hooks_of(b: Behavior) -> tuple[bool, bool]:
    """(whether it has counters of its own, whether it computes its own activation),
    looked up once when its goal joins: the requests phase asks every cycle."""
    # Through the bound method, not vars(b): materialising an instance's __dict__
    # makes every later attribute read of it slower (CPython 3.11's inline values).
    own_counters = getattr(b.counters, "__func__", None) is not Behavior.counters
    return own_counters, b.custom_activation


_by_rank = operator.attrgetter("rank")


class GoalSet(BehaviorPhases):
    """The user goals of one processor, with their sub-goals and behaviors.

    ``position`` orders goals for the tie rule (deployment order); when goals are
    spread over hosts, give each its position in the whole deployment.
    """

    def __init__(
        self,
        goals: Iterable[Goal] = (),
        discovery: Iterable[DiscoveryRule] = (),
        *,
        vocabulary: Vocabulary | None = None,
        mutexes: Iterable[str] | None = None,
    ) -> None:
        self.vocabulary = vocabulary if vocabulary is not None else Vocabulary.standard()
        self.mutexes = None if mutexes is None else frozenset(mutexes)
        self._user: dict[str, _UserGoal] = {}
        self._user_order: tuple[str, ...] | None = None  # user_goals, until they change
        self._states: dict[str, str] = {}  # user_goal_states(), until a state changes
        self._states_dirty = True
        self._rules: list[tuple[int, DiscoveryRule]] = []
        self._state: dict[str, _State] = {}
        self._latched: set[str] = set()
        self._goals: dict[str, Goal] = {}
        self._behaviors: dict[str, Behavior] = {}
        self._hooks: dict[str, tuple[bool, bool]] = {}  # behavior -> _hooks_of(it)
        self._was_running: dict[str, Behavior] = {}
        self._last_runs: list[Running] = []  # last cycle's running, insertion order
        self._last_order: list[Running] = []  # ... and in rank order
        self._last_names: tuple[str, ...] = ()
        self._pending_events: list[tuple[str, GoalEventKind]] = []
        self._cycle: _Cycle | None = None
        self._next_position = 0
        self.fault_count = 0
        # A user goal with no sub-goals (most are) takes an inlined copy of visit()
        # that reuses its Running from cycle to cycle: the goals phase's hot path.
        # tests/core/test_goal_paths.py turns this off in a twin goal set and checks,
        # with Hypothesis, that both paths agree on every event, raising hooks included.
        self._inline_leaves = True
        for g in goals:
            self.add_goal(g)
        for r in discovery:
            self.add_rule(r)

    # -- membership ------------------------------------------------------------------
    def _register(self, goal: Goal) -> None:
        """Check a goal tree's names and mutexes before it joins."""
        for g in goal.walk():
            other = self._goals.get(g.name)
            if other is not None and other is not g:
                raise ConfigError(f"two different goals are named {g.name!r}; rename one")
            b = g.behavior
            ob = self._behaviors.get(b.name)
            if ob is not None and ob is not b:
                raise ConfigError(f"two different behaviors are named {b.name!r}; rename one")
            if self.mutexes is not None:
                for m in b.mutexes:
                    if m not in self.mutexes:
                        have = ", ".join(sorted(self.mutexes)) or "none"
                        raise ConfigError(
                            f"behavior {b.name!r} (goal {g.name!r}) needs mutex {m!r}, which no"
                            f" host provides (mutexes: {have})"
                        )
        for g in goal.walk():
            if g.name not in self._goals:
                self._goals[g.name] = g
                g.behavior.setup()
            self._behaviors[g.behavior.name] = g.behavior
            self._hooks[g.behavior.name] = _hooks_of(g.behavior)

    def add_goal(self, goal: Goal, *, position: int | None = None, join_cycle: int = 0) -> None:
        """Add a user goal that takes part from cycle ``join_cycle`` on."""
        if goal.name in self._user:
            raise ConfigError(f"user goal {goal.name!r} is already in the goal set")
        self._register(goal)
        if position is None:
            position = self._next_position
        self._next_position = max(self._next_position, position + 1)
        self._user[goal.name] = _UserGoal(goal, join_cycle, position)
        self._user_order = None
        self._pending_events.append((goal.name, GoalEventKind.ADDED))

    def remove_goal(self, name: str) -> None:
        """Take a user goal away; its behavior stops at the next cycle."""
        if name not in self._user:
            raise ConfigError(f"no user goal named {name!r} (have: {', '.join(self._user)})")
        del self._user[name]
        self._user_order = None
        self._pending_events.append((name, GoalEventKind.REMOVED))

    def add_rule(self, rule: DiscoveryRule, *, position: int | None = None) -> None:
        """Add a discovery rule; goals it finds are ranked at ``position``."""
        if position is None:
            position = self._next_position
        self._next_position = max(self._next_position, position + 1)
        self._rules.append((position, rule))
        self._rules.sort(key=lambda pr: pr[0])

    @property
    def user_goals(self) -> tuple[str, ...]:
        """Names of the user goals, in deployment order."""
        if self._user_order is None:
            self._user_order = tuple(
                n
                for n, _ in sorted(
                    self._user.items(),
                    key=lambda kv: (kv[1].join_cycle, kv[1].position, kv[0]),
                )
            )
        return self._user_order

    def user_goal_states(self) -> dict[str, str]:
        """Each user goal's state at its last evaluation: idle, active or met."""
        # Asked every cycle (a behavior host reports them with its requests); rebuilt
        # only after a state or the user goals changed.
        if self._states_dirty or self._user_order is None:
            self._states = {n: self._state.get(n, _State.IDLE).value for n in self.user_goals}
            self._states_dirty = False
        return dict(self._states)

    def unmet_user_goals(self) -> int:
        """User goals with a condition not met at their last evaluation (or not yet
        evaluated). Standing goals (no condition) never count: they never end."""
        return len(self.unmet_user_goal_names())

    def unmet_user_goal_names(self) -> tuple[str, ...]:
        """The names of :meth:`unmet_user_goals`, in deployment order."""
        return tuple(
            n
            for n in self.user_goals
            if (g := self._user[n].goal).condition is not None or type(g).is_met is not Goal.is_met
            if self._state.get(n) is not _State.MET
        )

    def restore(self, met: Iterable[str]) -> None:
        """Take on goals met before this goal set existed (a restarted host learns them
        from the clock): a latched goal among them stays met, and a goal that is not
        here (one found by discovery before) is not found again."""
        for name in met:
            g = self._goals.get(name)
            if g is None:
                self._latched.add(name)  # knows() it: discovery will not add it again
            elif g.latch:
                self._latched.add(name)
                if self._state.get(name) is not _State.MET:
                    self._state[name] = _State.MET
                    self._states_dirty = True

    def knows(self, goal: str) -> bool:
        """Whether a goal of this name was ever added (discovery adds a goal once)."""
        return goal in self._goals or goal in self._latched

    def is_met(self, goal: str) -> bool:
        """Whether the goal was met at its last evaluation."""
        return self._state.get(goal) is _State.MET

    def behavior(self, name: str) -> Behavior:
        """The behavior called ``name``."""
        return self._behaviors[name]

    # -- phase 1: goals --------------------------------------------------------------
    def evaluate(self, snap: Snapshot) -> GoalPhase:
        """Phase 1: evaluate every relevant goal, decide who runs, run discovery."""
        cyc = _Cycle(snap)
        cycle, t = snap.cycle, snap.t
        events: list[GoalEvent] = []
        if self._pending_events:
            events = [GoalEvent(cycle, t, name, kind) for name, kind in self._pending_events]
            self._pending_events.clear()
        visited: dict[str, bool] = {}
        state = self._state
        latched = self._latched
        running = cyc.running
        met_state, active_state = _State.MET, _State.ACTIVE

        def changed(gname: str, new: _State, kind: GoalEventKind) -> None:
            # Called only on a change (the caller checks): the usual cycle pays nothing.
            state[gname] = new
            self._states_dirty = True
            events.append(GoalEvent(cycle, t, gname, kind))

        def visit(goal: Goal, parent: Running | None, kind: str, rank: Rank) -> bool | None:
            """Evaluate ``goal``; True if met, False if active, None if withdrawn."""
            gname = goal.name
            if gname in visited:
                return visited[gname]
            if gname in latched:
                met: bool | None = True
            else:
                try:
                    met = goal.is_met(snap)
                except Exception as e:  # a user's condition; withdraw its subtree
                    self._fault(cyc, goal.behavior.name, "is_met", e)
                    met = None
            if met is None:
                visited[gname] = False
                return None
            visited[gname] = met
            if met:
                if goal.latch:
                    latched.add(gname)
                if state.get(gname) is not met_state:
                    changed(gname, met_state, GoalEventKind.MET)
                return True
            if state.get(gname) is not active_state:
                changed(gname, active_state, GoalEventKind.ACTIVE)
            b = goal.behavior
            delegated = _NONE
            if kind == "prerequisite" and parent is not None:
                delegated = frozenset(b.mutexes) & (
                    frozenset(parent.behavior.mutexes) | parent.delegated
                )
            run = Running(b, goal, kind, (rank[0], rank[1], b.name), delegated)
            running.setdefault(b.name, run)
            for p in goal.prerequisites:
                sub = visit(p, run, "prerequisite", rank)
                if sub is not True:
                    if sub is False:
                        run.blocked_by = running.get(p.behavior.name)
                    else:  # the prerequisite is withdrawn: so is its parent's action
                        run.withdrawn = True
                    break
            for c in goal.corequisites:
                visit(c, run, "corequisite", rank)
            return False

        user = self._user
        inline = self._inline_leaves
        for name in self.user_goals:
            ug = user[name]
            if ug.join_cycle > cycle:
                continue
            g = ug.goal
            if inline and not (
                g.prerequisites or g.corequisites or name in visited or name in latched
            ):
                # A user goal with no sub-goals (most are): what visit() does, inline.
                if g.condition is None and type(g).is_met is _GOAL_IS_MET:
                    met = False  # a standing goal: never met
                else:
                    try:
                        met = g.is_met(snap)
                    except Exception as e:
                        self._fault(cyc, g.behavior.name, "is_met", e)
                        visited[name] = False
                        continue
                visited[name] = met
                if met:
                    if g.latch:
                        latched.add(name)
                    if state.get(name) is not met_state:
                        changed(name, met_state, GoalEventKind.MET)
                    continue
                if state.get(name) is not active_state:
                    changed(name, active_state, GoalEventKind.ACTIVE)
                b = g.behavior
                if b.name not in running:
                    # Last cycle's Running of this goal, reset, when it is still its own.
                    run = ug.run
                    if run is None or run.behavior is not b:
                        run = ug.run = Running(
                            b, g, "user", (ug.join_cycle, ug.position, b.name), _NONE
                        )
                    elif run.withdrawn:  # (a leaf is never blocked: no prerequisites)
                        run.withdrawn = False
                    running[b.name] = run
                continue
            visit(g, None, "user", (ug.join_cycle, ug.position, ""))

        # Goals that nobody evaluated this cycle are idle.
        if not state.keys() <= visited.keys():
            for gname in [g for g, st in state.items() if st is active_state and g not in visited]:
                state[gname] = _State.IDLE
                self._states_dirty = True

        # Discovery: found goals are announced now and join next cycle.
        for position, rule in self._rules:
            try:
                found = list(rule.discover(snap))
            except Exception as e:
                self._fault(cyc, rule.name, "discover", e)
                continue
            for g in found:
                if self.knows(g.name):
                    continue
                try:
                    self.add_goal(g, position=position, join_cycle=cycle + 1)
                except ConfigError as e:
                    self._fault(cyc, rule.name, "discover", e)
                    continue
                self._pending_events.pop()
                events.append(GoalEvent(cycle, t, g.name, GoalEventKind.ADDED))

        # Lifecycle: stop what stopped running, start what started (nothing to do
        # in the usual cycle, where the same behaviors run as in the last).
        if running.keys() != self._was_running.keys():
            for bname, b in self._was_running.items():
                if bname not in running:
                    self._call(cyc, b, "terminate", b.terminate, snap)
            for bname, run in running.items():
                if bname not in self._was_running and not self._call(
                    cyc, run.behavior, "initialise", run.behavior.initialise, snap
                ):
                    run.withdrawn = True
            self._was_running = {n: r.behavior for n, r in running.items()}
        # Rank order: the same Running objects as last cycle (reused, ranks unchanged)
        # are in the same order; otherwise sort.
        runs = list(running.values())
        if runs != self._last_runs:  # identity first: cheap when nothing changed
            self._last_runs = runs
            self._last_order = sorted(runs, key=_by_rank)
            self._last_names = tuple([r.behavior.name for r in self._last_order])
        cyc.order = self._last_order
        self._cycle = cyc
        return GoalPhase(
            cycle,
            tuple(events),
            self._last_names,
            tuple(cyc.faults),
        )

    def _call(
        self, cyc: _Cycle, b: Behavior, hook: str, fn: Callable[[Snapshot], None], snap: Snapshot
    ) -> bool:
        try:
            fn(snap)
        except Exception as e:
            self._fault(cyc, b.name, hook, e)
            return False
        return True
