"""The Zenoh implementation of :class:`~distarch.runtime.transport.Transport`.

Threading: Zenoh runs callbacks on its own threads and its docs forbid blocking
or calling Zenoh there. Our callbacks therefore only copy the key and payload out
of the sample and hand them to the event loop with ``call_soon_threadsafe``; the
user's handler then runs on the loop thread. With ``batch=True`` (the default)
the Zenoh callback appends to a deque and schedules one drain call only if none
is pending, so a burst of samples costs one loop wake-up instead of one each.
Measured between two processes on a 2-core machine: the ping-pong round trip is
the same either way (about 340-380 us median, 480-500 us p99: a lone sample gains
nothing), and a one-way flood of 64 B samples reaches the handlers at 46-52 k/s
with batching against 31-32 k/s without (1.5x), with 7-50 % of the wake-ups.

Exit hang: a Python callback that Zenoh runs "indirectly" lives on a non-daemon
thread, so an uncaught exception or ``sys.exit`` leaves the process hanging with
its liveliness token alive. Every callback here is declared with
``zenoh.handlers.Callback(cb, indirect=False)``, which runs it on Zenoh's own
threads and lets the process exit; ``close()`` is still meant for a ``finally``.
Opening and closing the session run on a daemon thread with a timeout, so that
neither can hang the event loop nor the interpreter's exit.

With ``receive="channels"`` no Python runs on Zenoh's threads at all: each
subscription has a Zenoh FIFO channel that the loop thread takes itself, blocking
on one kind's channel when a host in lockstep waits for that phase (:meth:`block`).
How either way works, and what it costs: :mod:`distarch.runtime.zenoh_receive`.
Measured on the bare cycle (bench/bare_cycle.py, variant ``channel``): about 40 %
less CPU per cycle than handing each sample to the loop; on the runtime's, about a
tenth (bench/README.md).

A session's settings and the ``zenoh.Config`` built from them are in
:mod:`distarch.runtime.zenoh_settings` (re-exported here).
"""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import logging
import threading
import weakref
from collections.abc import Callable
from typing import Any, TypeVar

import zenoh

from distarch.runtime import keys
from distarch.runtime.transport import (
    Counters,
    ErrorHandler,
    LivelinessHandler,
    PayloadHandler,
    TransportClosedError,
    TransportError,
    TransportStatistics,
)
from distarch.runtime.zenoh_receive import (
    CHANNEL_SIZE,
    MAX_BLOCK,
    PUMP_EVERY,
    Bridge,
    Channels,
    Entry,
)
from distarch.runtime.zenoh_settings import Mode as Mode
from distarch.runtime.zenoh_settings import ZenohSettings, build_config

__all__ = [
    "MAX_BLOCK",
    "PUMP_EVERY",
    "ZenohSettings",
    "ZenohSubscription",
    "ZenohToken",
    "ZenohTransport",
    "build_config",
]

_log = logging.getLogger(__name__)
_T = TypeVar("_T")


async def _in_daemon_thread(fn: Callable[[], _T], timeout: float, what: str) -> _T:
    """Run blocking *fn* on a daemon thread; wait at most *timeout* seconds.

    Not ``asyncio.to_thread``: its executor threads are joined at interpreter exit,
    so a Zenoh call that never returns would hang the exit we are protecting.
    """
    loop = asyncio.get_running_loop()
    fut: asyncio.Future[_T] = loop.create_future()

    def settle(ok: bool, value: Any) -> None:
        if fut.done():
            return
        if ok:
            fut.set_result(value)
        else:
            fut.set_exception(value)

    def body() -> None:
        try:
            result: Any = fn()
            ok = True
        except BaseException as exc:
            result, ok = exc, False
        # RuntimeError: the loop closed meanwhile, so nobody is waiting any more.
        with contextlib.suppress(RuntimeError):
            loop.call_soon_threadsafe(settle, ok, result)

    threading.Thread(target=body, name=f"distarch-{what}", daemon=True).start()
    try:
        return await asyncio.wait_for(asyncio.shield(fut), timeout)
    except TimeoutError:
        raise TimeoutError(f"zenoh {what} did not return within {timeout} s") from None


