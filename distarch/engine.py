"""The in-process engine: a whole robot's goals, behaviors and mutexes, cycle by cycle.

This is the reference: the distributed runtime moves the same pieces
(:class:`~distarch.goals.GoalSet`, :class:`~distarch.auction.MutexAuction`,
:func:`~distarch.commands.gate`) between processes and must produce exactly the
awards this engine produces. It does no I/O and keeps no clock: the caller hands
it each cycle's sensor snapshot and applies the commands it returns.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass

from .activation import merge_maxima
from .auction import AuctionResult, MutexAuction, Request
from .behavior import Snapshot, check_name
from .commands import Command, Rejection, gate, select_offered
from .cycle import CycleMachine, Phase
from .errors import ConfigError
from .goals import BehaviorFault, DiscoveryRule, Goal, GoalEvent, GoalSet
from .variables import Vocabulary

__all__ = [
    "ActMode",
    "CycleResult",
    "Engine",
    "EngineStatistics",
    "MaximaMode",
    "exchange_maxima",
]


# Enum members read once: a member's lookup costs several dict lookups' worth.
_REQUESTS, _MAXIMA, _AWARD, _ACT = Phase.REQUESTS, Phase.MAXIMA, Phase.AWARD, Phase.ACT


class MaximaMode(enum.StrEnum):
    """Which requests a mutex's maxima are taken over."""

    GLOBAL = "global"
    """All requests of the cycle at all mutexes (the default; semantics.md)."""
    PER_MUTEX = "per_mutex"
    """Only the mutex's own requests."""


class ActMode(enum.StrEnum):
    """When behaviors act: after the award (the paper's order) or with their requests."""

    AFTER_AWARD = "after_award"
    """Phase 5 as semantics.md orders it: behaviors act once the awards are known,
    with the mutexes they hold (the default)."""
    WITH_REQUESTS = "with_requests"
    """Behaviors act in the requests phase as if they won every auction they enter,
    and offer those commands with their requests; the actuator applies the
    winner's offer at once (:meth:`GoalSet.propose`). The same awards and the
    same applied commands for behaviors whose command for a mutex depends only on
    holding it; across processes it saves the awards and commands messages."""


def exchange_maxima(
    local: Mapping[str, Mapping[str, float]], mode: MaximaMode
) -> dict[str, dict[str, float]]:
    """Phase 3: the maxima each mutex scores with, from every mutex's local maxima."""
    if mode is MaximaMode.PER_MUTEX:
        return {m: dict(sorted(v.items())) for m, v in local.items()}
    shared = merge_maxima(local.values())
    return {m: dict(shared) for m in local}


@dataclass(slots=True)
class CycleResult:
    """Everything one cycle decided, for assertions, records and ``why`` (a value: do
    not change one; not frozen because one is built every cycle, and a frozen
    dataclass costs three times as much to build)."""

    cycle: int
    t: float
    events: tuple[GoalEvent, ...]
    running: tuple[str, ...]
    auctions: Mapping[str, AuctionResult]
    applied: Mapping[str, Command]
    rejected: tuple[Rejection, ...]
    faults: tuple[BehaviorFault, ...]

    def winner(self, mutex: str) -> str | None:
        """The award's winner at ``mutex``."""
        return self.auctions[mutex].winner

    def owner(self, mutex: str) -> str | None:
        """The behavior whose command the actuator applied (the winner or its delegate)."""
        c = self.applied.get(mutex)
        return None if c is None else c.behavior

    @property
    def awards(self) -> dict[str, str | None]:
        """Winner by mutex."""
        return {m: a.winner for m, a in self.auctions.items()}


@dataclass(frozen=True)
class EngineStatistics:
    """Counts since the engine started."""

    cycles: int
    faults: int
    rejected_commands: int


