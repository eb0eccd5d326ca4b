"""One host of a deployment: its share of the cycle, over a :class:`Transport`.

A host may run any of four roles, as its deployment entry says:

* behavior host: a :class:`~distarch.goals.GoalSet` (goals, requests, act);
* mutex host: :class:`~distarch.auction.MutexAuction` s (maxima, award);
* device host: a :class:`DeviceSet` whose actuators it gates and drives;
* clock: opens each cycle (one host in the deployment; the simulator by default),
  schedules people's goal changes, keeps the record and stops the run.

The messages of a cycle, who sends them to whom and in which act mode are the table
of :mod:`.protocol.kinds` (rendered in ``docs/protocol.md``); there is no maxima
message: every mutex host receives every request and takes the maxima itself.

The decisions are the protocol's pure objects, which take messages and the time and
return what to do: :mod:`.protocol.inbox` (what is filed, what refused as stale, of
an old epoch, a conflict), :mod:`.protocol.members` (members, gone, joined, rejoin
anew, proof of life), :mod:`.protocol.clock` (when a phase is complete, its
deadline, asking again, when a tick is due, the stop), :mod:`.protocol.resend`
(kept copies, "none" answers), :mod:`.protocol.device` (stale commands, the
watchdog). This class receives, publishes and waits until the instant they give.

In lockstep mode every wait is for all parties (a silent party past
``phase_timeout`` is left out, and the clock declares it gone); in realtime mode each
wait ends at a deadline, and a party that missed it is left out of that cycle and
counted. Decoding failures are counted by kind and logged once per kind; a message of
a past cycle is dropped and counted.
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
from typing import TYPE_CHECKING, Any, TypeVar, cast

from distarch.auction import AuctionResult
from distarch.behavior import Snapshot
from distarch.commands import Command, Rejection, gate, select_offered
from distarch.engine import ActMode
from distarch.errors import ConfigError, DistarchError
from distarch.goals import BehaviorFault, Goal, GoalEvent, GoalEventKind, GoalSet

from . import keys
from . import messages as M
from .layout import CycleMode, DeviceSet, Layout
from .protocol import kinds as K
from .protocol.behavior import acts_on, custom_hosts, scores
from .protocol.clock import (
    PhaseWait,
    TickWait,
    phase_deadline,
    step_of,
    stop_reason,
    tick_due,
    tick_time,
)
from .protocol.device import Watchdog, candidates, too_late
from .protocol.goalbook import GoalBook
from .protocol.inbox import AGAIN, Inbox
from .protocol.members import Membership, admitted, told_anew
from .protocol.mutex import Auctions
from .protocol.refusals import Refusals, Senders
from .protocol.resend import Answer, Resends, out_of
from .reports import CycleReport, HostParts, HostStatistics, Refusal
from .signing import SignatureError, Signer, Verifier
from .transport import Transport

if TYPE_CHECKING:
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

#: Builds a goal from a deployment file's goal entry (a ``GoalSpec`` as a dict).
GoalBuilder = Callable[[Mapping[str, Any]], Goal]


_T = TypeVar("_T", bound=M._Base)


class HostFailure(DistarchError):
    """The run cannot go on (a silent host in lockstep, a start-up that never completed)."""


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
        signer: Signer | None = None,
        verifier: Verifier | None = None,
        operators: Iterable[str] | None = None,
    ) -> None:
        if parts.name not in layout.hosts:
            raise HostFailure(f"host {parts.name!r} is not in deployment {layout.deployment!r}")
        self.layout = layout
        self.parts = parts
        self.name = parts.name
        self.transport = transport
        self.on_cycle = on_cycle
        self.goal_builder = goal_builder
        self._auctions = Auctions(parts.auctions, layout.maxima)
        self.auctions = self._auctions.houses
        """This host's auction houses, by mutex."""
        self.is_clock = layout.clock == self.name
        self.reports: deque[CycleReport] = deque(maxlen=keep_reports)
        """The clock's reports of the last cycles, oldest first."""
        self.goals_met: list[GoalEvent] = []
        """The clock: every goal-met event of the run (user goals and sub-goals)."""
        # What this host files and refuses (protocol.inbox), and a wake-up per kind.
        rt = layout.cycle.mode is CycleMode.REALTIME
        self._box = Inbox(min_cycle=layout.cycle.period / 2 if rt else 0.001)
        self._changed: dict[str, asyncio.Event] = {}
        self._signer = signer
        self._verifier = verifier
        self._senders = Senders(layout, self.name, operators)
        self._refusals = Refusals()
        self._again = 0
        self._waiting = ""  # what the host awaits now (for state())
        self._relabeled = 0
        # What this host sent lately, to send again when asked (a message lost on a
        # congested or cut link, see _on_resend): (kind, cycle) -> (key, payload).
        self._resends = Resends()
        self._hello_changed: asyncio.Event | None = None
        self._stop: M.Stop | None = None
        self._stale = 0
        self._missed: Tally[str] = Tally()
        self._rejected_commands = 0
        self._cycles = 0
        self._t0 = 0.0
        # Clock only: people's goal changes waiting for their cycle, goal states.
        self._book = GoalBook(layout.behavior_hosts, goal_builder)
        self._tick_sent = -1  # the last cycle whose tick went out
        self.stop_reason: str | None = None
        """Why the run ended (the clock's stop), once it has."""
        self.unmet_at_end: tuple[str, ...] = ()
        """Clock: the user goals not met when the run ended."""
        self._manual = manual
        self._permits: asyncio.Semaphore | None = asyncio.Semaphore(0) if manual else None
        self._report_waiters: dict[int, asyncio.Future[CycleReport]] = {}
        self._subscribed = frozenset(K.subscriptions(layout, self.name))
        # Whom this host waits for, per kind it collects: the kind's publishers.
        self._from: dict[str, tuple[str, ...]] = {
            k.value: K.publishers(layout, k) for k in self._subscribed
        }
        self._keys: dict[str, str] = {}  # kind -> this host's key for it
        # Membership: this process's epoch, the hosts whose tokens went, the members
        # of the cycle under way (from its tick), and (clock) misses in a row.
        self.epoch = secrets.randbits(62)
        if self.is_clock:
            self._box.clock_epoch = self.epoch
        self._mem = Membership(layout, self.name)
        self._all_gone: asyncio.Event | None = None
        self._hello_sent: dict[str, float] = {}
        self._watch = Watchdog.of(layout.cycle)
        self._expired = 0
        self._pending_membership: tuple[list[str], list[str], dict[str, int]] = ([], [], {})
        self._started = False
        self.faults: list[tuple[int, str, str]] = []
        """(cycle, host, what): hosts declared gone or admitted (clock), and others."""

    @classmethod
    def from_plan(cls, plan: Plan, name: str, transport: Transport, **kwargs: Any) -> Host:
        """Host ``name`` of a deployment: its parts built from the file (fresh objects),
        its goal builder, and its signing keys and operators (:mod:`.trust`)."""
        from .trust import host_trust

        signer, verifier, operators = host_trust(plan, name)
        spec = plan.host(name)
        parts = HostParts(name, plan.goal_set(name), tuple(spec.mutexes), plan.device_set(name))
        kwargs.setdefault("goal_builder", plan.goal_builder)
        return cls(
            plan.layout(),
            parts,
            transport,
            signer=signer,
            verifier=verifier,
            operators=operators,
            **kwargs,
        )

    def state(self) -> str:
        """What this host is doing, in one line (``distarch host`` logs it on SIGUSR1)."""
        box = self._box
        return (
            f"host {self.name}: epoch {self.epoch}, started {self._started},"
            f" waiting for {self._waiting or '-'}, newest tick {box.newest_tick},"
            f" floor {box.floor}, members {sorted(self._mem.members)},"
            f" dead {sorted(self._mem.dead)}, heard {sorted(self._mem.heard)},"
            f" stop {self._stop is not None},"
            f" rejected {dict(self._refusals.counts)}, asked {self._resends.asked},"
            f" resent {self._resends.resent}"
        )

    # -- statistics ------------------------------------------------------------------
    def statistics(self) -> HostStatistics:
        """Counts of cycles, rejected and stale messages, misses, rejected commands."""
        faults = self.parts.goals.fault_count if self.parts.goals else 0
        return HostStatistics(
            self._cycles,
            dict(self._refusals.counts),
            self._stale,
            dict(self._missed),
            self._rejected_commands,
            faults,
            self._expired,
            self._again,
            self._resends.resent,
            self._resends.asked,
            self._relabeled,
        )

    @property
    def user_goals(self) -> frozenset[str]:
        """Clock: the user goals the behavior hosts have reported (not sub-goals)."""
        return frozenset(self._book.states)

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
            cycle=self._book.next_cycle if cycle is None else cycle,
            reason=reason,
        )
        self._send(msg)
        self._stopped(msg)

    # -- receiving -------------------------------------------------------------------
    def _on_message(self, key: str, payload: bytes) -> None:
        """A payload from the network: the sender is the key's host, then the
        signature, then the message itself (its ``host`` must be the key's, and that
        host may send its ``kind``)."""
        host, refused = self._senders.of_key(key)
        if host is None:
            assert refused is not None
            self._reject(*refused)
            return
        if len(payload) > M.MAX_MESSAGE_BYTES:
            self._reject("size", f"{key}: {len(payload)} bytes", host)
            return
        body = payload
        if self._verifier is not None:
            try:
                body = self._verifier.open(host, key, payload)
            except SignatureError as e:
                self._reject("signature", f"{key}: {e}", host)
                return
        try:
            msg = M.decode(body)
        except M.MessageError as e:
            self._reject(e.kind, f"{key}: {e}", host)
            return
        kind = msg.kind
        wrong = self._senders.check(key, host, msg.host, kind)
        if wrong is not None:
            self._reject(wrong[0], wrong[1], host)
            return
        if self._senders.relabeled(key, kind, host):
            # The key's host sent it, under another kind's key (seen after a link came
            # back, a frozen host's): taken, the payload's kind is the message's.
            self._relabeled += 1
            if self._relabeled == 1:
                log.info("host %s: a %s message came on %s", self.name, kind, key)
        # Proof of life, whatever liveliness said (after a link came back, Zenoh may
        # not announce a token again); protocol.members says when it is not.
        mem = self._mem
        if host in mem.dead and mem.spoke(host, msg.epoch, time.monotonic()):
            log.info("host %s: host %s is back (a %s message came)", self.name, host, kind)
        self._accept(msg, len(payload), hash(body))

    def _accept(self, msg: M.Message, size: int = 0, digest: int = 0) -> None:
        """File a message whose sender was checked (from the network, or this host's own)."""
        if isinstance(msg, M.Control):
            if self.is_clock:
                self._on_control(msg)
            return
        if isinstance(msg, M.Reply):
            return  # for operators
        box = self._box
        if isinstance(msg, M.Hello):
            if msg.host == self.layout.clock and not self.is_clock:
                why = box.clock_heard(msg.epoch)
                if why is not None:
                    detail = f"hello of the clock with another epoch {msg.epoch}"
                    self._reject(why, detail, msg.host)
                    return
            self._mem.hello(msg.host, msg.epoch, msg.heard)
            if self._hello_changed is not None:
                self._hello_changed.set()
            if msg.host != self.name and self.name not in msg.heard and self._started:
                self._answer_hello(msg.host)
            return
        if isinstance(msg, M.Resend):
            self._on_resend(msg)
            return
        if isinstance(msg, M.Stop):
            if msg.host == self.layout.clock:
                if msg.epoch != box.clock_epoch:
                    self._reject("epoch", f"stop of epoch {msg.epoch}, not the clock's", msg.host)
                    return
                self._stopped(msg)
            return
        now = time.monotonic()
        if isinstance(msg, M.Scoring | M.Scores) and msg.to != self.name:
            return  # addressed to another host
        if isinstance(msg, M.Tick):
            why = box.check_tick(msg.epoch, msg.cycle, now)
            if why is not None:
                self._reject(why, f"tick of cycle {msg.cycle}, epoch {msg.epoch}", msg.host)
                return
        verdict = box.file(msg, size, digest, self._mem.members.get(msg.host))
        if verdict is not None:
            if verdict == "stale":
                if self._resends.was_asked(msg.kind, msg.cycle, msg.host):
                    self._again += 1  # a copy this host asked for, come after the fact
                else:
                    self._stale += 1
                return
            if verdict == AGAIN:
                self._again += 1
                return
            if verdict != "replaced":
                self._reject(verdict, f"{msg.kind} of cycle {msg.cycle} from {msg.host}", msg.host)
                return
            # Two epochs of one host for one cycle: the newer (a restarted host's) stays.
            self._reject("epoch", f"{msg.kind} of cycle {msg.cycle}, old epoch", msg.host)
        if isinstance(msg, M.Tick):
            box.tick_taken(msg.cycle, now)
            if not self._started and not self.is_clock:
                # Starting or rejoining: nothing of the cycles before the newest tick
                # will be needed (this host joins at that tick or a later one), and
                # kept they would fill the clock's allowance in this inbox.
                box.close(msg.cycle - 1)
        self._wake(msg.kind)

    def _wake(self, kind: str) -> None:
        ev = self._changed.get(kind)
        if ev is not None:
            ev.set()

    def _event(self, kind: str) -> asyncio.Event:
        ev = self._changed.get(kind)
        if ev is None:
            ev = self._changed[kind] = asyncio.Event()
        return ev

    def _wake_all(self) -> None:
        for ev in self._changed.values():
            ev.set()

    def _answer_hello(self, host: str) -> None:
        """Tell a (re)joining host we are here: our hello, at most every 50 ms each."""
        now = time.monotonic()
        if now - self._hello_sent.get(host, 0.0) < 0.05:
            return
        self._hello_sent[host] = now
        self._send(M.Hello(**self._head(), heard=self._mem.heard_by_me()))

    def _on_liveliness(self, key: str, alive: bool) -> None:
        """A host's token appeared (it is up) or went (its process or link died)."""
        try:
            host = keys.parse(key).host
        except keys.InvalidKeyExprError:
            return
        if alive:
            if self._mem.token_came(host):
                log.info("host %s: host %s is back (its liveliness token came)", self.name, host)
            return
        if not self._mem.token_went(host, time.monotonic()):
            return
        # The clock speaks for the deployment (it declares members gone); another
        # host warns only of the clock. At a run's end the hosts leave in any order,
        # and one may see another go before the clock's stop reaches it.
        if self._stop is None and (self.is_clock or host == self.layout.clock):
            log.warning("host %s: host %s is gone (its liveliness token went)", self.name, host)
        else:
            log.debug("host %s: host %s is gone (its liveliness token went)", self.name, host)
        if self._all_gone is not None and self._mem.all_others_gone():
            self._all_gone.set()
        self._wake_all()  # stop waiting for it
        if self._hello_changed is not None:
            self._hello_changed.set()
        if host == self.layout.clock and self.parts.devices is not None:
            self._all_safe("the clock is gone")

    def _stopped(self, msg: M.Stop) -> None:
        self._stop = msg
        self.stop_reason = msg.reason
        self._wake_all()
        if self._permits is not None:
            self._permits.release()
        for fut in self._report_waiters.values():
            if not fut.done():
                fut.set_exception(HostFailure(f"run stopped: {msg.reason}"))

    def _bad_reading(self, device: str, error: M.MessageError) -> None:
        """A reading this host cannot decode: left out of the snapshot, counted."""
        self._reject(error.kind, str(error))

    def _reject(self, kind: str, detail: str, sender: str = "?") -> None:
        """Count a refused message, log the first of each kind, and keep it for the
        record (the clock's own; other hosts send theirs with their next message to
        the clock)."""
        if self._refusals.refuse(kind, detail, sender):
            log.warning("host %s: rejected a message (%s): %s", self.name, kind, detail)

    def _take_refused(self) -> list[M.RefusalItem]:
        """The refusals since the last message to the clock, as its ``refused`` items."""
        return self._refusals.take()

    # -- people's goal changes (clock) -----------------------------------------------
    def _on_control(self, ctl: M.Control) -> None:
        """A person's request: checked and scheduled at a cycle boundary by the goal
        book, which also answers a request sent again with the same reply."""
        self._send(self._book.on_control(ctl, self._head()))

    def _restore(self, tick: M.Tick) -> None:
        """Behavior hosts, joining again: take on the goal state the clock knows."""
        gs = self.parts.goals
        state = tick.restore.get(self.name)
        if gs is None or state is None:
            return
        for ch in state.changes:
            has = ch.goal in gs.user_goals
            if (ch.op == "add") != has:  # an add not taken here yet, a remove not yet done
                self._apply_change(gs, ch, tick.cycle)
        gs.restore(state.met)

    def _apply_changes(self, tick: M.Tick) -> None:
        """Behavior hosts: the changes of this cycle that are ours join now."""
        gs = self.parts.goals
        if gs is None:
            return
        for ch in tick.changes:
            if ch.host == self.name:
                self._apply_change(gs, ch, tick.cycle)

    def _apply_change(self, gs: GoalSet, ch: M.GoalChange, cycle: int) -> None:
        try:
            if ch.op == "add":
                if self.goal_builder is None or ch.spec is None:
                    raise ConfigError("this host cannot build goals from specs")
                gs.add_goal(self.goal_builder(ch.spec), position=ch.position, join_cycle=cycle)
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
        members = self._mem.members
        dead = self._mem.dead
        want = {h for h in senders if not members or h in members}
        event = self._event(kind)
        lockstep = self.layout.cycle.mode is CycleMode.LOCKSTEP
        # When the phase is complete, whom to ask again (a message lost on the way: a
        # congested or cut link drops rather than blocks) and when it is over: the
        # protocol's decisions; this loop only waits for a message or that instant.
        wait = PhaseWait(self.layout.cycle, want, time.monotonic(), deadline)
        self._waiting = f"{kind} of cycle {cycle} from {sorted(want)}"
        none = self._resends.none_of(kind, cycle)
        while True:
            self._check_clock()
            have = self._current(kind, cycle, members)
            if wait.complete(have.keys(), dead, none) or self._stop is not None:
                break
            event.clear()
            poll = wait.poll(time.monotonic(), have.keys(), dead, none)
            if poll.ask:
                self._ask_again(kind, cycle, poll.ask)
            if poll.expired:
                break
            await _wait(event, poll.wake_in)
        have = self._current(kind, cycle, members)
        missing = wait.missing(have)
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
                    "gone" if set(missing) <= dead else "timed out",
                )
        return {h: m for h, m in have.items() if h in want}, missing

    def _current(self, kind: str, cycle: int, members: Mapping[str, int]) -> dict[str, M.Message]:
        """The messages of ``cycle`` from members of their current epoch."""
        have = cast(dict[str, M.Message], self._box.of(kind, cycle))
        if not members:
            return have
        return {h: m for h, m in have.items() if members.get(h) == m.epoch}

    def _check_clock(self) -> None:
        """Fail once the clock has been gone for a phase timeout.

        Not at once: a host that was itself frozen, or cut off, sees every other
        token go when its links expire, and the clock's comes back when the links do.
        """
        if self._mem.clock_lost(time.monotonic()):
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
        """Realtime: when the wait of ``stage`` ends (:func:`.clock.phase_deadline`)."""
        return phase_deadline(self.layout.cycle, start, stage)

    # -- sending ---------------------------------------------------------------------
    def _send(self, msg: M.Message | M.Wire) -> None:
        """Publish ``msg`` to the other hosts (signed, if signing is on), and hand it to
        this host directly if it takes that kind (no decode, no loop hop for its own
        messages). Per-cycle messages are kept a few cycles, to send again if asked.

        ``msg`` is a model, or the plain data of one (:data:`~.messages.Wire`, what
        the hot per-cycle messages are built as); a host's own plain-data message is
        validated into its model before it files it, like any received one.
        """
        kind = msg["kind"] if isinstance(msg, dict) else msg.kind
        key = self._keys.get(kind)
        if key is None:
            key = self._keys[kind] = keys.key(self.layout.deployment, kind, self.name)
        body = M.encode(msg)
        payload = body if self._signer is None else self._signer.sign(key, body)
        self.transport.publish(key, payload, local=False)
        cycle = msg.get("cycle") if isinstance(msg, dict) else getattr(msg, "cycle", None)
        if isinstance(cycle, int) and kind not in ("stop", "resend"):
            self._resends.keep(kind, cycle, key, payload)
        if kind in self._subscribed:
            own = M.validate(msg) if isinstance(msg, dict) else msg
            self._accept(own, len(payload), hash(body))

    def _on_resend(self, msg: M.Resend) -> None:
        """Another host lacks our ``msg.want`` of ``msg.cycle`` (or says it has none of
        its own): answered as :meth:`.resend.Resends.answer` decides."""
        if msg.none:
            self._resends.none_of(msg.want, msg.cycle).add(msg.host)
            self._wake(msg.want)
            return
        tick = None if self._started else self._box.of("tick", msg.cycle).get(self.layout.clock)
        reply = self._resends.answer(
            msg.want,
            msg.cycle,
            time.monotonic(),
            asked_me=self.name in msg.of,
            clock_stopped=self._stop is not None and self.is_clock,
            out=out_of(
                self._started,
                msg.cycle,
                self._box.floor,
                tick.members if isinstance(tick, M.Tick) else None,
                self.name,
                self.epoch,
            ),
        )
        if reply.answer is Answer.STOP:
            assert self._stop is not None
            self._send(self._stop)
        elif reply.answer is Answer.AGAIN:
            assert reply.copy is not None
            self.transport.publish(reply.copy[0], reply.copy[1], local=False)
        elif reply.answer is Answer.NONE:
            # Not in that cycle (starting or rejoining, and its tick leaves this epoch
            # out), or it is over here without such a message: say so, so the asker
            # does not wait it out in full.
            self._send(
                M.Resend(**self._head(), cycle=msg.cycle, want=msg.want, of=[msg.host], none=True)
            )

    def _ask_again(self, kind: str, cycle: int, senders: Iterable[str]) -> None:
        """Ask ``senders`` for their ``kind`` of ``cycle`` again (lost on the way)."""
        of = self._resends.ask(kind, cycle, senders)
        if of:
            self._send(M.Resend(**self._head(), cycle=cycle, want=cast(Any, kind), of=of))

    def _head(self) -> dict[str, Any]:
        """The fields every message of this host starts with: version, sender, epoch."""
        return {"v": M.PROTOCOL_VERSION, "host": self.name, "epoch": self.epoch}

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
        mem = self._mem
        deadline = time.monotonic() + self.layout.cycle.startup_timeout
        delay = 0.01
        self._waiting = "start-up (hellos)"
        while self._stop is None:
            self._send(M.Hello(**self._head(), heard=mem.heard_by_me()))
            if self.is_clock and mem.everyone_hears_their_audience():
                mem.first_members(self.epoch)
                return 0
            if not self.is_clock:
                first = self._admitted()
                if first is not None:
                    return first
                if self._told_anew():
                    self.epoch = secrets.randbits(62)
                    log.warning("host %s: declared gone; rejoining as a new epoch", self.name)
                    continue
                self._check_clock()
            if time.monotonic() > deadline:
                raise HostFailure(
                    f"host {self.name}: start-up timed out after"
                    f" {self.layout.cycle.startup_timeout} s; {mem.startup_problem()}."
                    " Check the Zenoh listen/connect endpoints"
                )
            self._hello_changed.clear()
            await _wait(self._hello_changed, delay)
            delay = min(delay * 2, 0.2)
        return 0

    def _told_anew(self) -> bool:
        """Whether the newest tick tells this host (this epoch) to rejoin anew."""
        box = self._box
        cycles = box.cycles("tick")
        tick = box.of("tick", cycles[-1]).get(self.layout.clock) if cycles else None
        return told_anew(tick.anew if isinstance(tick, M.Tick) else None, self.name, self.epoch)

    def _admitted(self) -> int | None:
        """The first received tick that lists this host (this epoch) as a member."""
        box = self._box
        clock = self.layout.clock
        ticks = [(c, box.of("tick", c).get(clock)) for c in box.cycles("tick")]
        first = admitted(
            ((c, t.members) for c, t in ticks if isinstance(t, M.Tick)), self.name, self.epoch
        )
        if first is not None:
            box.drop("tick", first)
        return first

    def _all_safe(self, why: str) -> None:
        """Every actuator of this host to its safe state (no owner, or no clock)."""
        devices = self.parts.devices
        if devices is None:
            return
        guarded = self.layout.device_hosts.get(self.name, ())
        for m in guarded:
            devices.idle(m)
        self._watch.made_safe(guarded)
        log.warning("host %s: actuators to their safe state: %s", self.name, why)

    async def _watchdog(self) -> None:
        """Realtime device hosts: an actuator whose commands stop arriving (no owner,
        a dead behavior host, a stalled cycle) goes to its safe state."""
        devices = self.parts.devices
        watch = self._watch
        if devices is None or not watch.runs(self.layout.cycle):
            return
        guarded = self.layout.device_hosts.get(self.name, ())
        while self._stop is None:
            await asyncio.sleep(watch.check_every)
            for m in watch.expired(time.monotonic(), guarded):
                devices.idle(m)
                self._expired += 1
                log.warning(
                    "host %s: no command for %s in %.3f s: safe state", self.name, m, watch.max_age
                )

    def _membership(self, cyc: _Cycle) -> tuple[list[str], list[str], dict[str, int]]:
        """Clock, at the end of a cycle: who is gone and who joins for the next one
        (decided by :meth:`Membership.end_of_cycle`)."""
        ch = self._mem.end_of_cycle({h for hs in cyc.missed.values() for h in hs})
        for h in ch.gone:
            self.faults.append((cyc.n, h, "gone"))
            log.warning("clock: host %s declared gone at cycle %d", h, cyc.n)
        for h in ch.joined:
            self.faults.append((cyc.n + 1, h, "joined"))
            log.warning("clock: host %s joins at cycle %d", h, cyc.n + 1)
        return ch.joined, ch.gone, ch.anew

    async def _see_others_off(self, timeout: float = 3.0) -> None:
        """Clock, after the stop: wait (a little) until the other hosts have left, so
        that closing this session cannot lose the stop message still on its way."""
        if self._mem.all_others_gone():
            return
        self._all_gone = asyncio.Event()
        await _wait(self._all_gone, timeout)

    # -- the run ---------------------------------------------------------------------
    async def run(self) -> HostStatistics:
        """Take part in cycles until the clock's stop; returns this host's statistics."""
        dep = self.layout.deployment
        subs = [
            self.transport.subscribe(keys.of_kind(dep, kind), self._on_message)
            for kind in sorted(self._subscribed)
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
        box = self._box
        event = self._event("tick")
        wait = TickWait(self.layout.cycle, self.layout.clock, n, time.monotonic())
        self._waiting = f"tick {n}"
        while self._stop is None:
            self._check_clock()
            got = wait.ready(box.cycles("tick"))
            if got is not None:
                cycle, skipped = got
                if skipped:
                    self._missed["tick:behind"] += skipped
                    box.drop("tick", cycle)
                return cycle
            event.clear()
            # The tick may have been lost (a congested link drops): asked for again.
            poll = wait.poll(time.monotonic(), self._mem.clock_dead())
            if poll.ask:
                self._ask_again("tick", n, poll.ask)
            if poll.expired:
                raise HostFailure(
                    f"host {self.name}: no tick from clock {self.layout.clock!r} for"
                    f" {wait.patience} s (after cycle {n - 1})"
                )
            await _wait(event, poll.wake_in)
        return None

    def _dt(self) -> float:
        return step_of(self.layout.cycle)

    # -- one cycle -------------------------------------------------------------------
    async def _cycle(self, n: int) -> bool:
        """Take part in cycle ``n``; True if this host is no longer a member."""
        cyc = await self._open(n)
        if cyc is None:
            return False
        if not self.is_clock:
            members = dict(cyc.tick.members)
            if members.get(self.name) != self.epoch:
                self._box.close(n)
                return True
            self._mem.take_members(members)
        parts = self.parts
        if self.name in cyc.tick.joined:
            self._restore(cyc.tick)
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
                cyc, "requests", self._from["requests"], 0, M.Requests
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
            for _, am in await self._collect(cyc, "awards", self._from["awards"], 2, M.Awards):
                cyc.winners.update(am.winners)
        if parts.goals is not None and not offered:
            self._act(cyc, parts.goals)
        if parts.devices is not None:
            await self._drive(cyc, parts.devices)
        if self.is_clock:
            await self._close(cyc)
        members = cyc.tick.members
        for m in self._box.close(n):
            if members and members.get(m.host) != m.epoch:
                # Counted, never used: the cycle's messages of no member (of that
                # epoch): an old epoch of a restarted host, a host left out.
                self._reject("epoch", f"{m.kind} of cycle {n} from {m.host}: not a member", m.host)
        self._resends.forget(n - 2)
        return False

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
            due = tick_due(lay.cycle, self._t0, n)
            if due is not None:
                delay = due - time.monotonic()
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
        t = tick_time(lay.cycle, n)
        due = self._book.due(n)
        joined, gone, anew = self._pending_membership
        self._pending_membership = ([], [], {})
        own = self.parts.devices.readings() if self.parts.devices else {}
        # A behavior host that joins again may be a new process that knows only its
        # file: it learns which of its goals were met and which changes it took.
        restore = self._book.restore(joined)
        self._book.taken(due)
        self._tick_sent = n
        self._send(
            M.Tick(
                **self._head(),
                cycle=n,
                t=t,
                readings=M.readings_to_wire(own),
                changes=due,
                members=dict(self._mem.members),
                joined=joined,
                gone=gone,
                anew=anew,
                restore=restore,
            )
        )

    async def _goals_and_requests(self, cyc: _Cycle, gs: GoalSet) -> None:
        """Phases 1-2: snapshot, goals, requests (and custom activations if asked)."""
        cyc.readings.update(M.readings_from_wire(cyc.tick.readings, self._bad_reading))
        others = self._from["sense"]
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
                unmet=gs.unmet_user_goal_names(),
                goals=gs.user_goal_states(),
                commands=offers,
                refused=self._take_refused(),
            )
        )
        custom = custom_hosts(reqs, self.layout.mutexes)
        if custom:
            # Phase 4 (part): custom activation levels, computed here with the maxima.
            for h, sm in await self._collect(cyc, "scoring", custom, 1, M.Scoring):
                answer = scores(gs, cyc.n, sm.wanted)
                self._send(M.Scores(**self._head(), cycle=cyc.n, to=h, scores=answer))

    async def _award(self, cyc: _Cycle) -> None:
        """Phases 3-4: the shared maxima, custom levels if any, every auction here."""
        bids = self._auctions.bids(cyc.requests)
        custom: dict[tuple[str, str], float | None] = {}
        wanted = self._auctions.wanted(cyc.n, bids)
        if wanted:
            # Ask the hosts of behaviors with custom activations for their levels.
            for h, ws in wanted.items():
                self._send(M.Scoring(**self._head(), cycle=cyc.n, to=h, wanted=ws))
            for _, sc in await self._collect(cyc, "scores", sorted(wanted), 1, M.Scores):
                for sco in sc.scores:
                    custom[(sco.mutex, sco.behavior)] = sco.activation
        results = self._auctions.run(cyc.n, bids, custom)
        winners = {r.mutex: r.winner for r in results}
        if not self._offered or self._remote_guards:
            self._send(M.Awards(**self._head(), cycle=cyc.n, winners=winners))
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
                    "refused": self._take_refused(),
                }
            )

    def _act(self, cyc: _Cycle, gs: GoalSet) -> None:
        """Phase 5 (behaviors): act with this cycle's awards, send the commands.

        A host that fell behind (a newer tick is here: it was frozen, or cut off)
        does not act on the old cycle's awards at all.
        """
        if not acts_on(self._box.newest_tick, cyc.n):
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
        if too_late(self._box.newest_tick, cyc.n, self.is_clock):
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
                    cyc, "commands", self._from["commands"], 3, M.Commands
                )
            ]
        select = select_offered if offered else gate
        for c in candidates(batches, guarded, cyc.winners, offered):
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
                self._watch.applied(m, time.monotonic())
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
                    refused=self._take_refused(),
                )
            )
            devices.step(self._dt())

    async def _close(self, cyc: _Cycle) -> None:
        """Clock: wait for the other device hosts, report, advance, maybe stop."""
        lay = self.layout
        refused: list[Refusal] = []

        def take(host: str, items: Iterable[Mapping[str, Any]]) -> None:
            refused.extend(
                Refusal(host, i["reason"], i["sender"], i["count"], i["detail"]) for i in items
            )

        others = self._from["done"]
        if others:
            for h, dm in await self._collect(cyc, "done", others, 4, M.Done):
                cyc.applied_elsewhere.update(dm.applied)
                take(h, dm.refused)
        remote = self._from["auctions"]
        if remote:
            for h, au in await self._collect(cyc, "auctions", remote, 4, M.Auctions):
                for a in au.results:
                    cyc.auctions[a["mutex"]] = M.auction_from_item(a)
                take(h, au.refused)
        for h, rq in sorted(cyc.requests.items()):
            take(h, rq.refused)
        take(self.name, self._take_refused())
        events: list[GoalEvent] = []
        faults: list[BehaviorFault] = []
        for h in lay.behavior_hosts:
            rm = cyc.requests.get(h)
            if rm is not None:
                events.extend(M.event_from_msg(cyc.n, cyc.t, e) for e in rm.events)
                faults.extend(M.fault_from_msg(cyc.n, f) for f in rm.faults)
        unmet = self._book.reported(cyc.n, cyc.requests)
        self._pending_membership = self._membership(cyc)
        if self.parts.devices is not None:
            self.parts.devices.step(self._dt())
        settings = lay.cycle
        reason, at_limit = stop_reason(
            settings, cyc.n, unmet, bool(lay.behavior_hosts), self._book.adds_pending()
        )
        if at_limit:
            self.unmet_at_end = tuple(unmet)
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
