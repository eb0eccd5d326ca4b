"""How Zenoh's samples reach a host's handlers, on the loop thread: two ways.

* :class:`Bridge` (``receive="loop"``, the default): a callback on Zenoh's thread
  copies the sample out and hands it to the event loop with ``call_soon_threadsafe``
  (with ``batch``, one call per burst).
* :class:`Channels` (``receive="channels"``): no Python on Zenoh's threads; each
  subscription has a Zenoh FIFO channel, taken by the loop thread itself: blocking
  on one kind's channel (and taking only that one) when a host in lockstep waits
  for that phase
  (:meth:`~.zenoh_transport.ZenohTransport.block`), else drained every
  :data:`PUMP_EVERY` seconds by a task. A waker thread ends a block at its deadline
  (to within a fraction of a millisecond: a realtime phase's deadline is a few
  milliseconds away) or on a liveliness change (:meth:`Channels.poke`) by putting an
  empty sample on the channel's own ``~wake`` key, to this session only. A block
  lasts at most :data:`MAX_BLOCK` (so signals and the loop's other tasks get their
  turn: they wait up to about 0.1 s while a phase waits for a late host).

Both hand each sample to :meth:`Entry.dispatch`, the transport's one delivery path
(:func:`~.transport.deliver`). The session itself is :mod:`.zenoh_transport`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections import deque
from typing import TYPE_CHECKING, Any

import zenoh

from distarch.runtime.transport import Counters, LivelinessHandler, PayloadHandler, deliver

if TYPE_CHECKING:
    from distarch.runtime.zenoh_transport import ZenohTransport

_log = logging.getLogger(__name__)

__all__ = ["CHANNEL_SIZE", "MAX_BLOCK", "PUMP_EVERY", "Bridge", "Channel", "Channels", "Entry"]

PUMP_EVERY = 0.01
"""``receive="channels"``: seconds between two drains of every channel by the loop."""
MAX_BLOCK = 0.05
"""``receive="channels"``: the longest :meth:`ZenohTransport.block` holds the thread."""
# The waker thread looks at least this often whether a block is due to end; a block
# whose deadline is sooner tells it so (one wake-up of that thread: realtime's short
# phases), a lockstep block (MAX_BLOCK away) never needs to.
_WAKE_GRANULE = 0.02
_WAKE_CHUNK = "~wake"  # never a host's name (keys.validate_name): a wake-up's last chunk
CHANNEL_SIZE = 4096  # samples a channel holds before Zenoh's thread waits for room


class Bridge:
    """Hands samples from Zenoh threads to the loop thread.

    ``push`` runs on Zenoh threads; everything else on the loop thread. Counters
    are only touched on the loop thread, except ``late`` (guarded by a lock).
    """

    def __init__(
        self, loop: asyncio.AbstractEventLoop, counters: Counters, batch: bool, max_batch: int
    ) -> None:
        self._loop = loop
        self._counters = counters
        self._batch = batch
        self._max = max_batch
        self._queue: deque[tuple[Entry, str, bytes | bool]] = deque()
        self._pending = False
        self._closed = False
        self._late = 0
        self._lock = threading.Lock()

    def push(self, entry: Entry, key: str, value: bytes | bool) -> None:
        if self._closed:
            self._count_late()
            return
        try:
            if not self._batch:
                self._loop.call_soon_threadsafe(self._one, entry, key, value)
                return
            # deque.append is atomic; the pending flag may race between two Zenoh
            # threads, which costs at most one extra (empty) drain, never a lost item:
            # the drain clears the flag *before* it empties the deque.
            self._queue.append((entry, key, value))
            if not self._pending:
                self._pending = True
                self._loop.call_soon_threadsafe(self._drain)
        except RuntimeError:  # the loop is closed: the process is shutting down
            self._closed = True
            self._count_late()

    def _count_late(self) -> None:
        with self._lock:
            self._late += 1

    def take_late(self) -> int:
        with self._lock:
            n, self._late = self._late, 0
            return n

    def close(self) -> None:
        self._closed = True
        self._queue.clear()

    def _one(self, entry: Entry, key: str, value: bytes | bool) -> None:
        self._counters.loop_wakeups += 1
        entry.dispatch(key, value)

    def _drain(self) -> None:
        self._pending = False
        self._counters.loop_wakeups += 1
        q = self._queue
        for _ in range(self._max):
            try:
                entry, key, value = q.popleft()
            except IndexError:
                return
            entry.dispatch(key, value)
        if q and not self._pending:
            # Leave the rest for a later loop iteration so other tasks can run.
            self._pending = True
            self._loop.call_soon(self._drain)


class Entry:
    """Loop-side state of one subscription or liveliness watch."""

    __slots__ = ("active", "handler", "live", "transport")

    def __init__(
        self, transport: ZenohTransport, handler: PayloadHandler | LivelinessHandler, live: bool
    ) -> None:
        self.transport = transport
        self.handler = handler
        self.live = live
        self.active = True

    def dispatch(self, key: str, value: bytes | bool) -> None:
        t = self.transport
        deliver(
            t._require_loop(),
            t._on_error,
            t._counters,
            active=self.active,
            live=self.live,
            handler=self.handler,
            key=key,
            value=value,
        )


def _wake_key(keyexpr: str) -> str:
    """A key that *keyexpr* matches and no host publishes on (its wildcards replaced)."""
    return "/".join(_WAKE_CHUNK if c in ("*", "**") or "*" in c else c for c in keyexpr.split("/"))


class Channel:
    """``receive="channels"``: one subscription's FIFO channel, taken on the loop thread."""

    __slots__ = ("entry", "sub", "wake")

    def __init__(self, entry: Entry, sub: zenoh.Subscriber[Any], wake: str) -> None:
        self.entry = entry
        self.sub = sub
        self.wake = wake

    def take(self, sample: zenoh.Sample) -> bool:
        """Hand *sample* to the handler (not a wake-up); whether it was a message."""
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        if not payload and key == self.wake:
            return False
        self.entry.dispatch(key, payload)
        return True

    def drain(self, most: int) -> int:
        """Hand over what is queued, at most *most* samples; how many there were."""
        n = 0
        try_recv = self.sub.try_recv
        while n < most:
            try:
                sample = try_recv()
            except zenoh.ZError:  # undeclared meanwhile
                return n
            if sample is None:
                return n
            n += 1
            self.take(sample)
        return n


