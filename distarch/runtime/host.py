"""One host of a deployment: its share of the cycle, over a :class:`Transport`.

A host may run any of four roles, as its deployment entry says:

* behavior host: a :class:`~distarch.goals.GoalSet` (goals, requests, act);
* mutex host: :class:`~distarch.auction.MutexAuction` s (maxima, award);
* device host: a :class:`DeviceSet` whose actuators it gates and drives;
* clock: opens each cycle (one host in the deployment; the simulator by default),
  schedules people's goal changes, keeps the record and stops the run.

Messages per cycle ``n`` (one per host and phase, batched; see ``keys.py``)::

    clock        --tick(n, t, readings, goal changes)-->  everyone
    device hosts --sense(n, readings)--->    behavior hosts      (device hosts but the clock)
    behavior     --requests(n)---------->    mutex hosts (and the clock, for the record)
    mutex hosts  --maxima(n)------------>    other mutex hosts   (only if there are several)
    mutex hosts  --scoring(n)----------->    behavior hosts      (only for custom activations)
    behavior     --scores(n)------------>    mutex hosts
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
import secrets
import time
from collections import Counter as Tally
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from distarch.activation import maxima_of
from distarch.auction import AuctionResult, MutexAuction, Request
from distarch.behavior import Snapshot
from distarch.commands import Command, Rejection, gate, select_offered
from distarch.engine import ActMode, MaximaMode
from distarch.errors import ConfigError, DistarchError
from distarch.goals import BehaviorFault, Goal, GoalEvent, GoalEventKind, GoalSet

from . import keys
from . import messages as M
from .layout import CycleMode, DeviceSet, Layout
from .transport import Transport

__all__ = ["CycleReport", "GoalBuilder", "Host", "HostFailure", "HostParts", "HostStatistics"]

log = logging.getLogger("distarch.host")

#: Builds a goal from a deployment file's goal entry (a ``GoalSpec`` as a dict).
GoalBuilder = Callable[[Mapping[str, Any]], Goal]

#: Goals added while running are ranked after every goal of the file.
ADDED_POSITION_BASE = 1_000_000

_T = TypeVar("_T", bound=M._Base)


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
    """Commands applied by the clock host's own actuators."""
    applied_elsewhere: Mapping[str, str]
    """Mutex -> behavior whose command another device host applied."""
    rejected: tuple[Rejection, ...]
    faults: tuple[BehaviorFault, ...]
    missed: Mapping[str, tuple[str, ...]]
    """Realtime: phase -> hosts left out of this cycle."""
    tick_wall: float
    """``time.monotonic()`` on the clock host when the tick was sent."""
    members: tuple[str, ...] = ()
    """The hosts taking part in this cycle."""
    joined: tuple[str, ...] = ()
    """Hosts admitted at this cycle's start (restarted, or back after being gone)."""
    gone: tuple[str, ...] = ()
    """Hosts declared gone at the end of the previous cycle (token gone, or silent)."""

    @property
    def owners(self) -> dict[str, str]:
        """Mutex -> the behavior whose command was applied this cycle."""
        out = dict(self.applied_elsewhere)
        out.update({m: c.behavior for m, c in self.applied.items()})
        return dict(sorted(out.items()))


@dataclass(frozen=True)
class HostStatistics:
    """Counts since the host started (an immutable snapshot)."""

    cycles: int
    rejected_messages: Mapping[str, int]
    stale_messages: int
    missed: Mapping[str, int]
    rejected_commands: int
    faults: int
    safe_states: int = 0
    """Realtime device hosts: actuators sent to their safe state by the watchdog."""


@dataclass
class _Inbox:
    """Messages of one kind, by cycle and sender; wakes waiters when one arrives."""

    by_cycle: dict[int, dict[str, M.Message]] = field(default_factory=dict)
    changed: asyncio.Event = field(default_factory=asyncio.Event)


