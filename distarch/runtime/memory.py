"""An in-memory twin of the Zenoh transport, for fast tests in one event loop.

A :class:`MemoryBus` plays the network; every :class:`MemoryTransport` made by
:meth:`MemoryBus.transport` plays one host's session. The twin keeps the
semantics hosts rely on and nothing else:

- ``publish`` never delivers synchronously: each matching subscriber gets a
  ``loop.call_soon``. The loop runs callbacks in FIFO order, so messages from one
  publisher arrive in order (in fact, all messages do: stricter than Zenoh).
- The routing decision is taken when ``publish`` is called: a subscriber declared
  afterwards does not get that message, as with Zenoh.
- Key expressions match with Zenoh's rules (:func:`keys.intersects`, tested
  against ``zenoh.KeyExpr``); a transport gets its own publications.
- Liveliness: a key is alive while at least one token holds it; watchers see
  ``True`` on the first token and ``False`` when the last one goes (Zenoh does the
  same for duplicate tokens); watchers get history on declaration.
- :meth:`MemoryBus.kill` simulates a dead process: its tokens vanish (watchers
  see ``False``), its handlers are never called again, and what it publishes is
  dropped.
"""

from __future__ import annotations

import asyncio
import itertools
from collections import Counter
from collections.abc import Callable

from distarch.runtime import keys
from distarch.runtime.transport import (
    Counters,
    ErrorHandler,
    LivelinessHandler,
    PayloadHandler,
    TransportClosedError,
    TransportError,
    TransportStatistics,
    deliver,
)

__all__ = ["MemoryBus", "MemorySubscription", "MemoryToken", "MemoryTransport"]


class MemorySubscription:
    """A subscription or liveliness watch on a :class:`MemoryBus`."""

    __slots__ = ("_handler", "_live", "_owner", "active", "keyexpr")

    def __init__(
        self,
        owner: MemoryTransport,
        keyexpr: str,
        handler: PayloadHandler | LivelinessHandler,
        live: bool,
    ) -> None:
        self._owner = owner
        self.keyexpr = keyexpr
        self._handler = handler
        self._live = live
        self.active = True

    def close(self) -> None:
        """Stop delivering; idempotent."""
        if self.active:
            self.active = False
            self._owner._forget_subscription(self)

    def _deliver(self, key: str, value: bytes | bool) -> None:
        owner = self._owner
        if self.active:
            owner._counters.loop_wakeups += 1
        deliver(
            owner._require_loop(),
            owner._on_error,
            owner._counters,
            active=self.active,
            live=self._live,
            handler=self._handler,
            key=key,
            value=value,
        )


class MemoryToken:
    """A liveliness token on a :class:`MemoryBus`."""

    __slots__ = ("_owner", "active", "key")

    def __init__(self, owner: MemoryTransport, key: str) -> None:
        self._owner = owner
        self.key = key
        self.active = True

    def undeclare(self) -> None:
        """Withdraw the token; idempotent."""
        if self.active:
            self.active = False
            self._owner._forget_token(self)


class MemoryBus:
    """The shared 'network' of a set of :class:`MemoryTransport` in one event loop."""

    def __init__(self) -> None:
        self._subs: list[MemorySubscription] = []
        self._watchers: list[MemorySubscription] = []
        self._alive: Counter[str] = Counter()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._ids = itertools.count(1)
        self._pending = 0
        self._idle: asyncio.Event | None = None

    def transport(
        self, name: str = "", *, on_handler_error: ErrorHandler | None = None
    ) -> MemoryTransport:
        """A new transport on this bus (call ``await t.start()`` before use)."""
        return MemoryTransport(self, name or f"mem{next(self._ids)}", on_handler_error)

    async def settled(self) -> None:
        """Wait until every delivery scheduled so far has run, including those that
        handlers scheduled while this waited (tests await this instead of sleeping)."""
        while self._pending:
            if self._idle is None:
                self._idle = asyncio.Event()
            self._idle.clear()
            await self._idle.wait()

    def _schedule(
        self, fn: Callable[[str, bytes | bool], None], key: str, value: bytes | bool
    ) -> None:
        loop = self._loop
        assert loop is not None
        self._pending += 1
        loop.call_soon(self._run, fn, key, value)

    def _run(self, fn: Callable[[str, bytes | bool], None], key: str, value: bytes | bool) -> None:
        try:
            fn(key, value)
        finally:
            self._pending -= 1
            if self._pending == 0 and self._idle is not None:
                self._idle.set()

    def kill(self, transport: MemoryTransport) -> None:
        """Simulate the abrupt death of *transport*'s process."""
        transport._shutdown(killed=True)

    def alive_tokens(self) -> frozenset[str]:
        """Token keys alive now (for assertions)."""
        return frozenset(k for k, n in self._alive.items() if n > 0)

    # -- used by MemoryTransport ------------------------------------------------

    def _attach(self, loop: asyncio.AbstractEventLoop) -> None:
        if self._loop is None or self._loop.is_closed():
            self._loop = loop
        elif self._loop is not loop:
            raise TransportError("all transports of a MemoryBus must share one event loop")

    def _route(self, key: str, payload: bytes, exclude: MemoryTransport | None = None) -> None:
        for sub in self._subs:
            if sub._owner is not exclude and keys.intersects(key, sub.keyexpr):
                self._schedule(sub._deliver, key, payload)

    def _liveliness_changed(self, key: str, alive: bool) -> None:
        for w in self._watchers:
            if keys.intersects(key, w.keyexpr):
                self._schedule(w._deliver, key, alive)

    def _add_token(self, key: str) -> None:
        self._alive[key] += 1
        if self._alive[key] == 1:
            self._liveliness_changed(key, True)

    def _remove_token(self, key: str) -> None:
        self._alive[key] -= 1
        if self._alive[key] == 0:
            del self._alive[key]
            self._liveliness_changed(key, False)

    def _add_watcher(self, w: MemorySubscription) -> None:
        self._watchers.append(w)
        for key in sorted(self._alive):
            if keys.intersects(key, w.keyexpr):
                self._schedule(w._deliver, key, True)