class Channels:
    """``receive="channels"``: the channels of a session, the block and its waker.

    Everything runs on the loop thread except :meth:`_wake_loop` (the waker thread)
    and :meth:`poke` (Zenoh's threads, on a liveliness change): both only read or
    set plain attributes, and the waker puts a wake-up sample.
    """

    def __init__(self, transport: ZenohTransport) -> None:
        self.transport = transport
        self.all: list[Channel] = []
        self.by_keyexpr: dict[str, Channel] = {}  # the one a block waits on, per keyexpr
        self.blocked: str | None = None  # the wake key of the channel the loop blocks on
        self.deadline = 0.0
        self.poked = False
        self.closed = False
        self.waker: threading.Thread | None = None
        # Guards blocked/deadline/poked/closed against the waker's reading of them, and
        # lets the waker sleep until the block's deadline exactly.
        self._cond = threading.Condition(threading.Lock())
        self._looks_at = 0.0  # when the waker next looks (time.monotonic()), if asleep
        self.pumping: asyncio.Task[None] | None = None
        self.pumped_at = 0.0  # when every channel was last taken (time.monotonic())

    def add(self, keyexpr: str, entry: Entry, sub: zenoh.Subscriber[Any]) -> None:
        ch = Channel(entry, sub, _wake_key(keyexpr))
        self.all.append(ch)
        self.by_keyexpr.setdefault(keyexpr, ch)

    def remove(self, keyexpr: str, sub: zenoh.Subscriber[Any]) -> None:
        self.all = [ch for ch in self.all if ch.sub is not sub]
        if (ch := self.by_keyexpr.get(keyexpr)) is not None and ch.sub is sub:
            del self.by_keyexpr[keyexpr]
            wake = _wake_key(keyexpr)
            for other in self.all:
                if other.wake == wake:
                    self.by_keyexpr[keyexpr] = other
                    break

    def pump(self) -> int:
        """Hand every queued sample to its handler; how many there were."""
        self.pumped_at = time.monotonic()
        most = self.transport._settings.max_batch
        return sum(ch.drain(most) for ch in list(self.all))

    def block(self, keyexpr: str, timeout: float | None) -> bool:
        """Take *keyexpr*'s channel, blocking until a sample comes if it is empty;
        whether a message (not a wake-up) was handed over.

        Only that channel, and every channel once :data:`PUMP_EVERY` has passed
        since they were last taken (here or by the pump task, whose turn comes only
        when the caller yields): the other kinds' messages (a stop, a lost message's
        ask-again, a hello) are not needed to end this phase, but must not wait for
        the phase's end either.
        """
        ch = self.by_keyexpr.get(keyexpr)
        if ch is None or self.closed:
            return self.pump() > 0
        most = self.transport._settings.max_batch
        took = ch.drain(most) > 0
        if time.monotonic() - self.pumped_at >= PUMP_EVERY:
            took = self.pump() > 0 or took
        if took:
            return True
        wait = MAX_BLOCK if timeout is None else min(MAX_BLOCK, max(0.0, timeout))
        with self._cond:
            self.deadline = deadline = time.monotonic() + wait
            self.blocked = ch.wake
            if deadline < self._looks_at:
                self._cond.notify()  # the waker sleeps past this deadline: it must look
        if self.waker is None:
            self.waker = threading.Thread(
                target=self._wake_loop, name="distarch-waker", daemon=True
            )
            self.waker.start()
        try:
            sample = ch.sub.recv()  # releases the GIL: Zenoh's threads queue, not Python
        except zenoh.ZError:  # undeclared (closing)
            return False
        finally:
            self.blocked = None
        self.transport._counters.loop_wakeups += 1
        took = ch.take(sample)
        return ch.drain(most) > 0 or took

    def poke(self) -> None:
        """End the block now (Zenoh's thread: a liveliness change for the loop)."""
        with self._cond:
            self.poked = True
            self._cond.notify()

    def _wake_loop(self) -> None:
        """The waker thread: sleeps until the current block's deadline (or a poke),
        then puts the wake-up sample on that block's channel."""
        session = self.transport._session
        local = zenoh.Locality.SESSION_LOCAL
        cond = self._cond
        while session is not None:
            with cond:
                if self.closed:
                    return
                key = self.blocked
                now = time.monotonic()
                if key is None or not (self.poked or now >= self.deadline):
                    # Until the block's deadline, or a granule when nothing blocks (a
                    # block that starts meanwhile and ends sooner notifies).
                    ahead = self.deadline - now if key is not None else _WAKE_GRANULE
                    self._looks_at = now + min(ahead, _WAKE_GRANULE)
                    cond.wait(min(ahead, _WAKE_GRANULE))
                    self._looks_at = 0.0
                    continue
                self.poked = False
                # This block is woken once: looked at again only at its next deadline.
                self.deadline = now + _WAKE_GRANULE
            with contextlib.suppress(zenoh.ZError):  # the session closed meanwhile
                session.put(key, b"", allowed_destination=local)

    async def pump_forever(self) -> None:
        while True:
            await asyncio.sleep(PUMP_EVERY)
            try:
                self.pump()
            except Exception:  # the handlers' errors are caught in deliver: this is ours
                # A pump that died would leave every wait but a phase's without its
                # messages: say it, and go on.
                _log.exception("%s: taking the channels' samples failed", self.transport.name)

    def close(self) -> None:
        """Stop taking samples, and the waker before the session closes: a daemon
        thread caught inside Zenoh (its put) when the interpreter exits is unwound
        through Rust's frames, which aborts the process ("FATAL: exception not
        rethrown", exit code -6; seen when hosts stopped, before this join)."""
        with self._cond:
            self.closed = True
            self._cond.notify()
        self.all.clear()
        self.by_keyexpr.clear()
        if self.pumping is not None:
            self.pumping.cancel()
        waker = self.waker
        if waker is not None and waker is not threading.current_thread():
            waker.join(2 * _WAKE_GRANULE + 1.0)
