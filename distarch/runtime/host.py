"""One host of a deployment: its share of the cycle, over a :class:`Transport`.

A host may run any of four roles, as its deployment entry says:

* behavior host: a :class:`~distarch.goals.GoalSet` (goals, requests, act);
* mutex host: :class:`~distarch.auction.MutexAuction` s (maxima, award);
* device host: a :class:`DeviceSet` whose actuators it gates and drives;
* clock: opens each cycle (one host in the deployment; the simulator by default).

Messages per cycle ``n`` (one per host and phase, batched; see ``messages.py``)::

    clock        --tick(n, t, readings)-->   everyone
    device hosts --sense(n, readings)--->    behavior hosts      (device hosts but the clock)
    behavior     --requests(n)---------->    mutex hosts (and the clock, for the record)
    mutex hosts  --maxima(n)------------>    other mutex hosts   (only if there are several)
    mutex hosts  --awards(n)------------>    behavior hosts, device hosts, clock
    behavior     --commands(n)---------->    device hosts
    device hosts --done(n)-------------->    clock               (device hosts but the clock)

In lockstep mode every wait is for all parties (a silent party past
``phase_timeout`` fails the run, naming it); in realtime mode each wait ends at a
deadline, and a party that missed it is left out of that cycle and counted.
Decoding failures are counted by kind and logged once per kind; a message of a
past cycle is dropped and counted.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections import Counter as Tally
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from distarch.activation import merge_maxima
from distarch.auction import AuctionResult, MutexAuction, Request
from distarch.behavior import Snapshot
from distarch.commands import Command, Rejection, gate
from distarch.engine import MaximaMode
from distarch.errors import DistarchError
from distarch.goals import BehaviorFault, GoalEvent, GoalSet

from . import keys
from . import messages as M
from .layout import CycleMode, DeviceSet, Layout
from .transport import Transport

__all__ = ["CycleReport", "Host", "HostFailure", "HostParts", "HostStatistics"]

log = logging.getLogger("distarch.host")


class HostFailure(DistarchError):
    """The run cannot go on (a silent host in lockstep, a start-up that never completed)."""


@dataclass
class HostParts:
    """What one host runs."""

    name: str
    goals: GoalSet | None = None
    auctions: tuple[str, ...] = ()
    devices: DeviceSet | None = None


@dataclass(frozen=True)
class CycleReport:
    """What the clock host saw of one cycle: the record's unit."""

    cycle: int
    t: float
    readings: Mapping[str, object]
    auctions: Mapping[str, AuctionResult]
    events: tuple[GoalEvent, ...]
    applied: Mapping[str, Command]
    rejected: tuple[Rejection, ...]
    faults: tuple[BehaviorFault, ...]
    missed: Mapping[str, tuple[str, ...]]
    """Realtime: phase -> hosts left out of this cycle."""


@dataclass(frozen=True)
class HostStatistics:
    """Counts since the host started (an immutable snapshot)."""

    cycles: int
    rejected_messages: Mapping[str, int]
    stale_messages: int
    missed: Mapping[str, int]
    rejected_commands: int
    faults: int


_PHASES = ("tick", "sense", "requests", "maxima", "awards", "commands", "done")


@dataclass
class _Inbox:
    """Messages of one phase, by cycle and sender; wakes waiters when one arrives."""

    by_cycle: dict[int, dict[str, M.Message]] = field(default_factory=dict)
    changed: asyncio.Event = field(default_factory=asyncio.Event)