class MemoryTransport:
    """One host's session on a :class:`MemoryBus`; implements ``Transport``."""

    def __init__(self, bus: MemoryBus, name: str, on_handler_error: ErrorHandler | None) -> None:
        self._bus = bus
        self._name = name
        self._on_error = on_handler_error
        self._counters = Counters()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._closed = False
        self._killed = False
        self._subs: list[MemorySubscription] = []
        self._tokens: list[MemoryToken] = []

    @property
    def name(self) -> str:
        """The transport's label."""
        return self._name

    @property
    def killed(self) -> bool:
        """True once :meth:`MemoryBus.kill` was called on this transport."""
        return self._killed

    async def start(self) -> None:
        """Attach to the bus on the running loop."""
        if self._closed:
            raise TransportClosedError(f"{self._name}: closed transports cannot restart")
        if self._loop is None:
            loop = asyncio.get_running_loop()
            self._bus._attach(loop)
            self._loop = loop

    async def close(self) -> None:
        """Withdraw tokens and subscriptions; idempotent."""
        self._shutdown(killed=False)

    def publish(self, key: str, payload: bytes, *, local: bool = True) -> None:
        """Route *payload* to every matching subscription (delivered via call_soon);
        with ``local=False``, not to this transport's own."""
        self._check_open()
        keys.validate_keyexpr(key)
        if self._killed:
            return
        self._counters.published += 1
        # bytes() protects receivers from a caller who later mutates a bytearray.
        self._bus._route(key, bytes(payload), None if local else self)

    def subscribe(self, keyexpr: str, handler: PayloadHandler) -> MemorySubscription:
        """Deliver samples matching *keyexpr* to ``handler(key, payload)``."""
        self._check_open()
        keys.validate_keyexpr(keyexpr)
        sub = MemorySubscription(self, keyexpr, handler, live=False)
        if self._killed:
            sub.active = False  # a dead process's declarations reach nobody
            return sub
        self._subs.append(sub)
        self._bus._subs.append(sub)
        self._counters.subscriptions += 1
        return sub

    def declare_token(self, key: str) -> MemoryToken:
        """Declare a liveliness token on *key*."""
        self._check_open()
        keys.validate_keyexpr(key)
        tok = MemoryToken(self, key)
        if self._killed:
            tok.active = False
            return tok
        self._tokens.append(tok)
        self._counters.tokens += 1
        self._bus._add_token(key)
        return tok

    def watch_liveliness(self, keyexpr: str, handler: LivelinessHandler) -> MemorySubscription:
        """Report tokens matching *keyexpr* (history first) to ``handler(key, alive)``."""
        self._check_open()
        keys.validate_keyexpr(keyexpr)
        w = MemorySubscription(self, keyexpr, handler, live=True)
        if self._killed:
            w.active = False
            return w
        self._subs.append(w)
        self._counters.subscriptions += 1
        self._bus._add_watcher(w)
        return w

    def statistics(self) -> TransportStatistics:
        """Snapshot of the counters."""
        return self._counters.snapshot()

    # -- internals ----------------------------------------------------------------

    def _check_open(self) -> None:
        if self._loop is None or self._closed:
            state = "closed" if self._closed else "not started"
            raise TransportClosedError(f"{self._name}: transport is {state}")

    def _require_loop(self) -> asyncio.AbstractEventLoop:
        assert self._loop is not None
        return self._loop

    def _forget_subscription(self, sub: MemorySubscription) -> None:
        self._subs.remove(sub)
        bus_list = self._bus._watchers if sub._live else self._bus._subs
        bus_list.remove(sub)
        self._counters.subscriptions -= 1

    def _forget_token(self, tok: MemoryToken) -> None:
        self._tokens.remove(tok)
        self._counters.tokens -= 1
        self._bus._remove_token(tok.key)

    def _shutdown(self, killed: bool) -> None:
        if self._closed or self._killed:
            self._closed = self._closed or not killed
            return
        # Subscriptions first, so that our own watchers do not see our tokens go.
        for sub in list(self._subs):
            sub.close()
        for tok in list(self._tokens):
            tok.undeclare()
        if killed:
            self._killed = True
        else:
            self._closed = True
