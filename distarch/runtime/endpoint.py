"""One host's messages in and out: what every role of a host shares.

A payload from the network is checked before anything reads it (the sender is the
key's host, then the signature, then the message: its ``host`` must be the key's and
that host may send its kind), filed by :class:`.protocol.inbox.Inbox` (what is
refused as stale, of an old epoch, a conflict) and wakes whoever waits for its kind.
A message this host sends is published (signed, if signing is on), kept a few cycles
to send again if asked (:mod:`.protocol.resend`), and handed to this host directly if
it takes that kind. Membership news (hellos, liveliness tokens, proof of life) goes
to :class:`.protocol.members.Membership`.

The :class:`Endpoint` decides nothing itself beyond calling those pure objects; the
waits are in :mod:`.waiting` and each role's phases in :mod:`.roles`.
"""

from __future__ import annotations

import asyncio
import logging
import secrets
import time
from collections import Counter as Tally
from collections.abc import Callable, Iterable
from typing import Any, cast

from . import keys
from . import messages as M
from .layout import CycleMode, Layout
from .protocol import kinds as K
from .protocol.inbox import AGAIN, Inbox
from .protocol.members import Membership
from .protocol.refusals import Refusals, Senders
from .protocol.resend import Answer, Resends, out_of
from .signing import SignatureError, Signer, Verifier
from .transport import Transport

__all__ = ["Endpoint"]

log = logging.getLogger("distarch.host")


_NOT_FILED = frozenset({"control", "reply", "hello", "resend", "stop"})
"""The kinds :meth:`Endpoint.accept` acts on at once; every other kind is a cycle's,
filed in the inbox."""
_ADDRESSED = frozenset({"scoring", "scores"})  # the kinds with a ``to`` host


