"""One host of a deployment: its share of every cycle, over a :class:`Transport`.

A host runs the roles its deployment entry gives it, each a small driver in
:mod:`.roles` around its pure protocol object:

* behavior host (:mod:`.roles.behavior`): a :class:`~distarch.goals.GoalSet`;
* mutex host (:mod:`.roles.mutex`): :class:`~distarch.auction.MutexAuction` s;
* device host (:mod:`.roles.device`): a :class:`DeviceSet` it gates and drives;
* clock (:mod:`.roles.clock`): opens each cycle, schedules people's goal changes,
  reports each cycle (the record) and stops the run.

Its messages in and out are one :class:`~.endpoint.Endpoint` (the checks of the
sender, filing, refusals, asking again); its waits are :mod:`.waiting`. The messages
of a cycle, who sends them to whom and in which act mode are the table of
:mod:`.protocol.kinds` (rendered in ``docs/protocol.md``). This module is the run:
start-up, then :meth:`Host._cycle`, the phases of one cycle in their order, until
the clock's stop.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

from distarch.engine import ActMode
from distarch.goals import GoalEvent

from . import keys
from . import messages as M
from .endpoint import Endpoint
from .layout import Layout
from .reports import CycleReport, HostParts, HostStatistics, Refusal
from .roles.behavior import BehaviorRole, GoalBuilder
from .roles.clock import ClockRole
from .roles.device import DeviceRole
from .roles.mutex import MutexRole
from .signing import Signer, Verifier
from .transport import Transport
from .waiting import Cycle, HostFailure, collect, gather, next_tick, startup

if TYPE_CHECKING:
    from distarch.auction import MutexAuction

    from .deployment import Plan

__all__ = [
    "CycleReport",
    "GoalBuilder",
    "Host",
    "HostFailure",
    "HostParts",
    "HostStatistics",
    "Refusal",
]

log = logging.getLogger("distarch.host")


class Host:
    """Runs one host's share of every cycle until the clock stops the run.

    ``goal_builder`` turns a goal entry of a control message into a goal (the
    clock uses it to check a person's change before scheduling it; behavior hosts
    to build it). ``manual=True`` makes the clock wait for :meth:`permit` before
    each cycle, so a test can step a deployment cycle by cycle. The clock keeps the
    reports of the last ``keep_reports`` cycles (``None``: all) in :attr:`reports`: a
    robot runs for hours; the run record (``on_cycle``) keeps every cycle.
    """

    def __init__(
        self,
        layout: Layout,
        parts: HostParts,
        transport: Transport,
        *,
        on_cycle: Callable[[CycleReport], None] | None = None,
        goal_builder: GoalBuilder | None = None,
        manual: bool = False,
        keep_reports: int | None = 10_000,
        signer: Signer | None = None,
        verifier: Verifier | None = None,
        operators: Iterable[str] | None = None,
        goal_names: Mapping[str, str] | None = None,
    ) -> None:
        if parts.name not in layout.hosts:
            raise HostFailure(f"host {parts.name!r} is not in deployment {layout.deployment!r}")
        self.layout = layout
        self.parts = parts
        self.name = parts.name
        self.transport = transport
        self.goal_builder = goal_builder
        self.endpoint = ep = Endpoint(
            layout, self.name, transport, signer=signer, verifier=verifier, operators=operators
        )
        ep.on_stop = self._stopped
        self.is_clock = ep.is_clock
        self.offered = layout.cycle.act is ActMode.WITH_REQUESTS
        """``act: with_requests``: commands travel with the requests."""
        self.faults: list[tuple[int, str, str]] = []
        """(cycle, host, what): hosts declared gone or admitted (clock), and others."""
        self.stop_reason: str | None = None
        """Why the run ended (the clock's stop), once it has."""
        # The roles of this host, in the order of a cycle's phases.
        self.behavior = (
            BehaviorRole(ep, parts.goals, goal_builder) if parts.goals is not None else None
        )
        self.mutex = MutexRole(ep, parts.auctions) if parts.auctions else None
        self.device = DeviceRole(ep, parts.devices) if parts.devices is not None else None
        if self.device is not None:
            device = self.device
            ep.on_clock_gone = lambda: device.all_safe("the clock is gone")
        self.clock = (
            ClockRole(
                ep,
                parts.devices,
                goal_builder,
                self.faults,
                on_cycle=on_cycle,
                manual=manual,
                keep_reports=keep_reports,
                goal_names=goal_names,
            )
            if self.is_clock
            else None
        )
        # Whether this host takes the cycle's requests (to auction them, to report
        # them, or to find the commands offered with them) and the awards.
        self._takes_requests = bool(
            self.mutex or self.clock or (self.offered and self.device is not None)
        )
        if self.offered:
            self._award_sources = self.device.award_sources if self.device else ()
        elif self.behavior or self.device or self.clock:
            self._award_sources = ep.senders_of["awards"]
        else:
            self._award_sources = ()
        self._cycles = 0

    @classmethod
    def from_plan(cls, plan: Plan, name: str, transport: Transport, **kwargs: Any) -> Host:
        """Host ``name`` of a deployment: its parts built from the file (fresh objects),
        its goal builder, and its signing keys and operators (:mod:`.trust`)."""
        from .trust import host_trust

        signer, verifier, operators = host_trust(plan, name)
        spec = plan.host(name)
        parts = HostParts(name, plan.goal_set(name), tuple(spec.mutexes), plan.device_set(name))
        kwargs.setdefault("goal_builder", plan.goal_builder)
        if name == plan.clock:
            kwargs.setdefault("goal_names", plan.goal_names())
        return cls(
            plan.layout(),
            parts,
            transport,
            signer=signer,
            verifier=verifier,
            operators=operators,
            **kwargs,
        )

    # -- what a run's owner reads ----------------------------------------------------
    @property
    def epoch(self) -> int:
        """This process's epoch (a new one each time the host rejoins)."""
        return self.endpoint.epoch

    @property
    def auctions(self) -> dict[str, MutexAuction]:
        """This host's auction houses, by mutex."""
        return self.mutex.houses if self.mutex is not None else {}

    @property
    def reports(self) -> deque[CycleReport]:
        """The clock's reports of the last cycles, oldest first."""
        return self._clock("reports").reports

    @property
    def goals_met(self) -> list[GoalEvent]:
        """The clock: every goal-met event of the run (user goals and sub-goals)."""
        return self._clock("goals_met").goals_met

    @property
    def on_cycle(self) -> Callable[[CycleReport], None] | None:
        """Clock: called with each cycle's report (the run record); may be set later."""
        return self.clock.on_cycle if self.clock is not None else None

    @on_cycle.setter
    def on_cycle(self, callback: Callable[[CycleReport], None] | None) -> None:
        self._clock("on_cycle").on_cycle = callback

    @property
    def unmet_at_end(self) -> tuple[str, ...]:
        """Clock: the user goals not met when the run ended."""
        return self.clock.unmet_at_end if self.clock is not None else ()

    @property
    def user_goals(self) -> frozenset[str]:
        """Clock: the user goals the behavior hosts have reported (not sub-goals)."""
        return frozenset(self._clock("user_goals").book.states)

    def state(self) -> str:
        """What this host is doing, in one line (``distarch host`` logs it on SIGUSR1)."""
        ep = self.endpoint
        box, mem = ep.box, ep.mem
        waiting = ep.waiting
        if isinstance(waiting, tuple):
            kind, cycle, want = waiting
            waiting = f"{kind} of cycle {cycle} from {sorted(want)}"
        return (
            f"host {self.name}: epoch {ep.epoch}, started {ep.started},"
            f" waiting for {waiting or '-'}, newest tick {box.newest_tick},"
            f" floor {box.floor}, members {sorted(mem.members)},"
            f" dead {sorted(mem.dead)}, heard {sorted(mem.heard)},"
            f" stop {ep.stop_msg is not None},"
            f" rejected {dict(ep.refusals.counts)}, asked {ep.resends.asked},"
            f" resent {ep.resends.resent}"
        )

    def statistics(self) -> HostStatistics:
        """Counts of cycles, rejected and stale messages, misses, rejected commands."""
        ep = self.endpoint
        dev = self.device
        return HostStatistics(
            self._cycles,
            dict(ep.refusals.counts),
            ep.stale,
            dict(ep.missed),
            dev.rejected_commands if dev else 0,
            self.parts.goals.fault_count if self.parts.goals else 0,
            dev.expired if dev else 0,
            ep.again,
            ep.resends.resent,
            ep.resends.asked,
            ep.relabeled,
        )

    # -- what a run's owner does with the clock --------------------------------------
    def permit(self, cycles: int = 1) -> None:
        """Manual clock: allow ``cycles`` more cycles to start."""
        self._clock("permit()").permit(cycles)

    async def wait_report(self, cycle: int) -> CycleReport:
        """Clock: the report of ``cycle``, once that cycle is over."""
        return await self._clock("wait_report()").wait_report(cycle)

    def stop(self, reason: str = "stopped", cycle: int | None = None) -> None:
        """Clock: end the run after the current cycle (every host stops)."""
        if self.clock is None:
            raise HostFailure(f"host {self.name}: only the clock stops a run")
        self.clock.stop(reason, cycle)

    def _clock(self, what: str) -> ClockRole:
        if self.clock is None:
            raise HostFailure(f"host {self.name}: {what} is the clock's")
        return self.clock

    def _stopped(self, msg: M.Stop) -> None:
        self.stop_reason = msg.reason
        if self.clock is not None:
            self.clock.stopped(msg)

    # -- the run ---------------------------------------------------------------------
    async def run(self) -> HostStatistics:
        """Take part in cycles until the clock's stop; returns this host's statistics."""
        ep = self.endpoint
        dep = self.layout.deployment
        subs = [
            self.transport.subscribe(keys.of_kind(dep, kind), ep.on_message)
            for kind in sorted(ep.subscribed)
        ]
        watch = self.transport.watch_liveliness(keys.host_tokens(dep), ep.on_liveliness)
        token = self.transport.declare_token(keys.host_token(dep, self.name))
        watchdog: asyncio.Task[None] | None = None
        try:
            cycle: int | None = await startup(ep)
            ep.started = True
            if self.clock is not None:
                self.clock.t0 = time.monotonic()
            if self.device is not None:
                watchdog = asyncio.create_task(self.device.watchdog())
            while ep.stop_msg is None and cycle is not None:
                if self.clock is None:
                    cycle = await next_tick(ep, cycle)
                    if cycle is None:
                        break
                excluded = await self._cycle(cycle)
                self._cycles += 1
                cycle += 1
                # Yield to the event loop once a cycle, whatever happened: when every
                # wait of a cycle is already satisfied (all other hosts gone, say) no
                # await suspends, and a clock would then spin through cycles without
                # ever letting Zenoh's samples, or its own timers, in: it would never
                # hear the others again (found with a clock frozen past the lease).
                await asyncio.sleep(0)
                if excluded:
                    # Declared gone (frozen, cut off, too slow): rejoin as a new epoch,
                    # so nothing this process said before can be taken for current.
                    ep.new_epoch()
                    ep.started = False
                    self.faults.append((cycle, self.name, "rejoining"))
                    log.warning("host %s: not a member any more; rejoining", self.name)
                    cycle = await startup(ep)
                    ep.started = True
            if self.clock is not None:
                await self.clock.see_others_off()
            return self.statistics()
        finally:
            if watchdog is not None:
                watchdog.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await watchdog
            watch.close()
            token.undeclare()
            for s in subs:
                s.close()

    async def _cycle(self, n: int) -> bool:
        """Take part in cycle ``n``, phase by phase; True if this host is no longer a
        member (it rejoins as a new epoch)."""
        ep = self.endpoint
        cyc = await self._open(n)
        if cyc is None:
            return False
        if self.clock is None:
            members = dict(cyc.tick.members)
            if members.get(self.name) != ep.epoch:
                ep.box.close(n)
                return True
            ep.mem.take_members(members)
        behavior, mutex, device, clock = self.behavior, self.mutex, self.device, self.clock
        # Phase 0: the tick (people's changes join now) and the readings.
        if behavior is not None:
            behavior.join(cyc.tick)
        if device is not None and clock is None:
            device.sense(n)
        # Phases 1-2: goals and requests; every mutex host takes every request.
        if behavior is not None:
            await behavior.requests(cyc)
        if self._takes_requests:
            senders = ep.senders_of["requests"]
            for h, rm in await collect(ep, cyc, "requests", senders, 0, M.Requests):
                cyc.requests[h] = rm
        # Phases 3-4: the maxima and the auctions; the awards to whoever needs them
        # (under ``with_requests`` the commands came with the requests: only a device
        # host whose mutexes auction elsewhere waits for awards).
        if mutex is not None:
            await mutex.award(cyc)
        if self._award_sources:
            for _, am in await collect(ep, cyc, "awards", self._award_sources, 2, M.Awards):
                cyc.winners.update(am.winners)
        # Phase 5: act, gate and apply; the clock closes the cycle with its report.
        if behavior is not None and not self.offered:
            behavior.act(cyc)
        if device is not None:
            await device.drive(cyc)
        if clock is not None:
            await clock.close(cyc)
        ep.end_cycle(n, cyc.tick.members)
        return False

    async def _open(self, n: int) -> Cycle | None:
        """Phase 0: the clock paces and sends the tick; everyone takes it."""
        ep = self.endpoint
        clock = self.layout.clock
        if self.clock is not None and not await self.clock.open(n):
            return None
        start = time.monotonic()
        ticks, _ = await gather(ep, "tick", n, [clock], None)
        if ep.stop_msg is not None or clock not in ticks:
            return None
        tick = ticks[clock]
        assert isinstance(tick, M.Tick)
        return Cycle(n, tick.t, start, tick)
