"""The behaviors a goal set runs, and the phases they take part in after the goals phase.

The goals phase (:meth:`GoalSet.evaluate <distarch.goals.GoalSet.evaluate>`) decides
who runs and why: a :class:`Running` per behavior, in rank order. What the running
behaviors then do is here, in :class:`BehaviorPhases`, the base class of
:class:`~distarch.goals.GoalSet`: request their mutexes (phase 2), compute their own
activation levels when they have one (phase 4), and act with the mutexes they hold,
the delegation to a prerequisite included (phase 5, or with the requests in
``act: with_requests``). Kept apart from ``goals.py`` so that module reads as the goal
set and its goals phase; a behavior that raises is withdrawn for the cycle here as
there (:meth:`BehaviorPhases._fault`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from .activation import Counter, validate_activation, validate_counters, validate_distances
from .auction import Rank, Request
from .behavior import Behavior, Snapshot
from .commands import Command
from .errors import DistarchError, InvalidRequestError
from .goal import BehaviorFault, Goal
from .variables import Vocabulary

__all__ = ["BehaviorPhases", "Running"]

#: The goal set's log (a withdrawn behavior is a warning).
log = logging.getLogger("distarch.goals")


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


class BehaviorPhases:
    """Phases 2, 4 and 5 of a :class:`~distarch.goals.GoalSet`, on the cycle its goals
    phase opened (the state below is the goal set's)."""

    vocabulary: Vocabulary
    fault_count: int
    _hooks: dict[str, tuple[bool, bool]]
    _cycle: _Cycle | None

    def _fault(self, cyc: _Cycle, behavior: str, hook: str, error: BaseException) -> None:
        text = str(error) if isinstance(error, DistarchError) else repr(error)
        cyc.faults.append(BehaviorFault(cyc.snap.cycle, behavior, hook, text))
        self.fault_count += 1
        log.warning(
            "cycle %d: behavior %r withdrawn (%s): %s", cyc.snap.cycle, behavior, hook, text
        )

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
