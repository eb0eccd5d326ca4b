"""The clock's phases: pace and open each cycle, close it with its report, stop the run.

One host of a deployment is the clock (the simulator's by default). It sends each
cycle's tick (its time, the clock host's own readings, the members, people's goal
changes due, the goal state a rejoining host restores), waits at the end of the cycle
for the other device hosts and the remote auctions, builds the cycle's
:class:`~..reports.CycleReport` (the record), declares silent hosts gone and admits
returning ones (:class:`.protocol.members.Membership`), and stops the run when
:func:`.protocol.clock.stop_reason` says so. People's goal changes are checked and
scheduled by :class:`.protocol.goalbook.GoalBook`.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from distarch.engine import ActMode
from distarch.goals import BehaviorFault, GoalEvent, GoalEventKind

from .. import messages as M
from ..endpoint import Endpoint
from ..layout import CycleMode, DeviceSet
from ..protocol.clock import step_of, stop_reason, tick_due, tick_time
from ..protocol.goalbook import GoalBook
from ..reports import CycleReport, Refusal
from ..waiting import Cycle, HostFailure, collect, wait_for
from .behavior import GoalBuilder

__all__ = ["ClockRole"]

log = logging.getLogger("distarch.host")


class ClockRole:
    """The clock of a deployment: what the run's owner steps, reads and stops."""

    def __init__(
        self,
        ep: Endpoint,
        devices: DeviceSet | None,
        goal_builder: GoalBuilder | None,
        faults: list[tuple[int, str, str]],
        *,
        on_cycle: Callable[[CycleReport], None] | None,
        manual: bool,
        keep_reports: int | None,
        goal_names: Mapping[str, str] | None = None,
    ) -> None:
        self.ep = ep
        self.devices = devices
        self.faults = faults
        self.on_cycle = on_cycle
        self.book = GoalBook(ep.layout.behavior_hosts, goal_builder, goal_names)
        """People's goal changes waiting for their cycle, and the goals' states."""
        self.reports: deque[CycleReport] = deque(maxlen=keep_reports)
        self.goals_met: list[GoalEvent] = []
        self.unmet_at_end: tuple[str, ...] = ()
        self.t0 = 0.0
        self._tick_sent = -1  # the last cycle whose tick went out
        self._pending: tuple[list[str], list[str], dict[str, int]] = ([], [], {})
        self.permits: asyncio.Semaphore | None = asyncio.Semaphore(0) if manual else None
        self._report_waiters: dict[int, asyncio.Future[CycleReport]] = {}
        ep.on_control = self.on_control

    # -- what the run's owner calls --------------------------------------------------
    def permit(self, cycles: int) -> None:
        if self.permits is None:
            raise HostFailure(f"host {self.ep.name}: permit() needs a manual clock")
        for _ in range(cycles):
            self.permits.release()

    async def wait_report(self, cycle: int) -> CycleReport:
        for r in reversed(self.reports):
            if r.cycle == cycle:
                return r
        fut = self._report_waiters.get(cycle)
        if fut is None:
            fut = asyncio.get_running_loop().create_future()
            self._report_waiters[cycle] = fut
        return await fut

    def stop(self, reason: str, cycle: int | None) -> None:
        ep = self.ep
        cycle = self.book.next_cycle if cycle is None else cycle
        msg = M.Stop(**ep.head(), cycle=cycle, reason=reason)
        ep.send(msg)
        ep.stopped(msg)

    def stopped(self, msg: M.Stop) -> None:
        """The run ended: a manual clock's wait and every report waiter end too."""
        if self.permits is not None:
            self.permits.release()
        for fut in self._report_waiters.values():
            if not fut.done():
                fut.set_exception(HostFailure(f"run stopped: {msg.reason}"))

    def on_control(self, ctl: M.Control) -> None:
        """A person's request: checked and scheduled at a cycle boundary by the goal
        book, which also answers a request sent again with the same reply."""
        self.ep.send(self.book.on_control(ctl, self.ep.head()))

    # -- phase 0 ---------------------------------------------------------------------
    async def open(self, n: int) -> bool:
        """Pace cycle ``n`` (a manual clock's permit, realtime's period) and send its
        tick, unless it went out already; False if the run stopped meanwhile."""
        if self._tick_sent == n:
            return True
        if self.permits is not None:
            await self.permits.acquire()
            if self.ep.stop_msg is not None:
                return False
        due = tick_due(self.ep.layout.cycle, self.t0, n)
        if due is not None:
            delay = due - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
        self._send_tick(n)
        return True

    def _send_tick(self, n: int) -> None:
        """Open cycle ``n`` (its time, this host's readings, members, changes)."""
        ep = self.ep
        t = tick_time(ep.layout.cycle, n)
        due = self.book.due(n)
        joined, gone, anew = self._pending
        self._pending = ([], [], {})
        own = self.devices.readings() if self.devices else {}
        # A behavior host that joins again may be a new process that knows only its
        # file: it learns which of its goals were met and which changes it took.
        restore = self.book.restore(joined)
        self.book.taken(due)
        self._tick_sent = n
        ep.send(
            M.Tick(
                **ep.head(),
                cycle=n,
                t=t,
                readings=M.readings_to_wire(own),
                changes=due,
                members=dict(ep.mem.members),
                joined=joined,
                gone=gone,
                anew=anew,
                restore=restore,
            )
        )

    # -- the end of a cycle ----------------------------------------------------------
    def _membership(self, cyc: Cycle) -> tuple[list[str], list[str], dict[str, int]]:
        """Who is gone and who joins for the next cycle (decided by
        :meth:`Membership.end_of_cycle`)."""
        ch = self.ep.mem.end_of_cycle({h for hs in cyc.missed.values() for h in hs})
        for h in ch.gone:
            self.faults.append((cyc.n, h, "gone"))
            log.warning("clock: host %s declared gone at cycle %d", h, cyc.n)
        for h in ch.joined:
            self.faults.append((cyc.n + 1, h, "joined"))
            log.warning("clock: host %s joins at cycle %d", h, cyc.n + 1)
        return ch.joined, ch.gone, ch.anew

    async def close(self, cyc: Cycle) -> None:
        """Wait for the other device hosts and remote auctions, report, advance, maybe
        stop."""
        ep = self.ep
        lay = ep.layout
        refused: list[Refusal] = []

        def take(host: str, items: Iterable[Mapping[str, Any]]) -> None:
            refused.extend(
                Refusal(host, i["reason"], i["sender"], i["count"], i["detail"]) for i in items
            )

        others = ep.senders_of["done"]
        if others:
            for h, dm in await collect(ep, cyc, "done", others, 4, M.Done):
                cyc.applied_elsewhere.update(dm.applied)
                take(h, dm.refused)
        if lay.cycle.act is ActMode.AFTER_AWARD and ep.name not in lay.device_hosts:
            # A behavior's fault in act comes after its requests: the clock hears it
            # from the behavior host's own commands (a device host's role reads them
            # there; a clock without devices takes them here), never second hand.
            senders = ep.senders_of["commands"]
            for h, cm in await collect(ep, cyc, "commands", senders, 4, M.Commands):
                if cm.faults:
                    cyc.act_faults[h] = cm.faults
        remote = ep.senders_of["auctions"]
        if remote:
            for h, au in await collect(ep, cyc, "auctions", remote, 4, M.Auctions):
                for a in au.results:
                    cyc.auctions[a["mutex"]] = M.auction_from_item(a)
                take(h, au.refused)
        for h, rq in sorted(cyc.requests.items()):
            take(h, rq.refused)
        take(ep.name, ep.take_refused())
        events: list[GoalEvent] = []
        faults: list[BehaviorFault] = []
        for h in lay.behavior_hosts:
            rm = cyc.requests.get(h)
            if rm is not None:
                events.extend(M.event_from_msg(cyc.n, cyc.t, e) for e in rm.events)
            # The host's faults of the cycle: those its requests carried, then those
            # of act that its commands added (they carry the whole cycle's list).
            said = list(rm.faults) if rm is not None else []
            said += [f for f in cyc.act_faults.get(h, ()) if f not in said]
            faults.extend(M.fault_from_msg(cyc.n, f) for f in said)
        unmet = self.book.reported(cyc.n, cyc.requests)
        self._pending = self._membership(cyc)
        if self.devices is not None:
            self.devices.step(step_of(lay.cycle))
        settings = lay.cycle
        reason, at_limit = stop_reason(
            settings, cyc.n, unmet, bool(lay.behavior_hosts), self.book.adds_pending()
        )
        if at_limit:
            self.unmet_at_end = tuple(unmet)
        if (
            reason is None
            and ep.stop_msg is None
            and settings.mode is CycleMode.LOCKSTEP
            and self.permits is None
        ):
            # Lockstep: the next cycle needs nothing of this one's report, so its tick
            # goes out first and the report (and the record) is built while the other
            # hosts work on it: the record's cost is off the cycle's critical path.
            self._send_tick(cyc.n + 1)
        report = CycleReport(
            cycle=cyc.n,
            t=cyc.t,
            readings=dict(cyc.readings) or M.readings_from_wire(cyc.tick.readings, ep.bad_reading),
            auctions=dict(sorted(cyc.auctions.items())),
            events=tuple(events),
            applied=dict(cyc.applied),
            applied_elsewhere=dict(cyc.applied_elsewhere),
            rejected=tuple(cyc.rejected),
            faults=tuple(faults),
            missed=dict(cyc.missed),
            tick_wall=cyc.start,
            members=tuple(sorted(cyc.tick.members)),
            joined=tuple(cyc.tick.joined),
            gone=tuple(cyc.tick.gone),
            refused=tuple(refused),
        )
        self.reports.append(report)
        self.goals_met.extend(e for e in events if e.event is GoalEventKind.MET)
        if self.on_cycle is not None:
            self.on_cycle(report)
        fut = self._report_waiters.pop(cyc.n, None)
        if fut is not None and not fut.done():
            fut.set_result(report)
        if reason is not None:
            self.stop(reason, cyc.n)

    async def see_others_off(self, timeout: float = 3.0) -> None:
        """After the stop: wait (a little) until the other hosts have left, so that
        closing this session cannot lose the stop message still on its way."""
        ep = self.ep
        if ep.mem.all_others_gone():
            return
        ep.all_gone = asyncio.Event()
        await wait_for(ep.all_gone, timeout)