class Endpoint:
    """The messages of host ``name``: filed, refused, sent, asked for again.

    ``on_control`` (the clock's: a person's goal change), ``on_stop`` (the run's
    end, after this endpoint has woken every wait) and ``on_clock_gone`` (a device
    host's safe state) are the roles' hooks.
    """

    def __init__(
        self,
        layout: Layout,
        name: str,
        transport: Transport,
        *,
        signer: Signer | None = None,
        verifier: Verifier | None = None,
        operators: Iterable[str] | None = None,
    ) -> None:
        self.layout = layout
        self.name = name
        self.transport = transport
        self.is_clock = layout.clock == name
        rt = layout.cycle.mode is CycleMode.REALTIME
        # A transport that takes its messages on this thread (Zenoh's receive=
        # "channels"): a phase's wait blocks on its kind's channel (waiting.wait_kind),
        # in realtime until the phase's deadline at the latest.
        block = getattr(transport, "block", None) if getattr(transport, "blocks", False) else None
        self.block: Callable[[str, float | None], bool] | None = block
        self.block_cap: float | None = None
        """The longest one :attr:`block` may hold the thread (``None``: the phase's own
        timeout): a realtime device host's watchdog must get its turns."""
        self.box = Inbox(min_cycle=layout.cycle.period / 2 if rt else 0.001)
        """What this host filed (:mod:`.protocol.inbox`)."""
        self._changed: dict[str, asyncio.Event] = {}  # a wake-up per kind
        self._signer = signer
        self._verifier = verifier
        self._senders = Senders(layout, name, operators)
        self.refusals = Refusals()
        self.again = 0
        """Copies that came after the original (asked for again, or sent twice)."""
        self.stale = 0
        self.relabeled = 0
        self.missed: Tally[str] = Tally()
        """Misses by ``kind:host`` (and ``tick:behind``, ``stale_awards``)."""
        self.waiting: str | tuple[str, int, frozenset[str] | set[str]] = ""
        """What the host awaits now (for :meth:`Host.state`): a text, or (kind, cycle,
        senders) of a phase's wait, put into words only when asked (a wait per phase
        is on the hot path)."""
        # What this host sent lately, to send again when asked (a message lost on a
        # congested or cut link, see on_resend): (kind, cycle) -> (key, payload).
        self.resends = Resends()
        self.hello_changed: asyncio.Event | None = None
        self.stop_msg: M.Stop | None = None
        """The clock's stop, once it came."""
        self.subscribed = frozenset(K.subscriptions(layout, name))
        self.senders_of: dict[str, tuple[str, ...]] = {
            k.value: K.publishers(layout, k) for k in self.subscribed
        }
        """Whom this host waits for, per kind it collects: the kind's publishers."""
        self.kind_keys: dict[str, str] = {
            k.value: keys.of_kind(layout.deployment, k) for k in self.subscribed
        }
        """The key expression this host subscribes each kind with (:attr:`block`)."""
        self._keys: dict[str, str] = {}  # kind -> this host's key for it
        # kind -> (cycle, senders) a phase's wait still lacks (see awaiting()).
        self._awaited: dict[str, tuple[int, set[str]]] = {}
        # Membership: this process's epoch and what protocol.members knows.
        self.epoch = secrets.randbits(62)
        if self.is_clock:
            self.box.clock_epoch = self.epoch
        self.mem = Membership(layout, name)
        self.all_gone: asyncio.Event | None = None
        self._hello_sent: dict[str, float] = {}
        self.started = False
        self.on_control: Callable[[M.Control], None] | None = None
        self.on_stop: Callable[[M.Stop], None] | None = None
        self.on_clock_gone: Callable[[], None] | None = None

    # -- receiving -------------------------------------------------------------------
    def on_message(self, key: str, payload: bytes) -> None:
        """A payload from the network: the sender is the key's host, then the
        signature, then the message itself (its ``host`` must be the key's, and that
        host may send its ``kind``)."""
        host, refused = self._senders.of_key(key)
        if host is None:
            assert refused is not None
            self.reject(*refused)
            return
        if len(payload) > M.MAX_MESSAGE_BYTES:
            self.reject("size", f"{key}: {len(payload)} bytes", host)
            return
        body = payload
        if self._verifier is not None:
            try:
                body = self._verifier.open(host, key, payload)
            except SignatureError as e:
                self.reject("signature", f"{key}: {e}", host)
                return
        try:
            msg = M.decode(body)
        except M.MessageError as e:
            self.reject(e.kind, f"{key}: {e}", host)
            return
        kind = msg.kind
        senders = self._senders
        if msg.host != host or senders.passed.get(key) != kind:
            wrong = senders.check(key, host, msg.host, kind)
            if wrong is not None:
                self.reject(wrong[0], wrong[1], host)
                return
            if senders.relabeled(key, kind, host):
                # The key's host sent it, under another kind's key (seen after a link
                # came back, a frozen host's): taken, the payload's kind is the message's.
                self.relabeled += 1
                if self.relabeled == 1:
                    log.info("host %s: a %s message came on %s", self.name, kind, key)
            else:
                senders.passes(key, kind)
        # Proof of life, whatever liveliness said (after a link came back, Zenoh may
        # not announce a token again); protocol.members says when it is not.
        mem = self.mem
        if host in mem.dead and mem.spoke(host, msg.epoch, time.monotonic()):
            log.info("host %s: host %s is back (a %s message came)", self.name, host, kind)
        self.accept(msg, len(payload), hash(body))

    def accept(self, msg: M.Message, size: int = 0, digest: int = 0) -> None:
        """File a message whose sender was checked (from the network, or this host's own)."""
        if msg.kind in _NOT_FILED:
            self._take(msg)
            return
        self._file(cast(M.CycleMessage, msg), size, digest)

    def _take(self, msg: M.Message) -> None:
        """:meth:`accept` of a message that is not a cycle's: a person's, a hello, an
        ask-again, the stop."""
        if isinstance(msg, M.Control):
            if self.on_control is not None:
                self.on_control(msg)
            return
        if isinstance(msg, M.Reply):
            return  # for operators
        box = self.box
        if isinstance(msg, M.Hello):
            if msg.host == self.layout.clock and not self.is_clock:
                why = box.clock_heard(msg.epoch)
                if why is not None:
                    detail = f"hello of the clock with another epoch {msg.epoch}"
                    self.reject(why, detail, msg.host)
                    return
            self.mem.hello(msg.host, msg.epoch, msg.heard)
            if self.hello_changed is not None:
                self.hello_changed.set()
            if msg.host != self.name and self.name not in msg.heard and self.started:
                self._answer_hello(msg.host)
            return
        if isinstance(msg, M.Resend):
            self._on_resend(msg)
            return
        if isinstance(msg, M.Stop):
            if msg.host == self.layout.clock:
                if msg.epoch != box.clock_epoch:
                    self.reject("epoch", f"stop of epoch {msg.epoch}, not the clock's", msg.host)
                    return
                self.stopped(msg)
            return

    def _file(self, msg: M.CycleMessage, size: int, digest: int) -> None:
        """:meth:`accept` of a cycle's message: filed in the inbox, its wait woken."""
        box = self.box
        kind = msg.kind
        if kind in _ADDRESSED and isinstance(msg, M.Scoring | M.Scores) and msg.to != self.name:
            return  # addressed to another host
        now = 0.0  # only a tick's filing reads the clock
        if isinstance(msg, M.Tick):
            now = time.monotonic()
            why = box.check_tick(msg.epoch, msg.cycle, now)
            if why is not None:
                self.reject(why, f"tick of cycle {msg.cycle}, epoch {msg.epoch}", msg.host)
                return
        verdict = box.file(msg, size, digest, self.mem.members.get(msg.host))
        if verdict is not None:
            if verdict == "stale":
                if self.resends.was_asked(msg.kind, msg.cycle, msg.host):
                    self.again += 1  # a copy this host asked for, come after the fact
                else:
                    self.stale += 1
                return
            if verdict == AGAIN:
                self.again += 1
                return
            if verdict != "replaced":
                self.reject(verdict, f"{msg.kind} of cycle {msg.cycle} from {msg.host}", msg.host)
                return
            # Two epochs of one host for one cycle: the newer (a restarted host's) stays.
            self.reject("epoch", f"{msg.kind} of cycle {msg.cycle}, old epoch", msg.host)
        if isinstance(msg, M.Tick):
            box.tick_taken(msg.cycle, now)
            if not self.started and not self.is_clock:
                # Starting or rejoining: nothing of the cycles before the newest tick
                # will be needed (this host joins at that tick or a later one), and
                # kept they would fill the clock's allowance in this inbox.
                box.close(msg.cycle - 1)
        need = self._awaited.get(kind)
        if need is not None and need[0] == msg.cycle:
            members = self.mem.members
            if not members or members.get(msg.host) == msg.epoch:
                need[1].discard(msg.host)
            if need[1]:
                return  # the phase's wait still lacks others: no need to look yet
        self.wake(kind)

    def awaiting(self, kind: str, cycle: int, senders: set[str] | None) -> None:
        """A phase's wait (:func:`.waiting.gather`) lacks ``senders``' ``kind`` of
        ``cycle``: a message of it wakes the wait only once none is lacking (``None``:
        the wait is over). Only these messages are held back: anything else that may
        end a wait (a host gone, a "none", the stop, another cycle) wakes it as ever.

        ``senders`` is taken, not copied (the wait's own set, emptied as they send)."""
        if senders is None:
            self._awaited.pop(kind, None)
        else:
            self._awaited[kind] = (cycle, senders)

    def wake(self, kind: str) -> None:
        """Wake whoever waits for ``kind``."""
        ev = self._changed.get(kind)
        if ev is not None:
            ev.set()

    def event(self, kind: str) -> asyncio.Event:
        """The event set when a message of ``kind`` is filed (or a wait should look again)."""
        ev = self._changed.get(kind)
        if ev is None:
            ev = self._changed[kind] = asyncio.Event()
        return ev

    def wake_all(self) -> None:
        for ev in self._changed.values():
            ev.set()

    def _answer_hello(self, host: str) -> None:
        """Tell a (re)joining host we are here: our hello, at most every 50 ms each."""
        now = time.monotonic()
        if now - self._hello_sent.get(host, 0.0) < 0.05:
            return
        self._hello_sent[host] = now
        self.send(M.Hello(**self.head(), heard=self.mem.heard_by_me()))

    def on_liveliness(self, key: str, alive: bool) -> None:
        """A host's token appeared (it is up) or went (its process or link died)."""
        try:
            host = keys.parse(key).host
        except keys.InvalidKeyExprError:
            return
        if alive:
            if self.mem.token_came(host):
                log.info("host %s: host %s is back (its liveliness token came)", self.name, host)
            return
        if not self.mem.token_went(host, time.monotonic()):
            return
        # The clock speaks for the deployment (it declares members gone); another
        # host warns only of the clock. At a run's end the hosts leave in any order,
        # and one may see another go before the clock's stop reaches it.
        if self.stop_msg is None and (self.is_clock or host == self.layout.clock):
            log.warning("host %s: host %s is gone (its liveliness token went)", self.name, host)
        else:
            log.debug("host %s: host %s is gone (its liveliness token went)", self.name, host)
        if self.all_gone is not None and self.mem.all_others_gone():
            self.all_gone.set()
        self.wake_all()  # stop waiting for it
        if self.hello_changed is not None:
            self.hello_changed.set()
        if host == self.layout.clock and self.on_clock_gone is not None:
            self.on_clock_gone()

    def stopped(self, msg: M.Stop) -> None:
        """The run ends: every wait wakes, and the roles hear of it."""
        self.stop_msg = msg
        self.wake_all()
        if self.on_stop is not None:
            self.on_stop(msg)

    def bad_reading(self, device: str, error: M.MessageError) -> None:
        """A reading this host cannot decode: left out of the snapshot, counted."""
        self.reject(error.kind, str(error))

    def reject(self, kind: str, detail: str, sender: str = "?") -> None:
        """Count a refused message, log the first of each kind, and keep it for the
        record (the clock's own; other hosts send theirs with their next message to
        the clock)."""
        if self.refusals.refuse(kind, detail, sender):
            log.warning("host %s: rejected a message (%s): %s", self.name, kind, detail)

    def take_refused(self) -> list[M.RefusalItem]:
        """The refusals since the last message to the clock, as its ``refused`` items."""
        return self.refusals.take()

    # -- sending ---------------------------------------------------------------------
    def head(self) -> dict[str, Any]:
        """The fields every message of this host starts with: version, sender, epoch."""
        return {"v": M.PROTOCOL_VERSION, "host": self.name, "epoch": self.epoch}

    def send(self, msg: M.Message | M.Wire) -> None:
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
            self.resends.keep(kind, cycle, key, payload)
        if kind in self.subscribed:
            own = M.validate(msg) if isinstance(msg, dict) else msg
            self.accept(own, len(payload), hash(body))

    def _on_resend(self, msg: M.Resend) -> None:
        """Another host lacks our ``msg.want`` of ``msg.cycle`` (or says it has none of
        its own): answered as :meth:`.resend.Resends.answer` decides."""
        if msg.none:
            self.resends.none_of(msg.want, msg.cycle).add(msg.host)
            self.wake(msg.want)
            return
        tick = None if self.started else self.box.of("tick", msg.cycle).get(self.layout.clock)
        reply = self.resends.answer(
            msg.want,
            msg.cycle,
            time.monotonic(),
            asked_me=self.name in msg.of,
            clock_stopped=self.stop_msg is not None and self.is_clock,
            out=out_of(
                self.started,
                msg.cycle,
                self.box.floor,
                tick.members if isinstance(tick, M.Tick) else None,
                self.name,
                self.epoch,
            ),
        )
        if reply.answer is Answer.STOP:
            assert self.stop_msg is not None
            self.send(self.stop_msg)
        elif reply.answer is Answer.AGAIN:
            assert reply.copy is not None
            self.transport.publish(reply.copy[0], reply.copy[1], local=False)
        elif reply.answer is Answer.NONE:
            # Not in that cycle (starting or rejoining, and its tick leaves this epoch
            # out), or it is over here without such a message: say so, so the asker
            # does not wait it out in full.
            self.send(
                M.Resend(**self.head(), cycle=msg.cycle, want=msg.want, of=[msg.host], none=True)
            )

    def ask_again(self, kind: str, cycle: int, senders: Iterable[str]) -> None:
        """Ask ``senders`` for their ``kind`` of ``cycle`` again (lost on the way)."""
        of = self.resends.ask(kind, cycle, senders)
        if of:
            self.send(M.Resend(**self.head(), cycle=cycle, want=cast(Any, kind), of=of))

    def end_cycle(self, n: int, members: dict[str, int]) -> None:
        """Cycle ``n`` is over here: its messages go; those of no member are counted."""
        for m in self.box.close(n):
            if members and members.get(m.host) != m.epoch:
                # Counted, never used: the cycle's messages of no member (of that
                # epoch): an old epoch of a restarted host, a host left out.
                self.reject("epoch", f"{m.kind} of cycle {n} from {m.host}: not a member", m.host)
        self.resends.forget(n - 2)

    def new_epoch(self) -> None:
        """Rejoin as a new process would: nothing said before can pass for current."""
        self.epoch = secrets.randbits(62)
