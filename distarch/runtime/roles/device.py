"""A device host's phases: its readings, then gating, applying and advancing.

The readings go out at the tick (the clock's travel in the tick itself). In phase 5
the commands (with the requests under ``act: with_requests``, else the behavior
hosts' ``commands``) are gated by the awards (:mod:`distarch.commands`), applied, and
the devices advanced one step; an actuator without an owner idles. A cycle that is
already over applies nothing stale (:func:`.protocol.device.too_late`); in realtime
the watchdog puts an actuator whose commands stopped coming in its safe state.
"""

from __future__ import annotations

import asyncio
import logging
import time

from distarch.commands import Command, gate, select_offered
from distarch.engine import ActMode

from .. import messages as M
from ..endpoint import Endpoint
from ..layout import DeviceSet
from ..protocol.clock import step_of
from ..protocol.device import Watchdog, candidates, too_late
from ..waiting import Cycle, collect

__all__ = ["DeviceRole"]

log = logging.getLogger("distarch.host")


class DeviceRole:
    """The device set of one host and the actuators it guards."""

    def __init__(self, ep: Endpoint, devices: DeviceSet) -> None:
        lay = ep.layout
        self.ep = ep
        self.devices = devices
        self.guarded = lay.device_hosts.get(ep.name, ())
        self.offered = lay.cycle.act is ActMode.WITH_REQUESTS
        # The other hosts whose auctions guard this host's actuators.
        self.award_sources = tuple(sorted({lay.mutexes[m] for m in self.guarded} - {ep.name}))
        self.watch = Watchdog.of(lay.cycle)
        if self.watch.runs(lay.cycle):
            # A host taking its messages on channels blocks its thread while it waits:
            # never longer than the watchdog's look (a tick wait would last 50 ms).
            ep.block_cap = self.watch.check_every
        self.expired = 0
        self.rejected_commands = 0

    def sense(self, n: int) -> None:
        """At the tick (a host other than the clock): this host's readings."""
        ep = self.ep
        readings = M.readings_to_wire(self.devices.readings())
        ep.send(M.Sense(**ep.head(), cycle=n, readings=readings))

    def all_safe(self, why: str) -> None:
        """Every actuator of this host to its safe state (no owner, or no clock)."""
        for m in self.guarded:
            self.devices.idle(m)
        self.watch.made_safe(self.guarded)
        log.warning("host %s: actuators to their safe state: %s", self.ep.name, why)

    async def watchdog(self) -> None:
        """Realtime device hosts: an actuator whose commands stop arriving (no owner,
        a dead behavior host, a stalled cycle) goes to its safe state."""
        watch = self.watch
        ep = self.ep
        if not watch.runs(ep.layout.cycle):
            return
        while ep.stop_msg is None:
            await asyncio.sleep(watch.check_every)
            for m in watch.expired(time.monotonic(), self.guarded):
                self.devices.idle(m)
                self.expired += 1
                log.warning(
                    "host %s: no command for %s in %.3f s: safe state", ep.name, m, watch.max_age
                )

    async def drive(self, cyc: Cycle) -> None:
        """Phase 5 (devices): gate the commands by the awards, apply, advance."""
        ep = self.ep
        devices = self.devices
        if too_late(ep.box.newest_tick, cyc.n, ep.is_clock):
            self.all_safe(f"cycle {cyc.n} is over: no stale commands applied")
            return
        per_mutex: dict[str, list[Command]] = {}
        offered = self.offered
        if offered:
            batches = [rm.commands for _, rm in sorted(cyc.requests.items())]
        else:
            got = await collect(ep, cyc, "commands", ep.senders_of["commands"], 3, M.Commands)
            batches = [cm.commands for _, cm in got]
            # A behavior's fault in act came after its requests: it travels with the
            # commands, and the clock puts it in the cycle's report.
            for h, cm in got:
                if cm.faults:
                    cyc.act_faults[h] = cm.faults
        select = select_offered if offered else gate
        for c in candidates(batches, self.guarded, cyc.winners, offered):
            try:
                cmd = M.command_from_msg(cyc.n, c)
            except M.MessageError as e:
                ep.reject(e.kind, str(e))
                continue
            per_mutex.setdefault(cmd.mutex, []).append(cmd)
        for m in sorted(self.guarded):
            chosen, rej = select(cyc.n, m, cyc.winners.get(m), per_mutex.get(m, []))
            cyc.rejected.extend(rej)
            if chosen is not None:
                cyc.applied[m] = chosen
                devices.apply(m, chosen.payload)
                self.watch.applied(m, time.monotonic())
            else:
                devices.idle(m)
        self.rejected_commands += len(cyc.rejected)
        if not ep.is_clock:
            ep.send(
                M.Done(
                    **ep.head(),
                    cycle=cyc.n,
                    applied={m: c.behavior for m, c in cyc.applied.items()},
                    rejected=[
                        (r.command.mutex, r.command.behavior, r.reason.value) for r in cyc.rejected
                    ],
                    refused=ep.take_refused(),
                )
            )
            devices.step(step_of(ep.layout.cycle))