class Engine:
    """Runs goals, behaviors and mutexes in one process, one cycle per :meth:`step`.

    ``mutexes`` names the guarded resources; every behavior's mutexes must be
    among them. ``maxima`` picks the maxima exchange (:class:`MaximaMode`), ``act``
    when behaviors act (:class:`ActMode`).
    """

    def __init__(
        self,
        goals: Iterable[Goal] = (),
        *,
        mutexes: Iterable[str],
        discovery: Iterable[DiscoveryRule] = (),
        maxima: MaximaMode | str = MaximaMode.GLOBAL,
        act: ActMode | str = ActMode.AFTER_AWARD,
        vocabulary: Vocabulary | None = None,
    ) -> None:
        names = [check_name("mutex", m) for m in mutexes]
        if len(set(names)) != len(names):
            raise ConfigError(f"mutex names must be unique, got {names}")
        try:
            self.maxima_mode = MaximaMode(maxima)
        except ValueError:
            raise ConfigError(
                f"maxima must be one of {[m.value for m in MaximaMode]}, got {maxima!r}"
            ) from None
        try:
            self.act_mode = ActMode(act)
        except ValueError:
            raise ConfigError(
                f"act must be one of {[m.value for m in ActMode]}, got {act!r}"
            ) from None
        self._offered = self.act_mode is ActMode.WITH_REQUESTS
        self._global_maxima = self.maxima_mode is MaximaMode.GLOBAL
        self.auctions = {m: MutexAuction(m) for m in names}
        self.goals = GoalSet(goals, discovery, vocabulary=vocabulary, mutexes=names)
        self._machine = CycleMachine()
        self._cycles = 0
        self._rejected = 0

    def add_goal(self, goal: Goal, *, at_cycle: int | None = None) -> None:
        """Add a user goal; it joins at the next cycle boundary, or at ``at_cycle``."""
        join = (
            at_cycle
            if at_cycle is not None
            else (self._machine.cycle or 0) + (0 if self._machine.cycle is None else 1)
        )
        self.goals.add_goal(goal, join_cycle=join)

    def remove_goal(self, name: str) -> None:
        """Take a user goal away from the next cycle on."""
        self.goals.remove_goal(name)

    def statistics(self) -> EngineStatistics:
        """Counts of cycles, behavior faults and rejected commands."""
        return EngineStatistics(self._cycles, self.goals.fault_count, self._rejected)

    def step(self, snap: Snapshot) -> CycleResult:
        """Run one whole cycle on ``snap``: goals, requests, maxima, award, act."""
        m = self._machine
        cycle = snap.cycle
        m.begin(cycle)
        goals = self.goals
        phase = goals.evaluate(snap)

        m.enter(_REQUESTS)
        auctions = self.auctions
        requests = goals.requests(cycle)
        by_mutex: dict[str, list[Request]] = {name: [] for name in auctions}
        any_custom = False
        top: dict[str, float] = {}  # the maxima over every request (maxima_of, inline)
        for r in requests:
            by_mutex[r.mutex].append(r)
            if r.custom_activation:
                any_custom = True
            for k, v in r.distances.items():
                if v > top.get(k, -1.0):  # -1 (cannot estimate) never counts
                    top[k] = v
        offered = self._offered
        if offered:
            commands = goals.propose(cycle)

        m.enter(_MAXIMA)
        maxima: Mapping[str, Mapping[str, float]]
        if self._global_maxima:
            # The exchange's result in one pass: the maxima over every request of the
            # cycle, one map that every mutex scores with (results keep it, unchanged).
            shared = dict(sorted(top.items())) if len(top) > 1 else top
            maxima = dict.fromkeys(auctions, shared)
        else:
            local = {name: MutexAuction.local_maxima(rs) for name, rs in by_mutex.items()}
            maxima = exchange_maxima(local, self.maxima_mode)

        m.enter(_AWARD)
        results: dict[str, AuctionResult] = {}
        for name, auction in auctions.items():
            kept = by_mutex[name]
            custom: dict[str, float] | None = None
            if any_custom:
                custom = {}
                kept = []
                for r in by_mutex[name]:
                    if r.custom_activation:
                        value = goals.custom_activation(
                            cycle, r, auction.counters_for(r, cycle), maxima[name]
                        )
                        if value is None:
                            continue
                        custom[r.behavior] = value
                    kept.append(r)
            results[name] = auction.run(cycle, kept, maxima[name], custom)

        m.enter(_ACT)
        awards = {name: r.winner for name, r in results.items()}
        if not offered:
            commands = goals.act(cycle, awards)
        select = select_offered if offered else gate
        applied: dict[str, Command] = {}
        rejected: list[Rejection] = []
        per_mutex: dict[str, list[Command]] = {}
        for c in commands:
            per_mutex.setdefault(c.mutex, []).append(c)
        for name, cs in sorted(per_mutex.items()):
            if name not in auctions:
                _, rej = gate(cycle, name, None, cs)
                rejected.extend(rej)
                continue
            cmd, rej = select(cycle, name, awards[name], cs)
            if cmd is not None:
                applied[name] = cmd
            if rej:
                rejected.extend(rej)
        self._rejected += len(rejected)
        m.end()
        self._cycles += 1
        return CycleResult(
            cycle,
            snap.t,
            phase.events,
            phase.running,
            results,
            applied,
            tuple(rejected),
            goals.faults(cycle),
        )

    def run(self, snapshots: Iterable[Snapshot]) -> Iterator[CycleResult]:
        """:meth:`step` over ``snapshots``."""
        for s in snapshots:
            yield self.step(s)