class ZenohSubscription:
    """A Zenoh subscriber (or liveliness subscriber) whose handler runs on the loop."""

    __slots__ = ("_entry", "_sub", "keyexpr")

    def __init__(self, entry: Entry, sub: zenoh.Subscriber[Any], keyexpr: str) -> None:
        self._entry = entry
        self._sub: zenoh.Subscriber[Any] | None = sub
        self.keyexpr = keyexpr

    def close(self) -> None:
        """Stop the handler at once and undeclare the subscriber; idempotent."""
        if self._sub is None:
            return
        self._entry.active = False
        sub, self._sub = self._sub, None
        t = self._entry.transport
        if t._channels is not None:
            t._channels.remove(self.keyexpr, sub)
        if self in t._subs:  # not already forgotten by the transport's close()
            t._subs.discard(self)
            t._counters.subscriptions -= 1
        if not t._session_closed():
            # zenoh's stub leaves undeclare() unannotated, hence the ignore.
            sub.undeclare()  # type: ignore[no-untyped-call]


class ZenohToken:
    """A Zenoh liveliness token."""

    __slots__ = ("_token", "_transport", "key")

    def __init__(self, transport: ZenohTransport, token: zenoh.LivelinessToken, key: str) -> None:
        self._transport = transport
        self._token: zenoh.LivelinessToken | None = token
        self.key = key

    def undeclare(self) -> None:
        """Withdraw the token (remote watchers see ``alive=False``); idempotent."""
        if self._token is None:
            return
        tok, self._token = self._token, None
        t = self._transport
        if self in t._tokens:
            t._tokens.discard(self)
            t._counters.tokens -= 1
        if not t._session_closed():
            tok.undeclare()  # type: ignore[no-untyped-call]


# Transports whose session is open, closed by an atexit hook if their owner forgot.
# Process-wide by nature (atexit is): measured, a process that exits with a
# Zenoh session still open is killed by SIGABRT about one time in ten, during the
# Rust runtime's teardown (its token still goes: the kernel closes the socket).
_OPEN: weakref.WeakSet[ZenohTransport] = weakref.WeakSet()


_ABANDONED: list[str] = []


def abandoned_sessions() -> int:
    """Sessions whose close() timed out: still run by Zenoh, they may abort the
    interpreter's teardown (SIGABRT), so :mod:`distarch.cli` then leaves by os._exit."""
    return len(_ABANDONED)


@atexit.register
def _close_forgotten_sessions() -> None:
    for t in list(_OPEN):
        t._close_at_exit()


