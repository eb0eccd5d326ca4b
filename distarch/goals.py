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
"""

from __future__ import annotations

import enum
import logging
import operator
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from .activation import Counter, validate_activation, validate_counters, validate_distances
from .auction import Rank, Request
from .behavior import Behavior, Snapshot, check_name
from .commands import Command
from .errors import ConfigError, DistarchError, InvalidRequestError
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

log = logging.getLogger("distarch.goals")


class GoalEventKind(enum.StrEnum):
    """What happened to a goal."""

    ADDED = "added"
    """The goal joined (from the deployment, a discovery rule or a person); it takes
    part from the cycle after a discovery or from its named join cycle."""
    ACTIVE = "active"
    """The goal became unmet and relevant: its behavior runs."""
    MET = "met"
    """The goal's condition holds."""
    REMOVED = "removed"
    """The goal was taken away by a person."""


@dataclass(frozen=True)
class GoalEvent:
    """A change of a goal's state, for records and timelines."""

    cycle: int
    t: float
    goal: str
    event: GoalEventKind


@dataclass(frozen=True)
class BehaviorFault:
    """A behavior (or goal) whose hook raised or returned a bad value; it was
    withdrawn for the cycle."""

    cycle: int
    behavior: str
    hook: str
    error: str


class Goal:
    """A condition over the world, linked to the behavior that can make it hold.

    ``condition(snap)`` says whether the goal is met (``None``: never met, a
    standing goal). Subclasses may override :meth:`is_met` instead. ``latch=True``
    keeps the goal met once it has been met (a target visited stays visited).
    """

    def __init__(
        self,
        name: str,
        behavior: Behavior,
        condition: Callable[[Snapshot], bool] | None = None,
        *,
        prerequisites: Sequence[Goal] = (),
        corequisites: Sequence[Goal] = (),
        latch: bool = False,
    ) -> None:
        self.name = check_name("goal", name)
        if not isinstance(behavior, Behavior):
            raise ConfigError(
                f"goal {name!r} needs a behavior (a distarch.Behavior), got {behavior!r}"
            )
        self.behavior = behavior
        self.condition = condition
        self.prerequisites = tuple(prerequisites)
        self.corequisites = tuple(corequisites)
        self.latch = latch

    def is_met(self, snap: Snapshot) -> bool:
        """Whether the goal's condition holds on this cycle's snapshot."""
        return False if self.condition is None else bool(self.condition(snap))

    def walk(self) -> Iterable[Goal]:
        """This goal and every goal under it, depth first (each once)."""
        seen: set[int] = set()
        stack: list[Goal] = [self]
        while stack:
            g = stack.pop()
            if id(g) in seen:
                continue
            seen.add(id(g))
            yield g
            stack.extend(reversed(g.prerequisites + g.corequisites))

    def __repr__(self) -> str:
        return f"<Goal {self.name!r} -> {self.behavior.name!r}>"


class DiscoveryRule:
    """Watches the sensors and adds user goals found in the environment.

    Override :meth:`discover`; return the goals found in this snapshot. A goal is
    added once: a goal whose name is already known (active or met) is ignored, so
    name discovered goals after the object they are for.
    """

    sensors: tuple[str, ...] = ()

    def __init__(self, name: str) -> None:
        self.name = check_name("discovery rule", name)

    def discover(self, snap: Snapshot) -> Iterable[Goal]:
        """Goals found in ``snap``."""
        raise NotImplementedError(f"{type(self).__name__} must implement discover()")


class _State(enum.Enum):
    IDLE = "idle"
    ACTIVE = "active"
    MET = "met"


@dataclass(slots=True, eq=False)
class Running:
    """A behavior that runs this cycle, and why.

    Compared by identity: the goal set tells cycles apart by which objects it holds
    (a leaf user goal's is reused from cycle to cycle, its flags reset).
    """

    behavior: Behavior
    goal: Goal
    kind: str
    """``user``, ``prerequisite`` or ``corequisite``."""
    rank: Rank
    delegated: frozenset[str] = frozenset()
    """Mutexes it never requests: it uses them only by its parent's delegation."""
    blocked_by: Running | None = None
    """Its first unmet prerequisite, which acts in its stead."""
    withdrawn: bool = False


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


