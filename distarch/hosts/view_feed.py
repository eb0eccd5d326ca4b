"""The clock host's feed to viewers: each cycle's record, while a viewer subscribes.

``distarch host`` hangs one on the clock's ``on_cycle``, after the record is written:
the record's messages of the cycle (the very bytes just written, or, with no record,
built for the viewer only) go out on the ``observe`` kind
(:class:`~distarch.runtime.observe.ObservePublisher`: nothing is built or sent while
no viewer subscribes; a put drops rather than waits). The feed never raises into the
run: a fault here is logged once and the robot goes on.
"""

from __future__ import annotations

import functools
import logging
import time
from typing import TYPE_CHECKING

from distarch.record.channels import Message, RecordChannels
from distarch.record.live import encode_observed
from distarch.record.schema import MetaRecord
from distarch.record.writer import meta_from_plan
from distarch.runtime.observe import ObservePublisher
from distarch.runtime.trust import host_trust

if TYPE_CHECKING:
    from distarch.record.writer import RunRecorder
    from distarch.runtime.deployment import Plan
    from distarch.runtime.reports import CycleReport
    from distarch.runtime.transport import Transport

__all__ = ["ViewFeed"]

log = logging.getLogger("distarch.hosts")


class ViewFeed:
    """Publishes the clock's cycle records to viewers (call it with each report)."""

    def __init__(
        self,
        plan: Plan,
        host: str,
        transport: Transport,
        recorder: RunRecorder | None = None,
    ) -> None:
        signer, _, _ = host_trust(plan, host)
        self.publisher = ObservePublisher(transport, plan.name, host, signer=signer)
        self._plan = plan
        self._host = host
        self._channels = recorder.messages if recorder is not None else None
        self._failed = False
        self.cycles = 0
        """Cycles sent to viewers."""
        self.seconds = 0.0
        """Time the clock's loop spent on them (building them without a record, and
        queueing them: packing, signing and putting are on the publisher's thread)."""

    def __call__(self, report: CycleReport, written: list[Message] | None = None) -> None:
        """Send cycle ``report`` if a viewer subscribes (``written``: its messages as
        the record just got them, else they are built here)."""
        if not self.publisher.wanted:
            return
        t0 = time.perf_counter()
        try:
            messages = written
            if messages is None:
                if self._channels is None:
                    meta = MetaRecord(deployment=self._plan.name, **meta_from_plan(self._plan))
                    self._channels = RecordChannels(meta)
                messages = self._channels.report(report)
            # Packed (and signed) on the publisher's thread, not the clock's loop.
            self.publisher.publish(
                functools.partial(encode_observed, self._host, report.cycle, report.t, messages)
            )
            self.cycles += 1
            self.seconds += time.perf_counter() - t0
        except Exception as e:  # a viewer's feed must never stop the robot
            if not self._failed:
                self._failed = True
                log.warning(
                    "%s: the viewers' feed failed (%s: %s)", self._host, type(e).__name__, e
                )

    async def wait(self, timeout: float) -> bool:
        """Wait (once, before the run) up to ``timeout`` s for a viewer's subscriber."""
        ok = await self.publisher.wait_matched(timeout)
        if not ok:
            print(f"no viewer subscribed within {timeout:g} s; running without", flush=True)
        return ok

    def summary(self) -> str | None:
        """A line on what the viewers cost the clock (``None``: no viewer listened)."""
        if not self.cycles:
            return None
        us = 1e6 * self.seconds / self.cycles
        pub = self.publisher
        return (
            f"  viewers: {self.cycles} cycles sent, {us:.0f} us per cycle on the clock"
            f" ({pub.dropped} dropped, sender behind; {pub.failed} failed)"
        )

    def close(self, flush: float = 2.0) -> None:
        """Send what is queued (for ``flush`` seconds at most: the run's last cycles)
        and undeclare the publisher."""
        self.publisher.flush(flush)
        self.publisher.close()