@dataclass
class _Cycle:
    """The state of one cycle on this host, phase to phase."""

    n: int
    t: float
    start: float
    tick: M.Tick
    readings: dict[str, object] = field(default_factory=dict)
    missed: dict[str, tuple[str, ...]] = field(default_factory=dict)
    requests: dict[str, M.Requests] = field(default_factory=dict)
    winners: dict[str, str | None] = field(default_factory=dict)
    auctions: dict[str, AuctionResult] = field(default_factory=dict)
    applied: dict[str, Command] = field(default_factory=dict)
    rejected: list[Rejection] = field(default_factory=list)
    applied_elsewhere: dict[str, str] = field(default_factory=dict)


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
    ) -> None:
        if parts.name not in layout.hosts:
            raise HostFailure(f"host {parts.name!r} is not in deployment {layout.deployment!r}")
        self.layout = layout
        self.parts = parts
        self.name = parts.name
        self.transport = transport
        self.on_cycle = on_cycle
        self.goal_builder = goal_builder
        self.auctions = {m: MutexAuction(m) for m in parts.auctions}
        self.is_clock = layout.clock == self.name
        self.reports: deque[CycleReport] = deque(maxlen=keep_reports)
        """The clock's reports of the last cycles, oldest first."""
        self.goals_met: list[GoalEvent] = []
        """The clock: every goal-met event of the run (user goals and sub-goals)."""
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
        # Clock only: people's goal changes waiting for their cycle, goal states.
        self._changes: list[M.GoalChange] = []
        self._added = 0
        self._next_cycle = 0
        self._tick_sent = -1  # the last cycle whose tick went out
        self._goal_states: dict[str, M.GoalState] = {}
        self._manual = manual
        self._permits: asyncio.Semaphore | None = asyncio.Semaphore(0) if manual else None
        self._report_waiters: dict[int, asyncio.Future[CycleReport]] = {}
        self._subscribed = frozenset(self._kinds())
        self._keys: dict[str, str] = {}  # kind -> this host's key for it
        # Membership: this process's epoch, the hosts whose tokens went, the members
        # of the cycle under way (from its tick), and (clock) misses in a row.
        self.epoch = secrets.randbits(62)
        self._dead: set[str] = set()
        self._dead_since: dict[str, float] = {}
        self._all_gone: asyncio.Event | None = None
        self._members: dict[str, int] = {}
        self._hello_epoch: dict[str, int] = {}
        self._miss_run: Tally[str] = Tally()
        self._last_unmet: dict[str, int] = {}
        self._hello_sent: dict[str, float] = {}
        self._newest_tick = -1
        self._last_applied: dict[str, float] = {}
        self._safe: set[str] = set()
        self._expired = 0
        self._gone_epoch: dict[str, int] = {}
        self._pending_membership: tuple[list[str], list[str]] = ([], [])
        self._started = False
        self.faults: list[tuple[int, str, str]] = []
        """(cycle, host, what): hosts declared gone or admitted (clock), and others."""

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
            self._expired,
        )

    @property
    def user_goals(self) -> frozenset[str]:
        """Clock: the user goals the behavior hosts have reported (not sub-goals)."""
        return frozenset(self._goal_states)

    # -- stepping (manual clock) -----------------------------------------------------
    def permit(self, cycles: int = 1) -> None:
        """Manual clock: allow ``cycles`` more cycles to start."""
        if self._permits is None:
            raise HostFailure(f"host {self.name}: permit() needs a manual clock")
        for _ in range(cycles):
            self._permits.release()

    async def wait_report(self, cycle: int) -> CycleReport:
        """Clock: the report of ``cycle``, once that cycle is over."""
        for r in reversed(self.reports):
            if r.cycle == cycle:
                return r
        fut = self._report_waiters.get(cycle)
        if fut is None:
            fut = asyncio.get_running_loop().create_future()
            self._report_waiters[cycle] = fut
        return await fut

    def stop(self, reason: str = "stopped", cycle: int | None = None) -> None:
        """Clock: end the run after the current cycle (every host stops)."""
        if not self.is_clock:
            raise HostFailure(f"host {self.name}: only the clock stops a run")
        msg = M.Stop(
            **self._head(),
            cycle=self._next_cycle if cycle is None else cycle,
            reason=reason,
        )
        self._send(msg)
        self._stopped(msg)

    # -- receiving -------------------------------------------------------------------
    def _on_message(self, key: str, payload: bytes) -> None:
        try:
            msg = M.decode(payload)
        except M.MessageError as e:
            self._reject(e.kind, f"{key}: {e}")
            return
        self._accept(msg, key)

    def _accept(self, msg: M.Message, key: str) -> None:
        """File a decoded message (from the network, or from this host itself)."""
        if isinstance(msg, M.Control):
            if self.is_clock:
                self._on_control(msg)
            return
        if isinstance(msg, M.Reply):
            return  # for operators
        if msg.host not in self.layout.hosts:
            self._reject("stranger", f"{key}: message from unknown host {msg.host!r}")
            return
        if isinstance(msg, M.Hello):
            self._heard[msg.host] = set(msg.heard)
            if msg.host in self._dead and msg.epoch != self._gone_epoch.get(msg.host):
                # A hello of a live epoch is proof of life, whatever liveliness said
                # (a token that went on a stale link may not be announced again).
                self._dead.discard(msg.host)
                self._dead_since.pop(msg.host, None)
            self._hello_epoch[msg.host] = msg.epoch
            if self._hello_changed is not None:
                self._hello_changed.set()
            if msg.host != self.name and self.name not in msg.heard and self._started:
                self._answer_hello(msg.host)
            return
        if isinstance(msg, M.Stop):
            if msg.host == self.layout.clock:
                self._stopped(msg)
            return
        if msg.cycle <= self._floor:
            self._stale += 1
            return
        if isinstance(msg, M.Scoring | M.Scores) and msg.to != self.name:
            return
        if isinstance(msg, M.Tick):
            if msg.host != self.layout.clock:
                self._reject("not_clock", f"{key}: tick from {msg.host!r}")
                return
            self._newest_tick = max(self._newest_tick, msg.cycle)
        box = self._inbox.setdefault(msg.kind, _Inbox())
        senders = box.by_cycle.setdefault(msg.cycle, {})
        old = senders.get(msg.host)
        if old is not None and old.epoch == msg.epoch:
            self._reject("duplicate", f"{key}: second {msg.kind} of cycle {msg.cycle}")
            return
        if old is not None:
            # Two epochs of one host for one cycle: keep the member's, drop the other.
            if self._members.get(msg.host) == old.epoch:
                self._reject("epoch", f"{key}: {msg.kind} of cycle {msg.cycle}, old epoch")
                return
            self._reject("epoch", f"{key}: {old.kind} of cycle {msg.cycle}, old epoch")
        senders[msg.host] = msg  # a restarted host's (new epoch) replaces its old one
        box.changed.set()

    def _answer_hello(self, host: str) -> None:
        """Tell a (re)joining host we are here: our hello, at most every 50 ms each."""
        now = time.monotonic()
        if now - self._hello_sent.get(host, 0.0) < 0.05:
            return
        self._hello_sent[host] = now
        heard = sorted(h for h in self._heard if h in self.layout.hosts)
        self._send(M.Hello(**self._head(), heard=heard))

    def _on_liveliness(self, key: str, alive: bool) -> None:
        """A host's token appeared (it is up) or went (its process or link died)."""
        try:
            host = keys.parse(key).host
        except keys.InvalidKeyExprError:
            return
        if host not in self.layout.hosts or host == self.name:
            return
        if alive:
            self._dead.discard(host)
            self._dead_since.pop(host, None)
            return
        self._dead.add(host)
        self._dead_since.setdefault(host, time.monotonic())
        # The clock speaks for the deployment (it declares members gone); another
        # host warns only of the clock. At a run's end the hosts leave in any order,
        # and one may see another go before the clock's stop reaches it.
        if self._stop is None and (self.is_clock or host == self.layout.clock):
            log.warning("host %s: host %s is gone (its liveliness token went)", self.name, host)
        else:
            log.debug("host %s: host %s is gone (its liveliness token went)", self.name, host)
        if self._all_gone is not None and self._dead >= set(self.layout.hosts) - {self.name}:
            self._all_gone.set()
        for box in self._inbox.values():
            box.changed.set()  # stop waiting for it
        if self._hello_changed is not None:
            self._hello_changed.set()
        if host == self.layout.clock and self.parts.devices is not None:
            self._all_safe("the clock is gone")

    def _stopped(self, msg: M.Stop) -> None:
        self._stop = msg
        for box in self._inbox.values():
            box.changed.set()
        if self._permits is not None:
            self._permits.release()
        for fut in self._report_waiters.values():
            if not fut.done():
                fut.set_exception(HostFailure(f"run stopped: {msg.reason}"))

    def _bad_reading(self, device: str, error: M.MessageError) -> None:
        """A reading this host cannot decode: left out of the snapshot, counted."""
        self._reject(error.kind, str(error))

    def _reject(self, kind: str, detail: str) -> None:
        self._rejected[kind] += 1
        if self._rejected[kind] == 1:
            log.warning("host %s: rejected a message (%s): %s", self.name, kind, detail)

    # -- people's goal changes (clock) -----------------------------------------------
    def _reply(self, ctl: M.Control, ok: bool, detail: str, cycle: int | None = None) -> None:
        goals = sorted(self._goal_states.values(), key=lambda g: g.goal) if ctl.op == "list" else []
        self._send(
            M.Reply(
                **self._head(),
                request=ctl.request,
                ok=ok,
                detail=detail,
                cycle=cycle,
                goals=goals,
            )
        )

    def _on_control(self, ctl: M.Control) -> None:
        """Check a person's request and schedule it at a cycle boundary."""
        if ctl.op == "list":
            self._reply(ctl, True, f"{len(self._goal_states)} goals", self._next_cycle)
            return
        change = ctl.change
        if change is None or change.op != ctl.op:
            self._reply(ctl, False, f"{ctl.op} needs a matching change")
            return
        host = change.host or (
            self.layout.behavior_hosts[0] if self.layout.behavior_hosts else None
        )
        if host is None or host not in self.layout.behavior_hosts:
            self._reply(ctl, False, f"host {host!r} is not a behavior host of this deployment")
            return
        cycle = max(change.cycle if change.cycle is not None else 0, self._next_cycle)
        if change.cycle is not None and change.cycle < self._next_cycle:
            self._reply(ctl, False, f"cycle {change.cycle} has already started")
            return
        if ctl.op == "add":
            if change.spec is None:
                self._reply(ctl, False, "add needs a goal spec")
                return
            known = self._goal_states.get(change.goal)
            if known is not None and known.state not in ("removed", "removing"):
                self._reply(ctl, False, f"goal {change.goal!r} exists already")
                return
            if self.goal_builder is not None:
                try:
                    self.goal_builder(change.spec)
                except (DistarchError, TypeError, ValueError) as e:
                    self._reply(ctl, False, f"bad goal: {e}")
                    return
            self._added += 1
            change = change.model_copy(
                update={"host": host, "cycle": cycle, "position": ADDED_POSITION_BASE + self._added}
            )
        else:
            state = self._goal_states.get(change.goal)
            if state is None or state.state in ("removed", "removing"):
                self._reply(ctl, False, f"no goal {change.goal!r}")
                return
            change = change.model_copy(update={"host": state.host, "cycle": cycle})
        self._changes.append(change)
        self._goal_states[change.goal] = M.GoalState(
            goal=change.goal,
            host=change.host,
            state="scheduled" if ctl.op == "add" else "removing",
            cycle=cycle,
        )
        self._reply(ctl, True, f"{ctl.op} {change.goal} at cycle {cycle}", cycle)

    def _apply_changes(self, tick: M.Tick) -> None:
        """Behavior hosts: the changes of this cycle that are ours join now."""
        gs = self.parts.goals
        if gs is None:
            return
        for ch in tick.changes:
            if ch.host != self.name:
                continue
            try:
                if ch.op == "add":
                    if self.goal_builder is None or ch.spec is None:
                        raise ConfigError("this host cannot build goals from specs")
                    gs.add_goal(
                        self.goal_builder(ch.spec),
                        position=ch.position,
                        join_cycle=tick.cycle,
                    )
                else:
                    gs.remove_goal(ch.goal)
            except (DistarchError, TypeError, ValueError) as e:
                log.warning("host %s: goal change %s %s failed: %s", self.name, ch.op, ch.goal, e)

    # -- waiting ---------------------------------------------------------------------
    async def _gather(
        self, kind: str, cycle: int, senders: Iterable[str], deadline: float | None
    ) -> tuple[dict[str, M.Message], tuple[str, ...]]:
        """Wait for ``kind`` messages of ``cycle`` from every one of ``senders``.

        ``deadline`` (a ``time.monotonic()`` instant) bounds the wait in realtime
        mode; in lockstep, the phase timeout does and its expiry fails the run.
        Returns the messages and the senders that missed.
        """
        members = self._members
        want = {h for h in senders if not members or h in members}
        box = self._inbox.setdefault(kind, _Inbox())
        lockstep = self.layout.cycle.mode is CycleMode.LOCKSTEP
        limit = time.monotonic() + self.layout.cycle.phase_timeout if lockstep else deadline
        while True:
            self._check_clock()
            have = self._current(box, cycle, members)
            if (want - self._dead) <= have.keys() or self._stop is not None:
                break
            box.changed.clear()
            remaining = None if limit is None else limit - time.monotonic()
            if remaining is not None and remaining <= 0:
                break
            await _wait(box.changed, remaining)
        have = self._current(box, cycle, members)
        missing = tuple(sorted(want - have.keys()))
        if missing and self._stop is None:
            # Lockstep: a host silent for a whole phase timeout (or whose token went)
            # is left out like a late one in realtime; the clock then declares it gone.
            for h in missing:
                self._missed[f"{kind}:{h}"] += 1
            if lockstep:
                log.warning(
                    "host %s: no %s of cycle %d from %s (%s)",
                    self.name,
                    kind,
                    cycle,
                    ", ".join(missing),
                    "gone" if set(missing) <= self._dead else "timed out",
                )
        return {h: m for h, m in have.items() if h in want}, missing

    def _current(self, box: _Inbox, cycle: int, members: Mapping[str, int]) -> dict[str, M.Message]:
        """The messages of ``cycle`` from members of their current epoch."""
        have = box.by_cycle.get(cycle, {})
        if not members:
            return have
        return {h: m for h, m in have.items() if members.get(h) == m.epoch}

    def _check_clock(self) -> None:
        """Fail once the clock has been gone for a phase timeout.

        Not at once: a host that was itself frozen, or cut off, sees every other
        token go when its links expire, and the clock's comes back when the links do.
        """
        since = self._dead_since.get(self.layout.clock)
        if self.is_clock or since is None:
            return
        if time.monotonic() - since > self.layout.cycle.phase_timeout:
            raise HostFailure(f"host {self.name}: the clock host {self.layout.clock!r} is gone")

    async def _collect(
        self, cyc: _Cycle, kind: str, senders: Iterable[str], stage: int, cls: type[_T]
    ) -> list[tuple[str, _T]]:
        """:meth:`_gather`, recording misses in the cycle; messages in sender order."""
        got, miss = await self._gather(kind, cyc.n, senders, self._deadline(cyc.start, stage))
        if miss:
            cyc.missed[kind] = miss
        out: list[tuple[str, _T]] = []
        for h in sorted(got):
            msg = got[h]
            assert isinstance(msg, cls)
            out.append((h, msg))
        return out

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

    # -- sending ---------------------------------------------------------------------
    def _send(self, msg: M.Message | M.Wire) -> None:
        """Publish ``msg`` to the other hosts, and hand it to this host directly if it
        takes that kind (no decode, no loop hop for its own messages).

        ``msg`` is a model, or the plain data of one (:data:`~.messages.Wire`, what
        the hot per-cycle messages are built as); a host's own plain-data message is
        validated into its model before it files it, like any received one.
        """
        kind = msg["kind"] if isinstance(msg, dict) else msg.kind
        key = self._keys.get(kind)
        if key is None:
            key = self._keys[kind] = keys.key(self.layout.deployment, kind, self.name)
        self.transport.publish(key, M.encode(msg), local=False)
        if kind in self._subscribed:
            self._accept(M.validate(msg) if isinstance(msg, dict) else msg, key)

    def _head(self) -> dict[str, Any]:
        """The fields every message of this host starts with: version, sender, epoch."""
        return {"v": M.PROTOCOL_VERSION, "host": self.name, "epoch": self.epoch}

    def _kinds(self) -> list[str]:
        """The message kinds this host's roles need (it subscribes to those only)."""
        kinds = {"hello", "stop", "tick"}
        offered = self._offered
        if self.parts.goals is not None:
            kinds |= {"sense", "scoring"} if offered else {"sense", "awards", "scoring"}
        if self.auctions:
            kinds |= {"requests", "scores"}
        if self.parts.devices is not None:
            kinds |= {"awards", "requests"} if offered else {"awards", "commands"}
        if self.is_clock:
            kinds |= {"requests", "auctions", "done", "control"}
            if not offered:
                kinds.add("awards")
        return sorted(kinds)

    # -- start-up and membership ----------------------------------------------------
    async def _startup(self) -> int:
        """Hello exchange; returns the first cycle this host takes part in.

        Hearing a host's hello means its subscribers were declared before it (a
        session's declarations travel in order), so publications to it are not
        lost. At the start the clock waits until every host reports having heard
        its whole audience (:meth:`Layout.audience`): behavior hosts need not hear
        each other, so they may all connect to one listening host only. A host
        that joins later (restarted, or declared gone and back) keeps saying hello
        until a tick lists it, with this epoch, among the members.
        """
        self._hello_changed = asyncio.Event()
        everyone = set(self.layout.hosts)
        deadline = time.monotonic() + self.layout.cycle.startup_timeout
        delay = 0.01
        while self._stop is None:
            heard = sorted(h for h in self._heard if h in everyone)
            self._send(M.Hello(**self._head(), heard=heard))
            if self.is_clock and all(
                self.layout.audience(h) <= self._heard.get(h, set()) for h in everyone
            ):
                self._members = {h: self._hello_epoch[h] for h in self.layout.hosts}
                self._members[self.name] = self.epoch
                return 0
            if not self.is_clock:
                first = self._admitted()
                if first is not None:
                    return first
                self._check_clock()
            if time.monotonic() > deadline:
                silent = sorted(everyone - self._heard.keys())
                deaf = sorted(
                    f"{h} (not {', '.join(sorted(self.layout.audience(h) - self._heard[h]))})"
                    for h in self._heard
                    if not self.layout.audience(h) <= self._heard[h]
                )
                raise HostFailure(
                    f"host {self.name}: start-up timed out after"
                    f" {self.layout.cycle.startup_timeout} s; not heard from:"
                    f" {', '.join(silent) or 'none'}; hosts that do not hear their audience:"
                    f" {', '.join(deaf) or 'none'}. Check the Zenoh listen/connect endpoints"
                )
            self._hello_changed.clear()
            await _wait(self._hello_changed, delay)
            delay = min(delay * 2, 0.2)
        return 0

    def _admitted(self) -> int | None:
        """The first received tick that lists this host (this epoch) as a member."""
        box = self._inbox.get("tick")
        if not box:
            return None
        for c in sorted(box.by_cycle):
            tick = box.by_cycle[c].get(self.layout.clock)
            if isinstance(tick, M.Tick) and tick.members.get(self.name) == self.epoch:
                for old in [x for x in box.by_cycle if x < c]:
                    del box.by_cycle[old]
                return c
        return None

    def _all_safe(self, why: str) -> None:
        """Every actuator of this host to its safe state (no owner, or no clock)."""
        devices = self.parts.devices
        if devices is None:
            return
        for m in self.layout.device_hosts.get(self.name, ()):
            devices.idle(m)
            self._safe.add(m)
        log.warning("host %s: actuators to their safe state: %s", self.name, why)

    async def _watchdog(self) -> None:
        """Realtime device hosts: an actuator whose commands stop arriving (no owner,
        a dead behavior host, a stalled cycle) goes to its safe state."""
        devices = self.parts.devices
        settings = self.layout.cycle
        if devices is None or settings.mode is not CycleMode.REALTIME:
            return
        max_age = settings.command_max_age or 2 * settings.period
        guarded = self.layout.device_hosts.get(self.name, ())
        while self._stop is None:
            await asyncio.sleep(max_age / 4)
            now = time.monotonic()
            for m in guarded:
                if m not in self._safe and now - self._last_applied.get(m, now) > max_age:
                    devices.idle(m)
                    self._safe.add(m)
                    self._expired += 1
                    log.warning(
                        "host %s: no command for %s in %.3f s: safe state", self.name, m, max_age
                    )

    def _membership(self, cyc: _Cycle) -> tuple[list[str], list[str]]:
        """Clock, at the end of a cycle: who is gone and who joins for the next one."""
        lay = self.layout
        limit = 1 if lay.cycle.mode is CycleMode.LOCKSTEP else lay.cycle.max_missed
        missed_now = {h for hs in cyc.missed.values() for h in hs}
        for h in self._members:
            self._miss_run[h] = self._miss_run[h] + 1 if h in missed_now else 0
        gone = sorted(
            h
            for h in self._members
            if h != self.name and (h in self._dead or self._miss_run[h] >= limit)
        )
        for h in gone:
            self._gone_epoch[h] = self._members.pop(h)
            self._miss_run[h] = 0
            self.faults.append((cyc.n, h, "gone"))
            log.warning("clock: host %s declared gone at cycle %d", h, cyc.n)
        joined: list[str] = []
        for h in lay.hosts:
            epoch = self._hello_epoch.get(h)
            if h in self._members or h in self._dead or epoch is None:
                continue
            if epoch == self._gone_epoch.get(h):
                continue  # still the process that was declared gone: it must rejoin anew
            audience = lay.audience(h) & (set(self._members) | {h})
            if audience <= self._heard.get(h, set()):
                self._members[h] = epoch
                joined.append(h)
                self.faults.append((cyc.n + 1, h, "joined"))
                log.warning("clock: host %s joins at cycle %d", h, cyc.n + 1)
        return joined, gone

    async def _see_others_off(self, timeout: float = 3.0) -> None:
        """Clock, after the stop: wait (a little) until the other hosts have left, so
        that closing this session cannot lose the stop message still on its way."""
        others = set(self.layout.hosts) - {self.name}
        if others <= self._dead:
            return
        self._all_gone = asyncio.Event()
        await _wait(self._all_gone, timeout)

    # -- the run ---------------------------------------------------------------------
    async def run(self) -> HostStatistics:
        """Take part in cycles until the clock's stop; returns this host's statistics."""
        dep = self.layout.deployment
        subs = [
            self.transport.subscribe(keys.of_kind(dep, kind), self._on_message)
            for kind in self._kinds()
        ]
        watch = self.transport.watch_liveliness(keys.host_tokens(dep), self._on_liveliness)
        token = self.transport.declare_token(keys.host_token(dep, self.name))
        watchdog: asyncio.Task[None] | None = None
        try:
            cycle: int | None = await self._startup()
            self._started = True
            self._t0 = time.monotonic()
            watchdog = asyncio.create_task(self._watchdog())
            while self._stop is None and cycle is not None:
                if not self.is_clock:
                    cycle = await self._wait_tick(cycle)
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
                    self.epoch = secrets.randbits(62)
                    self._started = False
                    self.faults.append((cycle, self.name, "rejoining"))
                    log.warning("host %s: not a member any more; rejoining", self.name)
                    cycle = await self._startup()
                    self._started = True
            if self.is_clock:
                await self._see_others_off()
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

    async def _wait_tick(self, n: int) -> int | None:
        """Non-clock hosts: the cycle to run next, from the ticks received.

        Lockstep runs every cycle; realtime skips to the newest tick when this host
        fell behind (the skipped cycles are counted as missed).
        """
        box = self._inbox.setdefault("tick", _Inbox())
        lockstep = self.layout.cycle.mode is CycleMode.LOCKSTEP
        # A manually stepped deployment may idle between cycles as long as it likes;
        # otherwise the clock may itself wait a phase timeout for a silent host.
        limit = (
            None
            if self._manual_deployment
            else time.monotonic() + 3 * self.layout.cycle.phase_timeout
        )
        while self._stop is None:
            self._check_clock()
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
            remaining = None if limit is None else limit - time.monotonic()
            if remaining is not None and remaining <= 0:
                raise HostFailure(
                    f"host {self.name}: no tick from clock {self.layout.clock!r} for"
                    f" {3 * self.layout.cycle.phase_timeout} s (after cycle {n - 1})"
                )
            if self.layout.clock in self._dead:  # wake up to see whether it is back
                remaining = 0.25 if remaining is None else min(remaining, 0.25)
            await _wait(box.changed, remaining)
        return None

    @property
    def _manual_deployment(self) -> bool:
        return self.layout.cycle.manual

    def _dt(self) -> float:
        cyc = self.layout.cycle
        return cyc.step if cyc.mode is CycleMode.LOCKSTEP else cyc.period

    # -- one cycle -------------------------------------------------------------------
    async def _cycle(self, n: int) -> bool:
        """Take part in cycle ``n``; True if this host is no longer a member."""
        cyc = await self._open(n)
        if cyc is None:
            return False
        if not self.is_clock:
            members = dict(cyc.tick.members)
            if members.get(self.name) != self.epoch:
                self._floor = n
                return True
            self._members = members
        parts = self.parts
        self._apply_changes(cyc.tick)
        if parts.devices is not None and not self.is_clock:
            self._send(
                M.Sense(
                    **self._head(),
                    cycle=n,
                    readings=M.readings_to_wire(parts.devices.readings()),
                )
            )
        offered = self._offered
        if parts.goals is not None:
            await self._goals_and_requests(cyc, parts.goals)
        if self.auctions or self.is_clock or (offered and parts.devices is not None):
            for h, rm in await self._collect(
                cyc, "requests", self.layout.behavior_hosts, 0, M.Requests
            ):
                cyc.requests[h] = rm
        if self.auctions:
            await self._award(cyc)
        if offered:
            # Commands came with the requests: only a device host whose mutexes
            # auction elsewhere waits for awards, and behavior hosts go on to the next
            # tick at once.
            if parts.devices is not None and self._award_sources:
                for _, am in await self._collect(cyc, "awards", self._award_sources, 2, M.Awards):
                    cyc.winners.update(am.winners)
        elif parts.goals is not None or parts.devices is not None or self.is_clock:
            for _, am in await self._collect(cyc, "awards", self._mutex_hosts, 2, M.Awards):
                cyc.winners.update(am.winners)
        if parts.goals is not None and not offered:
            self._act(cyc, parts.goals)
        if parts.devices is not None:
            await self._drive(cyc, parts.devices)
        if self.is_clock:
            await self._close(cyc)
        self._floor = n
        members = cyc.tick.members
        for box in self._inbox.values():
            for old in [c for c in box.by_cycle if c <= n]:
                senders = box.by_cycle.pop(old)
                if old == n and members:
                    # Counted, never used: the cycle's messages of no member (of that
                    # epoch): an old epoch of a restarted host, a host left out.
                    for h, m in senders.items():
                        if members.get(h) != m.epoch:
                            self._reject("epoch", f"{m.kind} of cycle {n} from {h}: not a member")
        return False

    @property
    def _mutex_hosts(self) -> tuple[str, ...]:
        return tuple(h for h in self.layout.hosts if self.layout.mutex_hosts.get(h))

    @property
    def _offered(self) -> bool:
        """``act: with_requests``: commands travel with the requests."""
        return self.layout.cycle.act is ActMode.WITH_REQUESTS

    @property
    def _award_sources(self) -> tuple[str, ...]:
        """The other hosts whose auctions guard this host's actuators."""
        lay = self.layout
        where = lay.mutexes
        guarded = lay.device_hosts.get(self.name, ())
        return tuple(sorted({where[m] for m in guarded} - {self.name}))

    @property
    def _remote_guards(self) -> bool:
        """Whether another host drives an actuator of a mutex auctioned here."""
        return any(
            h != self.name and m in self.auctions
            for h, ms in self.layout.device_hosts.items()
            for m in ms
        )

    async def _open(self, n: int) -> _Cycle | None:
        """Phase 0: the clock paces and sends the tick; everyone takes it."""
        lay = self.layout
        if self.is_clock and self._tick_sent != n:
            if self._permits is not None:
                await self._permits.acquire()
                if self._stop is not None:
                    return None
            if lay.cycle.mode is CycleMode.REALTIME:
                delay = self._t0 + n * lay.cycle.period - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)
            self._send_tick(n)
        start = time.monotonic()
        ticks, _ = await self._gather("tick", n, [lay.clock], None)
        if self._stop is not None or lay.clock not in ticks:
            return None
        tick = ticks[lay.clock]
        assert isinstance(tick, M.Tick)
        return _Cycle(n, tick.t, start, tick)

    def _send_tick(self, n: int) -> None:
        """Clock: open cycle ``n`` (its time, this host's readings, members, changes)."""
        lay = self.layout
        t = n * (lay.cycle.period if lay.cycle.mode is CycleMode.REALTIME else lay.cycle.step)
        due = [c for c in self._changes if c.cycle == n]
        self._changes = [c for c in self._changes if c.cycle != n]
        self._next_cycle = n + 1
        joined, gone = self._pending_membership
        self._pending_membership = ([], [])
        own = self.parts.devices.readings() if self.parts.devices else {}
        self._tick_sent = n
        self._send(
            M.Tick(
                **self._head(),
                cycle=n,
                t=t,
                readings=M.readings_to_wire(own),
                changes=due,
                members=dict(self._members),
                joined=joined,
                gone=gone,
            )
        )

    async def _goals_and_requests(self, cyc: _Cycle, gs: GoalSet) -> None:
        """Phases 1-2: snapshot, goals, requests (and custom activations if asked)."""
        lay = self.layout
        cyc.readings.update(M.readings_from_wire(cyc.tick.readings, self._bad_reading))
        others = [h for h in lay.hosts if h in lay.device_hosts and h != lay.clock]
        if others:
            for _, s in await self._collect(cyc, "sense", others, 0, M.Sense):
                cyc.readings.update(M.readings_from_wire(s.readings, self._bad_reading))
        phase = gs.evaluate(Snapshot(cyc.n, cyc.t, cyc.readings))
        reqs = gs.requests(cyc.n)
        offers = gs.propose(cyc.n) if self._offered else ()
        self._send(
            M.requests_wire(
                host=self.name,
                epoch=self.epoch,
                cycle=cyc.n,
                requests=reqs,
                events=phase.events,
                faults=gs.faults(cyc.n),
                unmet=gs.unmet_user_goals(),
                goals=gs.user_goal_states(),
                commands=offers,
            )
        )
        custom = sorted({lay.mutexes[r.mutex] for r in reqs if r.custom_activation})
        if custom:
            await self._score(cyc, gs, custom)

    async def _score(self, cyc: _Cycle, gs: GoalSet, mutex_hosts: list[str]) -> None:
        """Phase 4 (part): custom activation levels, computed here with shared maxima."""
        for h, sm in await self._collect(cyc, "scoring", mutex_hosts, 1, M.Scoring):
            by_name = {(r.mutex, r.behavior): r for r in gs.requests_made(cyc.n)}
            scores = []
            for w in sm.wanted:
                req = by_name.get((w.mutex, w.behavior))
                value = (
                    None
                    if req is None
                    else gs.custom_activation(
                        cyc.n, req, M.counters_from_msg(w.counters), dict(w.maxima)
                    )
                )
                scores.append(M.Score(mutex=w.mutex, behavior=w.behavior, activation=value))
            self._send(
                M.Scores(
                    **self._head(),
                    cycle=cyc.n,
                    to=h,
                    scores=scores,
                )
            )

    async def _award(self, cyc: _Cycle) -> None:
        """Phases 3-4: the shared maxima, then every auction of this host."""
        lay = self.layout
        by_mutex: dict[str, list[Request]] = {m: [] for m in self.auctions}
        sender: dict[tuple[str, str], str] = {}
        for h in sorted(cyc.requests):
            for r in cyc.requests[h].requests:
                mutex = r["mutex"]
                if mutex in by_mutex:
                    by_mutex[mutex].append(M.request_from_msg(r))
                    sender[(mutex, r["behavior"])] = h
        if lay.maxima is MaximaMode.GLOBAL:
            # Every mutex host receives every behavior host's requests (each host sends
            # all of its requests, for every mutex, in one message), so each computes the
            # maxima over all requests of the cycle at all mutexes itself: the exchange
            # phase costs no message and no hop.
            shared = dict(
                sorted(
                    maxima_of(
                        r["distances"]
                        for h in sorted(cyc.requests)
                        for r in cyc.requests[h].requests
                    ).items()
                )
            )
            maxima = {m: dict(shared) for m in by_mutex}
        else:
            maxima = {
                m: dict(sorted(MutexAuction.local_maxima(rs).items())) for m, rs in by_mutex.items()
            }
        custom = await self._custom_scores(cyc, by_mutex, maxima, sender)
        results = []
        for m in sorted(self.auctions):
            kept = [
                r
                for r in by_mutex[m]
                if not r.custom_activation or custom.get((m, r.behavior)) is not None
            ]
            levels = {b: v for (mm, b), v in custom.items() if mm == m and v is not None}
            results.append(self.auctions[m].run(cyc.n, kept, maxima[m], levels))
        winners = {r.mutex: r.winner for r in results}
        if not self._offered or self._remote_guards:
            self._send(
                M.Awards(
                    **self._head(),
                    cycle=cyc.n,
                    winners=winners,
                )
            )
        if self._offered:
            cyc.winners.update(winners)
        if self.is_clock:
            cyc.auctions.update({r.mutex: r for r in results})
        else:
            self._send(
                {
                    "kind": "auctions",
                    **self._head(),
                    "cycle": cyc.n,
                    "results": [M.auction_wire(r) for r in results],
                }
            )

    async def _custom_scores(
        self,
        cyc: _Cycle,
        by_mutex: Mapping[str, list[Request]],
        maxima: Mapping[str, Mapping[str, float]],
        sender: Mapping[tuple[str, str], str],
    ) -> dict[tuple[str, str], float | None]:
        """Ask the hosts of behaviors with custom activations for their levels."""
        wanted: dict[str, list[M.ScoreRequest]] = {}
        for m in sorted(by_mutex):
            for r in by_mutex[m]:
                if r.custom_activation:
                    counters = self.auctions[m].counters_for(r, cyc.n)
                    wanted.setdefault(sender[(m, r.behavior)], []).append(
                        M.ScoreRequest(
                            mutex=m,
                            behavior=r.behavior,
                            counters=M.counters_to_msg(counters),
                            maxima=dict(maxima[m]),
                        )
                    )
        if not wanted:
            return {}
        for h, ws in wanted.items():
            self._send(
                M.Scoring(
                    **self._head(),
                    cycle=cyc.n,
                    to=h,
                    wanted=ws,
                )
            )
        out: dict[tuple[str, str], float | None] = {}
        for _, sc in await self._collect(cyc, "scores", sorted(wanted), 1, M.Scores):
            for s in sc.scores:
                out[(s.mutex, s.behavior)] = s.activation
        return out

    def _act(self, cyc: _Cycle, gs: GoalSet) -> None:
        """Phase 5 (behaviors): act with this cycle's awards, send the commands.

        A host that fell behind (a newer tick is here: it was frozen, or cut off)
        does not act on the old cycle's awards at all.
        """
        if self._newest_tick > cyc.n:
            self._missed["stale_awards"] += 1
            return
        cmds = gs.act(cyc.n, cyc.winners)
        self._send(
            M.commands_wire(
                host=self.name,
                epoch=self.epoch,
                cycle=cyc.n,
                commands=cmds,
                faults=gs.faults(cyc.n),
            )
        )

    async def _drive(self, cyc: _Cycle, devices: DeviceSet) -> None:
        """Phase 5 (devices): gate the commands by the awards, apply, advance."""
        guarded = self.layout.device_hosts.get(self.name, ())
        if self._newest_tick > cyc.n and not self.is_clock:
            self._all_safe(f"cycle {cyc.n} is over: no stale commands applied")
            return
        per_mutex: dict[str, list[Command]] = {}
        offered = self._offered
        if offered:
            batches = [rm.commands for _, rm in sorted(cyc.requests.items())]
        else:
            batches = [
                cm.commands
                for _, cm in await self._collect(
                    cyc, "commands", self.layout.behavior_hosts, 3, M.Commands
                )
            ]
        select = select_offered if offered else gate
        for batch in batches:
            for c in batch:
                mutex, via = c["mutex"], c["via"]
                if mutex not in guarded:
                    continue  # another device host's actuator
                if offered and via is not None and via != cyc.winners.get(mutex):
                    continue  # a loser's offer: dropped unread (select_offered would)
                try:
                    cmd = M.command_from_msg(cyc.n, c)
                except M.MessageError as e:
                    self._reject(e.kind, str(e))
                    continue
                per_mutex.setdefault(cmd.mutex, []).append(cmd)
        for m in sorted(guarded):
            chosen, rej = select(cyc.n, m, cyc.winners.get(m), per_mutex.get(m, []))
            cyc.rejected.extend(rej)
            if chosen is not None:
                cyc.applied[m] = chosen
                devices.apply(m, chosen.payload)
                self._last_applied[m] = time.monotonic()
                self._safe.discard(m)
            else:
                devices.idle(m)
        self._rejected_commands += len(cyc.rejected)
        if not self.is_clock:
            self._send(
                M.Done(
                    **self._head(),
                    cycle=cyc.n,
                    applied={m: c.behavior for m, c in cyc.applied.items()},
                    rejected=[
                        (r.command.mutex, r.command.behavior, r.reason.value) for r in cyc.rejected
                    ],
                )
            )
            devices.step(self._dt())

    async def _close(self, cyc: _Cycle) -> None:
        """Clock: wait for the other device hosts, report, advance, maybe stop."""
        lay = self.layout
        others = [h for h in lay.hosts if h in lay.device_hosts and h != self.name]
        if others:
            for _, dm in await self._collect(cyc, "done", others, 4, M.Done):
                cyc.applied_elsewhere.update(dm.applied)
        remote = [h for h in self._mutex_hosts if h != self.name]
        if remote:
            for _, au in await self._collect(cyc, "auctions", remote, 4, M.Auctions):
                for a in au.results:
                    cyc.auctions[a["mutex"]] = M.auction_from_item(a)
        events: list[GoalEvent] = []
        faults: list[BehaviorFault] = []
        unmet = 0
        for h in lay.behavior_hosts:
            rm = cyc.requests.get(h)
            if rm is None:
                # A host that missed the cycle, or is gone, keeps its goals open: a
                # run does not end because the host holding the last goal died.
                unmet += self._last_unmet.get(h, 1)
                continue
            self._last_unmet[h] = rm.unmet
            events.extend(M.event_from_msg(cyc.n, cyc.t, e) for e in rm.events)
            faults.extend(M.fault_from_msg(cyc.n, f) for f in rm.faults)
            unmet += rm.unmet
            for g, state in rm.goals.items():
                known = self._goal_states.get(g)
                if known is None or known.state != state:
                    self._goal_states[g] = M.GoalState(goal=g, host=h, state=state, cycle=cyc.n)
            for e in rm.events:
                if e.event is GoalEventKind.REMOVED:
                    self._goal_states[e.goal] = M.GoalState(
                        goal=e.goal, host=h, state="removed", cycle=cyc.n
                    )
        joined, gone = self._membership(cyc)
        self._pending_membership = (joined, gone)
        if self.parts.devices is not None:
            self.parts.devices.step(self._dt())
        settings = lay.cycle
        reason = None
        pending = any(c.op == "add" for c in self._changes)
        if settings.until_goals_met and unmet == 0 and lay.behavior_hosts and not pending:
            reason = "all goals met"
        elif settings.max_cycles is not None and cyc.n + 1 >= settings.max_cycles:
            reason = f"cycle limit {settings.max_cycles} reached"
        if (
            reason is None
            and self._stop is None
            and settings.mode is CycleMode.LOCKSTEP
            and self._permits is None
        ):
            # Lockstep: the next cycle needs nothing of this one's report, so its tick
            # goes out first and the report (and the record) is built while the other
            # hosts work on it: the record's cost is off the cycle's critical path.
            self._send_tick(cyc.n + 1)
        report = CycleReport(
            cycle=cyc.n,
            t=cyc.t,
            readings=dict(cyc.readings)
            or M.readings_from_wire(cyc.tick.readings, self._bad_reading),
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


async def _wait(event: asyncio.Event, timeout: float | None) -> None:
    """Wait for ``event`` at most ``timeout`` seconds, without a task per wait.

    ``asyncio.wait_for`` wraps the wait in a new task every call; on the cycle's hot
    path a timer handle that wakes the event is cheaper.
    """
    if timeout is None:
        await event.wait()
        return
    handle = asyncio.get_running_loop().call_later(timeout, event.set)
    try:
        await event.wait()
    finally:
        handle.cancel()
