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
  that dies takes its link with it (its subscriber goes, the clock stops sending).

Only a Zenoh transport has matching status; on another transport (the in-memory one
of the tests) nothing is published.
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

import zenoh

from . import keys
from .keys import Kind
from .signing import Signer
from .transport import Transport

__all__ = ["ObservePublisher"]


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
        self._pub: Any = None
        self._listener: Any = None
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

    def publish(self, payload: bytes) -> None:
        """Put ``payload`` (signed when signing is on) if a viewer subscribes; never
        raises and never waits for a viewer."""
        if self._pub is None or not self._matched:
            return
        body = payload if self._signer is None else self._signer.sign(self.key, payload)
        try:
            self._pub.put(body)
        except zenoh.ZError:
            self.failed += 1
            return
        self.published += 1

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
        """Undeclare the listener and the publisher (idempotent; the session's close
        does it too)."""
        listener, pub = self._listener, self._pub
        self._listener = self._pub = None
        self._matched = False
        for thing in (listener, pub):
            if thing is not None:
                with contextlib.suppress(zenoh.ZError):
                    thing.undeclare()