class Host:
    """Runs one host's share of every cycle until the clock stops the run."""

    def __init__(
        self,
        layout: Layout,
        parts: HostParts,
        transport: Transport,
        *,
        on_cycle: Callable[[CycleReport], None] | None = None,
    ) -> None:
        if parts.name not in layout.hosts:
            raise HostFailure(f"host {parts.name!r} is not in deployment {layout.deployment!r}")
        self.layout = layout
        self.parts = parts
        self.name = parts.name
        self.transport = transport
        self.on_cycle = on_cycle
        self.auctions = {m: MutexAuction(m) for m in parts.auctions}
        self.is_clock = layout.clock == self.name
        self._inbox: dict[str, _Inbox] = {}
        self._heard: dict[str, set[str]] = {}
        self._hello_changed: asyncio.Event | None = None
        self._stop: M.Stop | None = None
        self._rejected: Tally[str] = Tally()
        self._stale = 0
        self._missed: Tally[str] = Tally()
        self._rejected_commands = 0
        self._cycles = 0
        self._floor = -1  # cycles at or below this are over: their messages are stale
        self._t0 = 0.0
        self.reports: list[CycleReport] = []

    # -- statistics ------------------------------------------------------------------
    def statistics(self) -> HostStatistics:
        """Counts of cycles, rejected and stale messages, misses, rejected commands."""
        faults = self.parts.goals.fault_count if self.parts.goals else 0
        return HostStatistics(
            self._cycles,
            dict(self._rejected),
            self._stale,
            dict(self._missed),
            self._rejected_commands,
            faults,
        )

    # -- receiving -------------------------------------------------------------------
    def _on_message(self, key: str, payload: bytes) -> None:
        try:
            msg = M.decode(payload)
        except M.MessageError as e:
            self._reject(e.kind, f"{key}: {e}")
            return
        if isinstance(msg, M.Hello):
            self._heard[msg.host] = set(msg.heard)
            if self._hello_changed is not None:
                self._hello_changed.set()
            return
        if isinstance(msg, M.Stop):
            self._stop = msg
            for box in self._inbox.values():
                box.changed.set()
            return
        if isinstance(msg, M.Control):
            return  # goal changes reach the clock's control queue (see run())
        if msg.host not in self.layout.hosts:
            self._reject("stranger", f"{key}: message from unknown host {msg.host!r}")
            return
        if msg.cycle <= self._floor:
            self._stale += 1
            return
        box = self._inbox.setdefault(msg.kind, _Inbox())
        senders = box.by_cycle.setdefault(msg.cycle, {})
        if msg.host in senders:
            self._reject("duplicate", f"{key}: second {msg.kind} of cycle {msg.cycle}")
            return
        senders[msg.host] = msg
        box.changed.set()

    def _reject(self, kind: str, detail: str) -> None:
        self._rejected[kind] += 1
        if self._rejected[kind] == 1:
            log.warning("host %s: rejected a message (%s): %s", self.name, kind, detail)

    async def _gather(
        self, kind: str, cycle: int, senders: Iterable[str], deadline: float | None
    ) -> tuple[dict[str, M.Message], tuple[str, ...]]:
        """Wait for ``kind`` messages of ``cycle`` from every one of ``senders``.

        ``deadline`` (a ``time.monotonic()`` instant) bounds the wait in realtime
        mode; in lockstep, the phase timeout does and its expiry fails the run.
        Returns the messages and the senders that missed.
        """
        want = set(senders)
        box = self._inbox.setdefault(kind, _Inbox())
        lockstep = self.layout.cycle.mode is CycleMode.LOCKSTEP
        limit = time.monotonic() + self.layout.cycle.phase_timeout if lockstep else deadline
        while True:
            have = box.by_cycle.get(cycle, {})
            if want <= have.keys() or self._stop is not None:
                break
            box.changed.clear()
            remaining = None if limit is None else limit - time.monotonic()
            if remaining is not None and remaining <= 0:
                break
            try:
                await asyncio.wait_for(box.changed.wait(), remaining)
            except TimeoutError:
                break
        have = box.by_cycle.get(cycle, {})
        missing = tuple(sorted(want - have.keys()))
        if missing and self._stop is None:
            if lockstep:
                raise HostFailure(
                    f"host {self.name}: no {kind} message of cycle {cycle} from"
                    f" {', '.join(missing)} within {self.layout.cycle.phase_timeout} s"
                )
            for h in missing:
                self._missed[f"{kind}:{h}"] += 1
        return {h: m for h, m in have.items() if h in want}, missing

    # -- sending ---------------------------------------------------------------------
    def _send(self, msg: M._Base) -> None:
        kind: str = msg.kind  # every message class has one
        self.transport.publish(keys.key(self.layout.deployment, kind, self.name), M.encode(msg))

    def _kinds(self) -> list[str]:
        """The message kinds this host's roles need (it subscribes to those only)."""
        kinds = {"hello", "stop", "tick"}
        if self.parts.goals is not None:
            kinds |= {"sense", "awards"}
        if self.auctions:
            kinds |= {"requests", "maxima"}
        if self.parts.devices is not None:
            kinds |= {"awards", "commands"}
        if self.is_clock:
            kinds |= {"requests", "awards", "done", "control"}
        return sorted(kinds)

    # -- start-up --------------------------------------------------------------------
    async def _startup(self) -> None:
        """Hello exchange: every host hears every other before cycle 0.

        Hearing a host's hello means its subscribers were declared before it (a
        session's declarations travel in order), so publications to it are not
        lost. The clock waits until every host reports having heard all.
        """
        self._hello_changed = asyncio.Event()
        everyone = set(self.layout.hosts)
        deadline = time.monotonic() + self.layout.cycle.startup_timeout
        delay = 0.01
        while True:
            heard = sorted(h for h in self._heard if h in everyone)
            self._send(M.Hello(v=M.PROTOCOL_VERSION, host=self.name, heard=heard))
            if self.is_clock:
                ready = all(everyone <= self._heard.get(h, set()) for h in everyone)
                if ready:
                    return
            elif self._inbox.get("tick") and self._inbox["tick"].by_cycle:
                return
            if self._stop is not None:
                return
            if time.monotonic() > deadline:
                silent = sorted(everyone - self._heard.keys())
                raise HostFailure(
                    f"host {self.name}: start-up timed out after"
                    f" {self.layout.cycle.startup_timeout} s; not heard from:"
                    f" {', '.join(silent) or 'none (some hosts do not hear all)'}"
                )
            self._hello_changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._hello_changed.wait(), delay)
            if self._inbox.get("tick") and self._inbox["tick"].by_cycle and not self.is_clock:
                return
            delay = min(delay * 2, 0.2)

    # -- the cycle -------------------------------------------------------------------
    async def run(self) -> HostStatistics:
        """Take part in cycles until the clock's stop; returns this host's statistics."""
        dep = self.layout.deployment
        subs = [
            self.transport.subscribe(keys.of_kind(dep, kind), self._on_message)
            for kind in self._kinds()
        ]
        token = self.transport.declare_token(keys.host_token(dep, self.name))
        try:
            await self._startup()
            self._t0 = time.monotonic()
            cycle: int | None = 0
            while self._stop is None and cycle is not None:
                if not self.is_clock:
                    cycle = await self._wait_tick(cycle)
                    if cycle is None:
                        break
                await self._cycle(cycle)
                self._cycles += 1
                cycle += 1
            return self.statistics()
        finally:
            token.undeclare()
            for s in subs:
                s.close()

    def _deadline(self, start: float, stage: int) -> float | None:
        """Realtime: when the wait of ``stage`` ends (0 requests ... 4 done).

        Requests get ``deadline`` of the period; the later stages share the rest in
        quarters, so a cycle's last wait ends just before the next tick.
        """
        cyc = self.layout.cycle
        if cyc.mode is CycleMode.LOCKSTEP:
            return None
        d = cyc.deadline
        fraction = d + (1 - d) * stage / 4 if stage < 4 else 0.98
        return start + cyc.period * fraction

    async def _wait_tick(self, n: int) -> int | None:
        """Non-clock hosts: the cycle to run next, from the ticks received.

        Lockstep runs every cycle; realtime skips to the newest tick when this host
        fell behind (the skipped cycles are counted as missed).
        """
        box = self._inbox.setdefault("tick", _Inbox())
        lockstep = self.layout.cycle.mode is CycleMode.LOCKSTEP
        limit = time.monotonic() + self.layout.cycle.phase_timeout
        while self._stop is None:
            ready = [c for c in box.by_cycle if c >= n]
            if ready:
                newest = max(ready)
                if lockstep:
                    return n if n in box.by_cycle else min(ready)
                if newest > n:
                    self._missed["tick:behind"] += newest - n
                    for c in [c for c in box.by_cycle if c < newest]:
                        del box.by_cycle[c]
                return newest
            box.changed.clear()
            remaining = limit - time.monotonic()
            if remaining <= 0:
                raise HostFailure(
                    f"host {self.name}: no tick from clock {self.layout.clock!r} for"
                    f" {self.layout.cycle.phase_timeout} s (after cycle {n - 1})"
                )
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(box.changed.wait(), remaining)
        return None

    async def _cycle(self, n: int) -> None:
        lay = self.layout
        parts = self.parts
        if self.is_clock:
            if lay.cycle.mode is CycleMode.REALTIME:
                wake = self._t0 + n * lay.cycle.period
                delay = wake - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)
                t = n * lay.cycle.period
            else:
                t = n * lay.cycle.step
            own = parts.devices.readings() if parts.devices else {}
            tick = M.Tick(
                v=M.PROTOCOL_VERSION,
                host=self.name,
                cycle=n,
                t=t,
                readings=M.readings_to_wire(own),
            )
            self._send(tick)
        dep_start = time.monotonic()
        ticks, _ = await self._gather("tick", n, [lay.clock], None)
        if self._stop is not None or lay.clock not in ticks:
            return
        tick_msg = ticks[lay.clock]
        assert isinstance(tick_msg, M.Tick)
        t = tick_msg.t

        # Device hosts other than the clock publish their readings.
        if parts.devices is not None and not self.is_clock:
            self._send(
                M.Sense(
                    v=M.PROTOCOL_VERSION,
                    host=self.name,
                    cycle=n,
                    readings=M.readings_to_wire(parts.devices.readings()),
                )
            )

        missed: dict[str, tuple[str, ...]] = {}
        behavior_hosts = lay.behavior_hosts
        mutex_hosts = tuple(h for h in lay.hosts if lay.mutex_hosts.get(h))
        readings: dict[str, object] = {}

        # Phase 1-2: goals and requests.
        if parts.goals is not None:
            readings.update(M.readings_from_wire(tick_msg.readings))
            others = [h for h in lay.hosts if h in lay.device_hosts and h != lay.clock]
            if others:
                senses, miss = await self._gather("sense", n, others, self._deadline(dep_start, 0))
                if miss:
                    missed["sense"] = miss
                for h in sorted(senses):
                    s = senses[h]
                    assert isinstance(s, M.Sense)
                    readings.update(M.readings_from_wire(s.readings))
            snap = Snapshot(n, t, readings)
            phase = parts.goals.evaluate(snap)
            reqs = parts.goals.requests(n)
            self._send(
                M.Requests(
                    v=M.PROTOCOL_VERSION,
                    host=self.name,
                    cycle=n,
                    requests=[M.request_to_msg(r) for r in reqs],
                    events=[M.event_to_msg(e) for e in phase.events],
                    running=list(phase.running),
                    faults=[M.fault_to_msg(f) for f in parts.goals.faults(n)],
                    unmet=parts.goals.unmet_user_goals(),
                )
            )

        # Phase 3-4: maxima exchange and award.
        results: dict[str, AuctionResult] = {}
        requests_by_host: dict[str, M.Message] = {}
        if self.auctions or self.is_clock:
            requests_by_host, miss = await self._gather(
                "requests", n, behavior_hosts, self._deadline(dep_start, 0)
            )
            if miss:
                missed["requests"] = miss
        if self.auctions:
            by_mutex: dict[str, list[Request]] = {m: [] for m in self.auctions}
            for h in sorted(requests_by_host):
                rm = requests_by_host[h]
                assert isinstance(rm, M.Requests)
                for r in rm.requests:
                    if r.mutex in by_mutex:
                        by_mutex[r.mutex].append(M.request_from_msg(r))
            local = {m: MutexAuction.local_maxima(rs) for m, rs in by_mutex.items()}
            if lay.maxima is MaximaMode.GLOBAL:
                shared_parts = [local[m] for m in local]
                others = [h for h in mutex_hosts if h != self.name]
                if others:
                    self._send(
                        M.Maxima(v=M.PROTOCOL_VERSION, host=self.name, cycle=n, maxima=local)
                    )
                    got, miss = await self._gather(
                        "maxima", n, others, self._deadline(dep_start, 1)
                    )
                    if miss:
                        missed["maxima"] = miss
                    for h in sorted(got):
                        mm = got[h]
                        assert isinstance(mm, M.Maxima)
                        shared_parts.extend(mm.maxima.values())
                shared = merge_maxima(shared_parts)
                maxima = {m: dict(shared) for m in local}
            else:
                maxima = {m: dict(sorted(v.items())) for m, v in local.items()}
            for m in sorted(self.auctions):
                if any(r.custom_activation for r in by_mutex[m]):
                    raise HostFailure(
                        f"mutex {m!r}: custom activation functions are not supported by the"
                        " distributed runtime yet; run in-process or use the equation"
                    )
                results[m] = self.auctions[m].run(n, by_mutex[m], maxima[m])
            self._send(
                M.Awards(
                    v=M.PROTOCOL_VERSION,
                    host=self.name,
                    cycle=n,
                    results=[M.auction_to_msg(r) for r in results.values()],
                )
            )

        # Phase 5: act.
        awards_needed = parts.goals is not None or parts.devices is not None or self.is_clock
        all_awards: dict[str, AuctionResult] = {}
        if awards_needed:
            got, miss = await self._gather("awards", n, mutex_hosts, self._deadline(dep_start, 2))
            if miss:
                missed["awards"] = miss
            for h in sorted(got):
                am = got[h]
                assert isinstance(am, M.Awards)
                for a in am.results:
                    all_awards[a.mutex] = M.auction_from_msg(a)
        if parts.goals is not None:
            winners = {m: a.winner for m, a in all_awards.items()}
            cmds = parts.goals.act(n, winners)
            self._send(
                M.Commands(
                    v=M.PROTOCOL_VERSION,
                    host=self.name,
                    cycle=n,
                    commands=[M.command_to_msg(c) for c in cmds],
                    faults=[M.fault_to_msg(f) for f in parts.goals.faults(n)],
                )
            )

        applied: dict[str, Command] = {}
        rejected: list[Rejection] = []
        if parts.devices is not None:
            guarded = lay.device_hosts.get(self.name, ())
            got, miss = await self._gather(
                "commands", n, behavior_hosts, self._deadline(dep_start, 3)
            )
            if miss:
                missed["commands"] = miss
            per_mutex: dict[str, list[Command]] = {}
            for h in sorted(got):
                cm = got[h]
                assert isinstance(cm, M.Commands)
                for c in cm.commands:
                    try:
                        cmd = M.command_from_msg(n, c)
                    except M.MessageError as e:
                        self._reject(e.kind, str(e))
                        continue
                    per_mutex.setdefault(cmd.mutex, []).append(cmd)
            for m in sorted(set(guarded) | per_mutex.keys()):
                if m not in guarded:
                    continue  # another device host's actuator
                award = all_awards.get(m)
                chosen, rej = gate(n, m, award.winner if award else None, per_mutex.get(m, []))
                rejected.extend(rej)
                if chosen is not None:
                    applied[m] = chosen
                    parts.devices.apply(m, chosen.payload)
                else:
                    parts.devices.idle(m)
            self._rejected_commands += len(rejected)
            if not self.is_clock:
                self._send(
                    M.Done(
                        v=M.PROTOCOL_VERSION,
                        host=self.name,
                        cycle=n,
                        applied={m: c.behavior for m, c in applied.items()},
                        rejected=[
                            (r.command.mutex, r.command.behavior, r.reason.value) for r in rejected
                        ],
                    )
                )
                parts.devices.step(
                    lay.cycle.step if lay.cycle.mode is CycleMode.LOCKSTEP else lay.cycle.period
                )

        if self.is_clock:
            others = [h for h in lay.hosts if h in lay.device_hosts and h != self.name]
            if others:
                _, miss = await self._gather("done", n, others, self._deadline(dep_start, 4))
                if miss:
                    missed["done"] = miss
            self._finish_cycle(
                n,
                t,
                readings or M.readings_from_wire(tick_msg.readings),
                all_awards,
                requests_by_host,
                applied,
                rejected,
                missed,
            )
            if parts.devices is not None:
                parts.devices.step(
                    lay.cycle.step if lay.cycle.mode is CycleMode.LOCKSTEP else lay.cycle.period
                )
        self._floor = n
        for box in self._inbox.values():
            for old in [c for c in box.by_cycle if c <= n]:
                del box.by_cycle[old]

    def _finish_cycle(
        self,
        n: int,
        t: float,
        readings: Mapping[str, object],
        awards: Mapping[str, AuctionResult],
        requests_by_host: Mapping[str, M.Message],
        applied: Mapping[str, Command],
        rejected: list[Rejection],
        missed: Mapping[str, tuple[str, ...]],
    ) -> None:
        events: list[GoalEvent] = []
        faults: list[BehaviorFault] = []
        unmet = 0
        for h in self.layout.behavior_hosts:
            rm = requests_by_host.get(h)
            if not isinstance(rm, M.Requests):
                unmet += 1
                continue
            events.extend(M.event_from_msg(n, t, e) for e in rm.events)
            faults.extend(M.fault_from_msg(n, f) for f in rm.faults)
            unmet += rm.unmet
        report = CycleReport(
            cycle=n,
            t=t,
            readings=dict(readings),
            auctions=dict(sorted(awards.items())),
            events=tuple(events),
            applied=dict(applied),
            rejected=tuple(rejected),
            faults=tuple(faults),
            missed=dict(missed),
        )
        self.reports.append(report)
        if self.on_cycle is not None:
            self.on_cycle(report)
        cyc = self.layout.cycle
        reason = None
        if cyc.until_goals_met and unmet == 0 and self.layout.behavior_hosts:
            reason = "all goals met"
        elif cyc.max_cycles is not None and n + 1 >= cyc.max_cycles:
            reason = f"cycle limit {cyc.max_cycles} reached"
        if reason is not None:
            stop = M.Stop(v=M.PROTOCOL_VERSION, host=self.name, cycle=n, reason=reason)
            self._send(stop)
            self._stop = stop
