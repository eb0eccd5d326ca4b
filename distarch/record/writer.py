"""Write a run record (MCAP, JSON messages) as the run goes.

Crash safety: every cycle's messages go into one MCAP chunk of their own, and the
chunk is written and flushed to the operating system at the end of the cycle
(:meth:`mcap.writer.Writer.flush`). A writer that is killed (SIGKILL, a crash)
leaves a file without summary or footer whose data section holds every cycle
written before the kill, each whole; :func:`distarch.record.reader.read_record`
reads such a file up to its last complete chunk. A chunk is either complete or
ignored, so a cycle is never half recorded. The flush reaches the OS page cache,
which survives the process; ``fsync=True`` also forces it to disk every cycle
(against power loss, at a cost).

``mcap`` is imported when a recorder is made, so ``import distarch.record`` stays light.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from .channels import (
    CHANNELS,
    Message,
    RecordChannels,
    auction_record,
    channel_schemas,
    encode,
    pose_of,
)
from .schema import PROFILE, EndRecord, MetaRecord

if TYPE_CHECKING:
    from distarch.engine import CycleResult
    from distarch.runtime.deployment import Plan
    from distarch.runtime.reports import CycleReport

__all__ = ["RunRecorder", "auction_record", "meta_from_plan", "pose_of"]

# Large enough that the writer never cuts a chunk by itself: one chunk per cycle.
_CHUNK_SIZE = 1 << 30


def meta_from_plan(plan: Plan, **extra: Any) -> dict[str, Any]:
    """The ``/meta`` fields of a deployment: file, world (absolute), settings, hosts."""
    spec = plan.spec
    world = None if spec.world is None else str((Path(plan.base) / spec.world).resolve())
    meta: dict[str, Any] = {
        "source": str(Path(plan.source).resolve()) if Path(plan.source).exists() else plan.source,
        "world": world,
        "maxima": str(spec.maxima.value),
        "settings": spec.cycle.model_dump(mode="json"),
        "mutexes": list(plan.mutexes),
        "hosts": list(plan.host_names),
        "clock": plan.clock,
    }
    meta.update(extra)
    return meta


class RunRecorder:
    """Writes one run's record to ``path`` (MCAP), a cycle at a time.

    ``deployment`` names what ran; ``meta`` adds the ``/meta`` fields (``world``,
    ``source``, ``settings``, ``maxima``, ``mutexes``, ``hosts`` and anything else).
    Use :meth:`write` for each :class:`~distarch.runtime.reports.CycleReport` of a
    distributed run, or :meth:`record_engine_cycle` for an in-process
    :class:`~distarch.engine.CycleResult`; then :meth:`close` (or use it as a
    context manager). Each cycle is on disk when :meth:`write` returns.

    The messages are those of :class:`~distarch.record.channels.RecordChannels`: the
    record's channels and, unless ``scene=False``, the scene's in Foxglove's schemas
    (:mod:`distarch.record.scene`).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        deployment: str,
        meta: Mapping[str, Any] | None = None,
        fsync: bool = False,
        compress: bool = True,
        scene: bool = True,
    ) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self._fsync = fsync
        self._stream = open(self.path, "wb")  # noqa: SIM115 (closed by close())
        try:
            try:
                import zstandard  # noqa: F401

                compression = CompressionType.ZSTD if compress else CompressionType.NONE
            except ImportError:  # pragma: no cover - zstandard comes with mcap's extras
                compression = CompressionType.NONE
            self._writer = Writer(self._stream, chunk_size=_CHUNK_SIZE, compression=compression)
            self._writer.start(profile=PROFILE, library="distarch")
            self._channels: dict[str, int] = {}
            schemas = channel_schemas()
            for topic in CHANNELS:
                name, schema = schemas[topic]
                sid = self._writer.register_schema(name=name, encoding="jsonschema", data=schema)
                self._channels[topic] = self._writer.register_channel(
                    topic=topic, message_encoding="json", schema_id=sid
                )
            created = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
            self.meta = MetaRecord(deployment=deployment, created=created, **dict(meta or {}))
            self._writer.add_metadata(
                "distarch",
                {
                    k: v if isinstance(v, str) else json.dumps(v)
                    for k, v in self.meta.model_dump(mode="json").items()
                },
            )
            self.messages = RecordChannels(self.meta, scene=scene)
            """What turns each cycle into its messages (the live view publishes the same)."""
            self._put(self.messages.opening(), 0)
            self._sync()
        except BaseException:
            self._stream.close()
            raise
        self._closed = False
        self._cycles = 0
        self._last: tuple[int, float] | None = None

    # -- writing ----------------------------------------------------------------------
    def _put(self, messages: Iterable[Message], seq: int) -> None:
        add = self._writer.add_message
        for topic, ns, data in messages:
            add(
                channel_id=self._channels[topic],
                log_time=ns,
                publish_time=ns,
                data=data,
                sequence=seq,
            )

    def _sync(self) -> None:
        # Ends the chunk, writes it and flushes the stream to the OS.
        self._writer.flush()  # type: ignore[no-untyped-call]
        if self._fsync:
            os.fsync(self._stream.fileno())

    def write(self, report: CycleReport) -> list[Message]:
        """Record one cycle of a distributed run (the clock host's report); returns the
        cycle's messages as written."""
        return self._write(report.cycle, report.t, self.messages.report(report))

    def record_engine_cycle(
        self, result: CycleResult, readings: Mapping[str, object]
    ) -> list[Message]:
        """Record one cycle of an in-process run: the engine's result and the
        snapshot's readings (for the pose); returns the cycle's messages."""
        msgs = self.messages.cycle(
            result.cycle,
            result.t,
            readings,
            result.auctions,
            result.events,
            result.applied,
            {},
            result.rejected,
            result.faults,
            {},
        )
        return self._write(result.cycle, result.t, msgs)

    def _write(self, n: int, t: float, messages: list[Message]) -> list[Message]:
        if self._closed:
            raise ValueError(f"record {self.path} is closed")
        self._put(messages, n)
        self._sync()
        self._cycles += 1
        self._last = (n, t)
        return messages

    # -- closing ----------------------------------------------------------------------
    def close(self, reason: str | None = None) -> None:
        """Write ``/end``, the summary and the footer, and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            last_cycle, last_t = self._last if self._last is not None else (None, None)
            end = EndRecord(cycles=self._cycles, last_cycle=last_cycle, t=last_t, reason=reason)
            self._put([encode("/end", end, last_t or 0.0)], last_cycle or 0)
            self._writer.finish()  # type: ignore[no-untyped-call]
            self._stream.flush()
            if self._fsync:
                os.fsync(self._stream.fileno())
        finally:
            self._stream.close()

    @property
    def cycles(self) -> int:
        """Cycles written so far."""
        return self._cycles

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close(None if exc is None else f"{type(exc).__name__}: {exc}")