@dataclass(slots=True)
class _Cycle:
    snap: Snapshot
    running: dict[str, Running] = field(default_factory=dict)
    faults: list[BehaviorFault] = field(default_factory=list)
    requests: list[Request] = field(default_factory=list)
    order: list[Running] = field(default_factory=list)
    """``running`` in rank order (sorted once, in the goals phase)."""


_NONE: frozenset[str] = frozenset()
#: The counters of a request without any (most): one shared, read-only empty map.
_NO_COUNTERS: Mapping[str, Counter] = MappingProxyType({})
_NO_COMMANDS: tuple[tuple[str, Any], ...] = ()
_GOAL_IS_MET = Goal.is_met


def _hooks_of(b: Behavior) -> tuple[bool, bool]:
    """(whether it has counters of its own, whether it computes its own activation),
    looked up once when its goal joins: the requests phase asks every cycle."""
    # Through the bound method, not vars(b): materialising an instance's __dict__
    # makes every later attribute read of it slower (CPython 3.11's inline values).
    own_counters = getattr(b.counters, "__func__", None) is not Behavior.counters
    return own_counters, b.custom_activation


_by_rank = operator.attrgetter("rank")


class GoalSet:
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
    def _fault(self, cyc: _Cycle, behavior: str, hook: str, error: BaseException) -> None:
        text = str(error) if isinstance(error, DistarchError) else repr(error)
        cyc.faults.append(BehaviorFault(cyc.snap.cycle, behavior, hook, text))
        self.fault_count += 1
        log.warning(
            "cycle %d: behavior %r withdrawn (%s): %s", cyc.snap.cycle, behavior, hook, text
        )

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

    def _current(self, cycle: int) -> _Cycle:
        if self._cycle is None or self._cycle.snap.cycle != cycle:
            raise DistarchError(f"goals phase of cycle {cycle} has not run on this goal set")
        return self._cycle

    def running(self, cycle: int) -> Mapping[str, Running]:
        """The behaviors running in ``cycle`` (after its goals phase)."""
        return dict(self._current(cycle).running)

    # -- phase 2: requests -----------------------------------------------------------
    def requests(self, cycle: int) -> list[Request]:
        """Phase 2: every running behavior's requests, in rank order.

        A behavior whose hooks raise or report bad values is withdrawn for the
        cycle (no requests, no action) and the fault recorded.
        """
        cyc = self._current(cycle)
        out: list[Request] = []
        snap = cyc.snap
        vocabulary = self.vocabulary
        hooks = self._hooks
        for run in cyc.order:
            if run.withdrawn:
                continue
            b = run.behavior
            delegated = run.delegated
            wanted = [m for m in b.mutexes if m not in delegated] if delegated else b.mutexes
            if not wanted:
                continue
            own_counters, custom = hooks[b.name]
            try:
                distances = validate_distances(b.name, b.distances(snap), vocabulary)
                counters = b.counters(snap) if own_counters else _NO_COUNTERS
                counters = validate_counters(b.name, counters) if counters else _NO_COUNTERS
            except Exception as e:
                run.withdrawn = True
                self._fault(cyc, b.name, "distances/counters", e)
                continue
            # Sorted by name once (records and wire bytes do not depend on the order a
            # behavior built its maps in). The maps are fresh (validated copies) and
            # requests are values: a behavior's requests for several mutexes share them.
            if len(distances) > 1:
                distances = dict(sorted(distances.items()))
            if len(counters) > 1:
                counters = dict(sorted(counters.items()))
            rank, denial = run.rank, b.denial
            for m in wanted:
                out.append(Request(b.name, m, distances, counters, rank, denial, custom))
        cyc.requests = out
        return out

    def requests_made(self, cycle: int) -> list[Request]:
        """The requests :meth:`requests` returned for ``cycle``."""
        return list(self._current(cycle).requests)

    # -- phase 4 (part): custom activations ------------------------------------------
    def custom_activation(
        self,
        cycle: int,
        request: Request,
        counters: Mapping[str, Counter],
        maxima: Mapping[str, float],
    ) -> float | None:
        """A custom activation for ``request`` with the shared maxima, or ``None`` if the
        behavior raised or returned a bad value (then it is withdrawn)."""
        cyc = self._current(cycle)
        run = cyc.running[request.behavior]
        try:
            value = run.behavior.activation(request.distances, counters, maxima)
            return validate_activation(request.behavior, value)
        except Exception as e:
            run.withdrawn = True
            self._fault(cyc, request.behavior, "activation", e)
            return None

    # -- phase 5: act ----------------------------------------------------------------
    def owners(self, cycle: int, awards: Mapping[str, str | None]) -> dict[str, tuple[str, str]]:
        """Effective owner of each awarded mutex won here: ``mutex -> (behavior, winner)``.

        The winner holds the mutex unless its first unmet prerequisite shares it;
        then that prerequisite's behavior acts with it (recursively).
        """
        cyc = self._current(cycle)
        out: dict[str, tuple[str, str]] = {}
        for m, w in awards.items():
            if w is None or w not in cyc.running:
                continue
            o = cyc.running[w]
            while o.blocked_by is not None and m in o.blocked_by.delegated:
                o = o.blocked_by
            out[m] = (o.behavior.name, w)
        return out

    def act(self, cycle: int, awards: Mapping[str, str | None]) -> list[Command]:
        """Phase 5: every running behavior acts with the ownership it holds.

        A behavior blocked by an unmet prerequisite does not act (the prerequisite
        acts in its stead). Commands are stamped with the cycle and, for the
        effective owner, with the award's winner.
        """
        cyc = self._current(cycle)
        owners = self.owners(cycle, awards)
        holding: dict[str, set[str]] = {}
        for m, (o, _) in owners.items():
            holding.setdefault(o, set()).add(m)
        out: list[Command] = []
        for run in cyc.order:
            if run.withdrawn or run.blocked_by is not None:
                continue
            b = run.behavior
            held = holding.get(b.name)
            owned = _NONE if held is None else frozenset(held)
            for m, payload in self._act_one(cyc, b, owned):
                via = owners[m][1] if m in owned else None
                out.append(Command(cycle, m, b.name, via, payload))
        return out

    def _act_one(
        self, cyc: _Cycle, b: Behavior, owned: frozenset[str]
    ) -> Sequence[tuple[str, Any]]:
        """``b.act`` checked: its (mutex, command) pairs by mutex, or none if it failed
        (the fault is recorded)."""
        try:
            cmds = b.act(cyc.snap, owned)
            if type(cmds) is not dict and not isinstance(cmds, Mapping):
                raise InvalidRequestError(
                    b.name, f"act() must return a mapping of mutex -> command, got {cmds!r}"
                )
            if not cmds:
                return _NO_COMMANDS
            if len(cmds) == 1:
                return list(cmds.items())
            return sorted(cmds.items())
        except Exception as e:
            self._fault(cyc, b.name, "act", e)
            return []

    def propose(self, cycle: int) -> list[Command]:
        """Act with the requests (``act: with_requests``): every command offered before
        the award.

        Every running behavior acts once, right after :meth:`requests`, with
        ``owned`` = the mutexes it would hold if every auction it takes part in went
        its way: the mutexes it requests, and those its blocked parents request and
        delegate to it. Each command is stamped with the requester whose award it
        would use (``via``); the actuator's host applies the one whose ``via`` is the
        award's winner (:func:`~distarch.commands.select_offered`) and drops the
        other offers. So a cycle needs no awards round trip to the behaviors.

        This equals :meth:`act` for behaviors whose command for a mutex depends only
        on the snapshot and on holding that mutex (not on winning the others), and
        whose own state does not depend on winning; the paper's behaviors are such.
        """
        cyc = self._current(cycle)
        # acting behavior -> mutex -> the requesters whose award it would act with
        held: dict[str, dict[str, list[str]]] = {}
        running = cyc.running
        for r in cyc.requests:
            o = running[r.behavior]
            while o.blocked_by is not None and r.mutex in o.blocked_by.delegated:
                o = o.blocked_by
            held.setdefault(o.behavior.name, {}).setdefault(r.mutex, []).append(r.behavior)
        out: list[Command] = []
        nobody: dict[str, list[str]] = {}
        for run in cyc.order:
            if run.withdrawn or run.blocked_by is not None:
                continue
            b = run.behavior
            mine = held.get(b.name, nobody)
            for m, payload in self._act_one(cyc, b, frozenset(mine) if mine else _NONE):
                for w in mine.get(m) or (None,):
                    out.append(Command(cycle, m, b.name, w, payload))
        return out

    def faults(self, cycle: int) -> tuple[BehaviorFault, ...]:
        """Every fault recorded in ``cycle`` so far."""
        return tuple(self._current(cycle).faults)
