"""A behavior host's phases: goals, requests (and custom levels if asked), act.

Phases 1-2: the snapshot of the cycle's readings, the goals' evaluation and the
requests, sent to every mutex host in one message (with the commands too, under
``act: with_requests``); phase 4 (part): custom activation levels computed here when
a mutex host asks; phase 5: acting on the cycle's awards. People's goal changes and a
rejoining host's restored goal state are taken at the cycle's tick.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import Any

from distarch.behavior import Snapshot
from distarch.engine import ActMode
from distarch.errors import ConfigError, DistarchError
from distarch.goals import Goal, GoalSet

from .. import messages as M
from ..endpoint import Endpoint
from ..protocol.behavior import acts_on, custom_hosts, scores
from ..waiting import Cycle, collect

__all__ = ["BehaviorRole", "GoalBuilder"]

log = logging.getLogger("distarch.host")

#: Builds a goal from a deployment file's goal entry (a ``GoalSpec`` as a dict).
GoalBuilder = Callable[[Mapping[str, Any]], Goal]


class BehaviorRole:
    """The goals of one behavior host, cycle after cycle."""

    def __init__(self, ep: Endpoint, goals: GoalSet, goal_builder: GoalBuilder | None) -> None:
        self.ep = ep
        self.goals = goals
        self.goal_builder = goal_builder
        self.offered = ep.layout.cycle.act is ActMode.WITH_REQUESTS

    def join(self, tick: M.Tick) -> None:
        """At the tick: the goal state the clock restores (a host joining again), then
        this cycle's changes for this host."""
        if self.ep.name in tick.joined:
            self._restore(tick)
        for ch in tick.changes:
            if ch.host == self.ep.name:
                self._apply_change(ch, tick.cycle)

    def _restore(self, tick: M.Tick) -> None:
        """Joining again: take on the goal state the clock knows (a new process knows
        only its file: which of its goals were met and which changes it took)."""
        gs = self.goals
        state = tick.restore.get(self.ep.name)
        if state is None:
            return
        for ch in state.changes:
            has = ch.goal in gs.user_goals
            if (ch.op == "add") != has:  # an add not taken here yet, a remove not yet done
                self._apply_change(ch, tick.cycle)
        gs.restore(state.met)

    def _apply_change(self, ch: M.GoalChange, cycle: int) -> None:
        try:
            if ch.op == "add":
                if self.goal_builder is None or ch.spec is None:
                    raise ConfigError("this host cannot build goals from specs")
                goal = self.goal_builder(ch.spec)
                self.goals.add_goal(goal, position=ch.position, join_cycle=cycle)
            else:
                self.goals.remove_goal(ch.goal)
        except (DistarchError, TypeError, ValueError) as e:
            log.warning("host %s: goal change %s %s failed: %s", self.ep.name, ch.op, ch.goal, e)

    async def requests(self, cyc: Cycle) -> None:
        """Phases 1-2: snapshot, goals, requests (and custom activations if asked)."""
        ep = self.ep
        gs = self.goals
        cyc.readings.update(M.readings_from_wire(cyc.tick.readings, ep.bad_reading))
        others = ep.senders_of["sense"]
        if others:
            for _, s in await collect(ep, cyc, "sense", others, 0, M.Sense):
                cyc.readings.update(M.readings_from_wire(s.readings, ep.bad_reading))
        phase = gs.evaluate(Snapshot(cyc.n, cyc.t, cyc.readings))
        reqs = gs.requests(cyc.n)
        offers = gs.propose(cyc.n) if self.offered else ()
        ep.send(
            M.requests_wire(
                host=ep.name,
                epoch=ep.epoch,
                cycle=cyc.n,
                requests=reqs,
                events=phase.events,
                faults=gs.faults(cyc.n),
                unmet=gs.unmet_user_goal_names(),
                goals=gs.user_goal_states(),
                commands=offers,
                refused=ep.take_refused(),
            )
        )
        custom = custom_hosts(reqs, ep.layout.mutexes)
        if custom:
            # Phase 4 (part): custom activation levels, computed here with the maxima.
            for h, sm in await collect(ep, cyc, "scoring", custom, 1, M.Scoring):
                answer = scores(gs, cyc.n, sm.wanted)
                ep.send(M.Scores(**ep.head(), cycle=cyc.n, to=h, scores=answer))

    def act(self, cyc: Cycle) -> None:
        """Phase 5 (behaviors): act with this cycle's awards, send the commands.

        A host that fell behind (a newer tick is here: it was frozen, or cut off)
        does not act on the old cycle's awards at all.
        """
        ep = self.ep
        if not acts_on(ep.box.newest_tick, cyc.n):
            ep.missed["stale_awards"] += 1
            return
        cmds = self.goals.act(cyc.n, cyc.winners)
        ep.send(
            M.commands_wire(
                host=ep.name,
                epoch=ep.epoch,
                cycle=cyc.n,
                commands=cmds,
                faults=self.goals.faults(cyc.n),
            )
        )
