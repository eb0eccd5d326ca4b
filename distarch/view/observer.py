"""The Zenoh side of the live view: the clock's cycle records, checked and decoded.

An :class:`Observer` subscribes to ``distarch/<dep>/observe/<clock>`` and nothing else:
it declares no liveliness token, says no hello, sends nothing; the hosts never learn
of it. Each payload is checked (the clock's signature when the deployment signs,
:mod:`distarch.record.live`'s shape) and handed to ``on_cycle`` on the event loop;
anything else is counted and dropped.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass

from distarch.record.live import Observed, ObservedError, decode_observed
from distarch.runtime import keys
from distarch.runtime.keys import Kind
from distarch.runtime.signing import SignatureError, Verifier
from distarch.runtime.transport import Subscription, Transport

__all__ = ["Observer", "ObserverStatistics"]


@dataclass
class ObserverStatistics:
    """What the observer received."""

    cycles: int = 0
    """Cycles received and handed on."""
    refused: int = 0
    """Payloads refused: not signed by the clock, or not a cycle's record."""
    missed: int = 0
    """Cycles skipped between two received (a slow link dropped them)."""
    runs: int = 1
    """Runs seen (a cycle number lower than the last one starts a new run)."""
    last: int | None = None
    """The last cycle received."""


class Observer:
    """Hands each cycle the clock publishes for viewers to ``on_cycle``.

    ``on_new_run`` is called before the first cycle of a run that starts again (the
    clock restarted: its cycle numbers went back).
    """

    def __init__(
        self,
        transport: Transport,
        deployment: str,
        clock: str,
        on_cycle: Callable[[Observed], None],
        *,
        verifier: Verifier | None = None,
        on_new_run: Callable[[], None] | None = None,
    ) -> None:
        self.clock = clock
        self.key = keys.key(deployment, Kind.OBSERVE, clock)
        self.statistics = ObserverStatistics()
        self._verifier = verifier
        self._on_cycle = on_cycle
        self._on_new_run = on_new_run
        self._last_arrival = time.monotonic()
        self._sub: Subscription = transport.subscribe(self.key, self._on_sample)

    def _on_sample(self, key: str, payload: bytes) -> None:
        self._last_arrival = time.monotonic()
        st = self.statistics
        body = payload
        if self._verifier is not None:
            try:
                body = self._verifier.open(self.clock, key, payload)
            except SignatureError:
                st.refused += 1
                return
        try:
            observed = decode_observed(body)
        except ObservedError:
            st.refused += 1
            return
        if observed.host != self.clock:
            st.refused += 1
            return
        if st.last is not None:
            if observed.cycle <= st.last:
                st.runs += 1
                if self._on_new_run is not None:
                    self._on_new_run()
            else:
                st.missed += observed.cycle - st.last - 1
        st.last = observed.cycle
        st.cycles += 1
        self._on_cycle(observed)

    async def quiet(self, seconds: float, *, limit: float) -> None:
        """Return once no payload has come for ``seconds`` (or after ``limit`` s)."""
        end = time.monotonic() + limit
        while (now := time.monotonic()) < end:
            left = self._last_arrival + seconds - now
            if left <= 0:
                return
            await asyncio.sleep(min(left, end - now))  # a deadline, not a wait for an event

    def close(self) -> None:
        """Stop listening."""
        self._sub.close()
