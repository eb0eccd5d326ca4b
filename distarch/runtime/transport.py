"""The narrow transport interface that the runtime's hosts are written against.

Two implementations: :class:`~distarch.runtime.zenoh_transport.ZenohTransport`
(Eclipse Zenoh, between processes) and
:class:`~distarch.runtime.memory.MemoryTransport` (one event loop, for fast
tests). A host only ever sees :class:`Transport`.

Threading contract (both implementations): every handler given to
:meth:`Transport.subscribe` or :meth:`Transport.watch_liveliness` runs on the
thread of the event loop that was running when :meth:`Transport.start` was
awaited, never inside :meth:`Transport.publish` and never on a Zenoh thread. A
handler is a plain function: it must not block; to wait for something it should
set a future or put into an ``asyncio.Queue``.

Delivery contract: publications are reliable and, per publisher, delivered in
order, as long as the link has room: on a congested, stalled or cut link Zenoh
drops rather than block the publisher (``ZenohSettings.congestion``), and the
hosts ask again for what does not come (the ``resend`` kind). A transport
delivers a session's own publications to its own matching subscribers (as Zenoh
does). A handler that raises does not stop delivery: the
error is counted in :meth:`Transport.statistics` and passed to the transport's
``on_handler_error`` callback (default: the loop's exception handler), so that a
host can turn it into a failure of its task group rather than lose it.

Readiness contract: a publication can be lost if it is made right after a remote
subscriber was declared (eclipse-zenoh/zenoh#495). Hosts therefore declare all
their subscribers *first* and their liveliness token (:func:`keys.host_token`)
*last*; a peer that has seen the token (:func:`wait_for_tokens`) can publish to
them. Measured in ``tests/runtime/test_transport_zenoh.py``: a put made inside
the liveliness handler that reports the token was delivered every time, in one
process and between processes.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from distarch.runtime import keys

__all__ = [
    "Counters",
    "ErrorHandler",
    "LivelinessHandler",
    "PayloadHandler",
    "Subscription",
    "Token",
    "Transport",
    "TransportClosedError",
    "TransportError",
    "TransportStatistics",
    "deliver",
    "run_handler",
    "wait_for_tokens",
]

PayloadHandler = Callable[[str, bytes], object]
"""Called as ``handler(key, payload)`` on the loop thread for each sample (result ignored)."""

LivelinessHandler = Callable[[str, bool], object]
"""Called as ``handler(token_key, alive)``: True when a token appears, False when it goes."""

ErrorHandler = Callable[[BaseException], object]
"""Receives an exception raised by a handler (on the loop thread)."""


class TransportError(RuntimeError):
    """A transport used wrongly or broken."""


class TransportClosedError(TransportError):
    """The transport is not started yet or already closed."""


@runtime_checkable
class Subscription(Protocol):
    """A subscription (or a liveliness watch). ``close()`` is idempotent.

    Once ``close()`` returns, its handler is never called again, even for samples
    already on their way to the loop.
    """

    def close(self) -> None:
        """Stop delivering to the handler and undeclare the subscriber."""
        ...


@runtime_checkable
class Token(Protocol):
    """A liveliness token. ``undeclare()`` is idempotent."""

    def undeclare(self) -> None:
        """Withdraw the token: watchers see ``alive=False``."""
        ...


@dataclass(frozen=True, slots=True)
class TransportStatistics:
    """A snapshot of one transport's counters (see :meth:`Transport.statistics`)."""

    published: int = 0
    """Calls of ``publish`` that were handed to the network."""
    received: int = 0
    """Samples (payloads and liveliness changes) that reached the loop thread."""
    delivered: int = 0
    """Payload handler calls made."""
    liveliness_events: int = 0
    """Liveliness handler calls made."""
    loop_wakeups: int = 0
    """Callbacks scheduled on the loop to hand samples over; below ``received``
    when batching merged a burst into one wake-up."""
    handler_errors: int = 0
    """Handler calls that raised."""
    dropped: int = 0
    """Samples that arrived for a closed subscription or transport."""
    subscriptions: int = 0
    """Subscriptions and liveliness watches open now."""
    tokens: int = 0
    """Liveliness tokens declared now."""


class Counters:
    """Mutable counters behind :class:`TransportStatistics`, for implementations.

    Only touched on the loop thread, so plain ints suffice.
    """

    __slots__ = (
        "delivered",
        "dropped",
        "handler_errors",
        "liveliness_events",
        "loop_wakeups",
        "published",
        "received",
        "subscriptions",
        "tokens",
    )

    def __init__(self) -> None:
        self.published = 0
        self.received = 0
        self.delivered = 0
        self.liveliness_events = 0
        self.loop_wakeups = 0
        self.handler_errors = 0
        self.dropped = 0
        self.subscriptions = 0
        self.tokens = 0

    def snapshot(self) -> TransportStatistics:
        """Freeze the counters into a :class:`TransportStatistics`."""
        return TransportStatistics(
            published=self.published,
            received=self.received,
            delivered=self.delivered,
            liveliness_events=self.liveliness_events,
            loop_wakeups=self.loop_wakeups,
            handler_errors=self.handler_errors,
            dropped=self.dropped,
            subscriptions=self.subscriptions,
            tokens=self.tokens,
        )


