"""The clock's line to viewers: the ``observe`` kind, put only while someone listens.

A viewer (``distarch view``) is no member of the deployment: it declares no liveliness
token, says no hello, and is in nobody's audience; it only subscribes to
``distarch/<dep>/observe/<clock>``. The clock host publishes each cycle's record there
(:mod:`distarch.record.live` builds the payload) through one Zenoh publisher that

* has a matching listener: while no subscriber matches, :attr:`ObservePublisher.wanted`
  is false and the clock builds and sends nothing (a run without a viewer pays one
  attribute read per cycle);
* drops rather than blocks (``CongestionControl.DROP``), at a low priority
  (``DATA_LOW``: behind every protocol message on a shared link), to remote
  subscribers only: a slow viewer loses cycles, it never holds the robot; a viewer
  that dies takes its link with it (its subscriber goes, the clock stops sending);
* puts from a thread of its own: the clock's loop only appends the cycle to a short
  queue (:data:`QUEUE` cycles; the oldest goes when the sender is behind). Measured
  under load, a put of a cycle's record (5 KB) took the calling thread 0.35-1.2 ms: with
  ``DROP``, Zenoh waits up to its ``wait_before_drop`` (1 ms) for room in the link's
  low-priority queue while its own threads are slow to empty it; Zenoh releases the
  GIL meanwhile, so on a thread of its own that wait costs the loop nothing. The
  payload (packing, signing) is made on that thread too.

Only a Zenoh transport has matching status; on another transport (the in-memory one
of the tests) nothing is published.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

import zenoh

from . import keys
from .keys import Kind
from .signing import Signer
from .transport import Transport

__all__ = ["QUEUE", "ObservePublisher"]

QUEUE = 8
"""Cycles waiting for the sender thread at most (then the oldest is dropped)."""


class ObservePublisher:
    """Publishes the clock's cycle records to viewers while at least one subscribes.

    Make it once ``transport`` is started (it declares its publisher on the session).
    """

    def __init__(
        self,
        transport: Transport,
        deployment: str,
        clock: str,
        *,
        signer: Signer | None = None,
    ) -> None:
        self.key = keys.key(deployment, Kind.OBSERVE, clock)
        self._signer = signer
        self._matched = False
        self._changed: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.published = 0
        """Cycles published (while a viewer subscribed)."""
        self.failed = 0
        """Puts that Zenoh refused (a session closing under us): counted, not raised."""
        self.dropped = 0
        """Cycles dropped before the put because the sender thread was behind."""
        self._pub: Any = None
        self._listener: Any = None
        self._queue: deque[Callable[[], bytes]] = deque()
        self._ready = threading.Condition()
        self._closed = False
        self._busy = False
        self._thread: threading.Thread | None = None
        session = getattr(transport, "session", None)
        if not isinstance(session, zenoh.Session):
            return
        with contextlib.suppress(RuntimeError):
            self._loop = asyncio.get_running_loop()
            self._changed = asyncio.Event()
        self._pub = session.declare_publisher(
            self.key,
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.DATA_LOW,
            allowed_destination=zenoh.Locality.REMOTE,
        )
        # On Zenoh's thread, without a Python thread of its own (the exit hang).
        self._listener = self._pub.declare_matching_listener(
            zenoh.handlers.Callback(self._on_matching, indirect=False)
        )
        self._matched = bool(self._pub.matching_status.matching)
        self._thread = threading.Thread(target=self._send, name="distarch-observe", daemon=True)
        self._thread.start()

    def _on_matching(self, status: Any) -> None:
        # Zenoh's thread: a bool store, and a wake-up for wait_matched.
        self._matched = bool(status.matching)
        if self._loop is not None and self._changed is not None:
            with contextlib.suppress(RuntimeError):  # the loop closed: nobody waits
                self._loop.call_soon_threadsafe(self._changed.set)

    @property
    def wanted(self) -> bool:
        """A viewer subscribes now: a cycle's record is worth building."""
        return self._matched

    def publish(self, payload: bytes | Callable[[], bytes]) -> None:
        """Put ``payload`` (or what it makes, on the sender thread), signed when signing
        is on, if a viewer subscribes; never raises and never waits for a viewer."""
        if self._pub is None or not self._matched:
            return
        make = payload if callable(payload) else (lambda: payload)
        with self._ready:
            if len(self._queue) >= QUEUE:
                self._queue.popleft()
                self.dropped += 1
            self._queue.append(make)
            self._ready.notify()

    def flush(self, timeout: float = 5.0) -> bool:
        """Wait until every cycle published so far is put; whether they are."""
        with self._ready:
            return self._ready.wait_for(
                lambda: (not self._queue and not self._busy) or self._closed, timeout
            )

    def _send(self) -> None:
        # The sender thread: make, sign and put each queued cycle, in order.
        while True:
            with self._ready:
                self._ready.wait_for(lambda: self._queue or self._closed)
                if self._closed:
                    return
                make = self._queue.popleft()
                self._busy = True
            try:
                payload = make()
                if self._signer is not None:
                    payload = self._signer.sign(self.key, payload)
                pub = self._pub
                if pub is not None:
                    pub.put(payload)
                    self.published += 1
            except Exception:  # zenoh's refusal (a closing session), a payload that failed
                self.failed += 1
            with self._ready:
                self._busy = False
                self._ready.notify_all()

    async def wait_matched(self, timeout: float) -> bool:
        """Wait up to ``timeout`` seconds for a viewer's subscriber; whether one came.

        Only ``distarch run --view`` waits, once, before the clock joins the run (so
        that the view it started shows cycle 0); no cycle ever waits for a viewer.
        """
        if self._pub is None or self._changed is None:
            return False
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        while not self._matched:
            left = end - loop.time()
            if left <= 0:
                return False
            self._changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._changed.wait(), left)
        return True

    def close(self) -> None:
        """Stop the sender thread and undeclare the listener and the publisher
        (idempotent; the session's close undeclares them too)."""
        with self._ready:
            self._closed = True
            self._queue.clear()
            self._ready.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(2.0)
        listener, pub = self._listener, self._pub
        self._listener = self._pub = None
        self._matched = False
        for thing in (listener, pub):
            if thing is not None:
                with contextlib.suppress(zenoh.ZError):
                    thing.undeclare()