class ZenohTransport:
    """A Zenoh session behind the :class:`~distarch.runtime.transport.Transport` interface."""

    def __init__(
        self,
        settings: ZenohSettings | None = None,
        *,
        name: str = "",
        on_handler_error: ErrorHandler | None = None,
    ) -> None:
        self._settings = settings or ZenohSettings()
        self._name = name or "zenoh"
        self._on_error = on_handler_error
        self._counters = Counters()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._bridge: Bridge | None = None
        self._session: zenoh.Session | None = None
        self._closed = False
        self._starting = False
        self._publishers: dict[tuple[str, bool], zenoh.Publisher] = {}
        self._subs: set[ZenohSubscription] = set()
        self._tokens: set[ZenohToken] = set()
        self._channels: Channels | None = None

    @property
    def name(self) -> str:
        """The transport's label."""
        return self._name

    @property
    def settings(self) -> ZenohSettings:
        """The settings the session was built from."""
        return self._settings

    @property
    def blocks(self) -> bool:
        """Whether :meth:`block` takes the messages (``receive="channels"``)."""
        return self._settings.receive == "channels"

    @property
    def session(self) -> zenoh.Session:
        """The underlying Zenoh session (for diagnostics; do not close it yourself)."""
        self._check_open()
        assert self._session is not None
        return self._session

    async def start(self) -> None:
        """Open the Zenoh session; handlers will run on the current loop."""
        if self._closed:
            raise TransportClosedError(f"{self._name}: closed transports cannot restart")
        if self._session is not None:
            return
        if self._starting:
            raise TransportError(f"{self._name}: start() is already running")
        self._starting = True
        loop = asyncio.get_running_loop()
        config = build_config(self._settings)
        try:
            session = await _in_daemon_thread(
                lambda: zenoh.open(config), self._settings.open_timeout, "open"
            )
        except zenoh.ZError as e:  # a busy port, a bad endpoint: say which, no traceback
            raise TransportError(f"{self._name}: cannot open the Zenoh session: {e}") from None
        finally:
            self._starting = False
        if self._closed:  # close() was called while we were opening
            session.close()
            raise TransportClosedError(f"{self._name}: closed while starting")
        self._loop = loop
        self._bridge = Bridge(loop, self._counters, self._settings.batch, self._settings.max_batch)
        self._session = session
        if self._settings.receive == "channels":
            self._channels = Channels(self)
            self._channels.pumping = loop.create_task(self._channels.pump_forever())
        _OPEN.add(self)

    async def close(self) -> None:
        """Undeclare everything and close the session; idempotent, bounded in time.

        Publications still queued are not guaranteed to leave: measured, a process
        that closed right after a few thousand puts delivered them all, but one that
        closed right after 20 000 puts to a slower receiver lost the tail. A host
        whose last message matters should wait for its acknowledgement first.
        A transport still open at interpreter exit is closed by an atexit hook.
        """
        session = self._begin_close()
        if session is None:
            return
        # session.close() undeclares subscribers, publishers and tokens (remote
        # watchers see DELETE) and joins Zenoh's tasks: done off the loop, bounded.
        try:
            await _in_daemon_thread(session.close, self._settings.close_timeout, "close")
        except TimeoutError:
            _ABANDONED.append(self._name)
            _log.warning("%s: zenoh session.close() timed out; abandoning it", self._name)

    def _begin_close(self) -> zenoh.Session | None:
        """Make the transport closed at once; return the session still to close."""
        if self._closed:
            return None
        self._closed = True
        _OPEN.discard(self)
        for sub in list(self._subs):
            sub._entry.active = False
        if self._bridge is not None:
            self._bridge.close()
        if self._channels is not None:
            self._channels.close()
        session, self._session = self._session, None
        self._publishers.clear()
        self._subs.clear()
        self._tokens.clear()
        self._counters.subscriptions = 0
        self._counters.tokens = 0
        return session

    def _close_at_exit(self) -> None:
        session = self._begin_close()
        if session is None:
            return
        closer = threading.Thread(target=session.close, name="distarch-close", daemon=True)
        closer.start()
        closer.join(self._settings.close_timeout)

    def publish(self, key: str, payload: bytes, *, local: bool = True) -> None:
        """Put *payload* on *key*: reliable, with the session's congestion control
        (:attr:`ZenohSettings.congestion`: by default a full link's queue drops the
        message for that link rather than block the caller).

        A publisher is declared once per key and reused (distarch's key set is
        small and fixed).
        """
        session = self._check_open()
        pub = self._publishers.get((key, local))
        if pub is None:
            keys.validate_keyexpr(key)
            # REMOTE: Zenoh skips its own subscribers, and with them a callback run
            # inside put() and a loop wake-up per own message.
            pub = session.declare_publisher(
                key,
                congestion_control=(
                    zenoh.CongestionControl.BLOCK
                    if self._settings.congestion == "block"
                    else zenoh.CongestionControl.DROP
                ),
                allowed_destination=None if local else zenoh.Locality.REMOTE,
            )
            self._publishers[(key, local)] = pub
        pub.put(payload)
        self._counters.published += 1

    def subscribe(self, keyexpr: str, handler: PayloadHandler) -> ZenohSubscription:
        """Deliver samples matching *keyexpr* to ``handler(key, payload)`` on the loop."""
        session = self._check_open()
        keys.validate_keyexpr(keyexpr)
        entry = Entry(self, handler, live=False)
        if self._channels is not None:
            fifo = session.declare_subscriber(keyexpr, zenoh.handlers.FifoChannel(CHANNEL_SIZE))
            self._channels.add(keyexpr, entry, fifo)
            return self._register(ZenohSubscription(entry, fifo, keyexpr))
        bridge = self._bridge
        assert bridge is not None
        push = bridge.push

        def on_sample(sample: zenoh.Sample) -> None:
            # Zenoh thread: copy out, hand over, nothing else.
            push(entry, str(sample.key_expr), sample.payload.to_bytes())

        sub = session.declare_subscriber(
            keyexpr, zenoh.handlers.Callback(on_sample, indirect=False)
        )
        return self._register(ZenohSubscription(entry, sub, keyexpr))

    def block(self, keyexpr: str, timeout: float | None) -> bool:
        """``receive="channels"``: take *keyexpr*'s subscription's messages on the
        loop thread, blocking it until one comes (or *timeout*, at most
        :data:`MAX_BLOCK`, or a liveliness change) if none was queued; whether a
        message was handed over.

        Their handlers run before it returns, as they would on the loop. For a host
        in lockstep, whose next step waits for that kind anyway. When it returns
        ``False`` the caller should give the loop a turn (``await asyncio.sleep(0)``):
        that runs the liveliness handlers, signals and the task that takes the other
        kinds' messages. With ``receive="loop"`` it does nothing (``False``).
        """
        if self._channels is not None and self._session is not None:
            return self._channels.block(keyexpr, timeout)
        return False

    def declare_token(self, key: str) -> ZenohToken:
        """Declare a liveliness token on *key*."""
        session = self._check_open()
        keys.validate_keyexpr(key)
        tok = ZenohToken(self, session.liveliness().declare_token(key), key)
        self._tokens.add(tok)
        self._counters.tokens += 1
        return tok

    def watch_liveliness(self, keyexpr: str, handler: LivelinessHandler) -> ZenohSubscription:
        """Report tokens matching *keyexpr* (history first) to ``handler(key, alive)``."""
        session = self._check_open()
        keys.validate_keyexpr(keyexpr)
        entry = Entry(self, handler, live=True)
        bridge = self._bridge
        assert bridge is not None
        push = bridge.push
        put = zenoh.SampleKind.PUT

        channels = self._channels

        def on_sample(sample: zenoh.Sample) -> None:
            push(entry, str(sample.key_expr), sample.kind == put)
            if channels is not None:
                channels.poke()  # a blocked loop thread must see this soon

        sub = session.liveliness().declare_subscriber(
            keyexpr, zenoh.handlers.Callback(on_sample, indirect=False), history=True
        )
        return self._register(ZenohSubscription(entry, sub, keyexpr))

    def statistics(self) -> TransportStatistics:
        """Snapshot of the counters."""
        if self._bridge is not None:
            self._counters.dropped += self._bridge.take_late()
        return self._counters.snapshot()

    # -- internals ----------------------------------------------------------------

    def _register(self, sub: ZenohSubscription) -> ZenohSubscription:
        self._subs.add(sub)
        self._counters.subscriptions += 1
        return sub

    def _check_open(self) -> zenoh.Session:
        if self._session is None:
            state = "closed" if self._closed else "not started"
            raise TransportClosedError(f"{self._name}: transport is {state}")
        return self._session

    def _session_closed(self) -> bool:
        return self._session is None

    def _require_loop(self) -> asyncio.AbstractEventLoop:
        if self._loop is None:
            raise TransportError(f"{self._name}: no event loop")
        return self._loop