class Transport(Protocol):
    """What a host needs from the network. Implementations: Zenoh, memory."""

    @property
    def name(self) -> str:
        """A label for logs and statistics (not part of any key)."""
        ...

    async def start(self) -> None:
        """Open the session; handlers will run on the current event loop.

        Calling it again once started does nothing.
        """
        ...

    async def close(self) -> None:
        """Undeclare everything and close the session.

        Idempotent, bounded in time (never hangs), safe in a ``finally``.
        """
        ...

    def publish(self, key: str, payload: bytes, *, local: bool = True) -> None:
        """Send *payload* on the concrete key *key*, reliably, without awaiting.

        ``local=False`` keeps it from this transport's own subscribers (a host
        hands its own messages to itself directly, without a decode or a loop hop).
        Raises :class:`TransportClosedError` if not started or closed.
        """
        ...

    def subscribe(self, keyexpr: str, handler: PayloadHandler) -> Subscription:
        """Call ``handler(key, payload)`` on the loop for each sample matching *keyexpr*."""
        ...

    def declare_token(self, key: str) -> Token:
        """Declare a liveliness token on the concrete key *key*."""
        ...

    def watch_liveliness(self, keyexpr: str, handler: LivelinessHandler) -> Subscription:
        """Call ``handler(key, alive)`` on the loop for tokens matching *keyexpr*.

        Tokens alive at the time of the call are reported first (history), each
        with ``alive=True``.
        """
        ...

    def statistics(self) -> TransportStatistics:
        """An immutable snapshot of this transport's counters."""
        ...


def run_handler(
    loop: asyncio.AbstractEventLoop,
    on_error: ErrorHandler | None,
    counters: Counters,
    call: Callable[..., object],
    *args: object,
) -> None:
    """Run ``call(*args)``, one handler call; count and report an exception instead
    of raising it.

    Raising inside a loop callback would only reach the loop's exception handler
    anyway; doing it here lets us count it and let the host decide. The arguments
    are passed on rather than bound in a closure: this runs for every message.
    """
    try:
        call(*args)
    except Exception as exc:
        counters.handler_errors += 1
        if on_error is not None:
            on_error(exc)
        else:
            loop.call_exception_handler(
                {"message": "distarch transport handler raised", "exception": exc}
            )


def deliver(
    loop: asyncio.AbstractEventLoop,
    on_error: ErrorHandler | None,
    counters: Counters,
    *,
    active: bool,
    live: bool,
    handler: PayloadHandler | LivelinessHandler,
    key: str,
    value: bytes | bool,
) -> None:
    """Hand one sample (or liveliness change) to its handler on the loop thread,
    counting it; the one delivery path of every implementation."""
    if not active:
        counters.dropped += 1
        return
    counters.received += 1
    if live:
        counters.liveliness_events += 1
    else:
        counters.delivered += 1
    run_handler(loop, on_error, counters, handler, key, value)


async def wait_for_tokens(
    transport: Transport,
    keyexpr: str,
    expected: Iterable[str],
    timeout: float,
) -> None:
    """Wait until every token key in *expected* is alive, all at the same time.

    *keyexpr* is the wildcard to watch (e.g. :func:`keys.host_tokens`), every key of
    *expected* must match it. A token that disappears while waiting counts as
    missing again. Raises :class:`TimeoutError` naming the missing keys.

    Since hosts declare their token after their subscribers, returning means those
    hosts are ready to receive (see the module docstring).
    """
    wanted = frozenset(expected)
    for key in wanted:
        if not keys.intersects(keyexpr, key):
            raise ValueError(f"token key {key!r} does not match watched {keyexpr!r}")
    if not wanted:
        return
    missing = set(wanted)
    done: asyncio.Future[None] = asyncio.get_running_loop().create_future()

    def on_change(key: str, alive: bool) -> None:
        if key not in wanted:
            return
        if alive:
            missing.discard(key)
        else:
            missing.add(key)
        if not missing and not done.done():
            done.set_result(None)

    sub = transport.watch_liveliness(keyexpr, on_change)
    try:
        await asyncio.wait_for(done, timeout)
    except TimeoutError:
        raise TimeoutError(
            f"{transport.name or 'transport'}: after {timeout} s still missing tokens "
            f"{sorted(missing)}"
        ) from None
    finally:
        sub.close()
