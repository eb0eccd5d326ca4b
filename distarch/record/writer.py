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
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel

from distarch.auction import AuctionResult
from distarch.commands import Command, Rejection
from distarch.goals import BehaviorFault, GoalEvent
from distarch.runtime.codec import encode_value
from distarch.runtime.messages import auction_to_msg

from .schema import (
    PROFILE,
    TOPICS,
    AuctionRecord,
    CommandRecord,
    CycleMarker,
    EndRecord,
    FaultRecord,
    GoalRecord,
    MembershipRecord,
    MetaRecord,
    MissedRecord,
    PoseRecord,
    RefusedRecord,
    RejectedRecord,
)

if TYPE_CHECKING:
    from distarch.engine import CycleResult
    from distarch.runtime.deployment import Plan
    from distarch.runtime.reports import CycleReport, Refusal

__all__ = ["RunRecorder", "auction_record", "meta_from_plan", "pose_of"]

# Large enough that the writer never cuts a chunk by itself: one chunk per cycle.
_CHUNK_SIZE = 1 << 30


def pose_of(readings: Mapping[str, object]) -> tuple[float, float, float] | None:
    """The robot's pose ``(x, y, yaw)`` in a cycle's readings, if any.

    ``position2d`` (:class:`~distarch.devices.Odometry`) when present; else a 1-D
    ``position`` reading with an ``x`` (the corridor example), at ``y = yaw = 0``.
    """
    odo = readings.get("position2d")
    if odo is not None and all(hasattr(odo, k) for k in ("x", "y", "yaw")):
        return float(odo.x), float(odo.y), float(odo.yaw)  # type: ignore[attr-defined]
    pos = readings.get("position")
    if pos is not None and hasattr(pos, "x"):
        return float(pos.x), 0.0, 0.0
    return None


def auction_record(a: AuctionResult, t: float) -> AuctionRecord:
    """An auction result as its ``/auction`` message (via the wire conversion)."""
    m = auction_to_msg(a)
    return AuctionRecord(
        cycle=m.cycle,
        t=t,
        mutex=m.mutex,
        maxima=m.maxima,
        requests=m.bids,
        winner=m.winner,
        reason=m.reason,
    )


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


def _json(model: BaseModel) -> bytes:
    # json.dumps writes floats with repr: they read back bit for bit.
    return json.dumps(model.model_dump(mode="json"), separators=(",", ":")).encode()


class RunRecorder:
    """Writes one run's record to ``path`` (MCAP), a cycle at a time.

    ``deployment`` names what ran; ``meta`` adds the ``/meta`` fields (``world``,
    ``source``, ``settings``, ``maxima``, ``mutexes``, ``hosts`` and anything else).
    Use :meth:`write` for each :class:`~distarch.runtime.reports.CycleReport` of a
    distributed run, or :meth:`record_engine_cycle` for an in-process
    :class:`~distarch.engine.CycleResult`; then :meth:`close` (or use it as a
    context manager). Each cycle is on disk when :meth:`write` returns.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        deployment: str,
        meta: Mapping[str, Any] | None = None,
        fsync: bool = False,
        compress: bool = True,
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
            for topic, model in TOPICS.items():
                schema = json.dumps(model.model_json_schema()).encode()
                sid = self._writer.register_schema(
                    name=model.__name__, encoding="jsonschema", data=schema
                )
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
            self._emit("/meta", self.meta, 0.0, 0)
            self._sync()
        except BaseException:
            self._stream.close()
            raise
        self._closed = False
        self._wall0: float | None = None
        self._cycles = 0
        self._last: tuple[int, float] | None = None

    # -- writing ----------------------------------------------------------------------
    def _emit(self, topic: str, model: BaseModel, t: float, seq: int) -> None:
        ns = max(0, round(t * 1e9)) if math.isfinite(t) else 0
        self._writer.add_message(
            channel_id=self._channels[topic],
            log_time=ns,
            publish_time=ns,
            data=_json(model),
            sequence=seq,
        )

    def _sync(self) -> None:
        # Ends the chunk, writes it and flushes the stream to the OS.
        self._writer.flush()  # type: ignore[no-untyped-call]
        if self._fsync:
            os.fsync(self._stream.fileno())

    def write(self, report: CycleReport) -> None:
        """Record one cycle of a distributed run (the clock host's report)."""
        if self._wall0 is None:
            self._wall0 = report.tick_wall
        self._write_cycle(
            report.cycle,
            report.t,
            report.readings,
            report.auctions,
            report.events,
            report.applied,
            report.applied_elsewhere,
            report.rejected,
            report.faults,
            report.missed,
            report.tick_wall - self._wall0,
            membership=(report.members, report.joined, report.gone),
            refused=report.refused,
        )

    def record_engine_cycle(self, result: CycleResult, readings: Mapping[str, object]) -> None:
        """Record one cycle of an in-process run: the engine's result and the
        snapshot's readings (for the pose)."""
        self._write_cycle(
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

    def _write_cycle(
        self,
        n: int,
        t: float,
        readings: Mapping[str, object],
        auctions: Mapping[str, AuctionResult],
        events: Iterable[GoalEvent],
        applied: Mapping[str, Command],
        applied_elsewhere: Mapping[str, str],
        rejected: Iterable[Rejection],
        faults: Iterable[BehaviorFault],
        missed: Mapping[str, tuple[str, ...]],
        wall: float | None = None,
        membership: tuple[Iterable[str], Iterable[str], Iterable[str]] | None = None,
        refused: Iterable[Refusal] = (),
    ) -> None:
        if self._closed:
            raise ValueError(f"record {self.path} is closed")
        for a in auctions.values():
            self._emit("/auction", auction_record(a, t), t, n)
        for e in events:
            self._emit("/goals", GoalRecord(cycle=n, t=t, goal=e.goal, event=e.event), t, n)
        pose = pose_of(readings)
        if pose is not None:
            x, y, yaw = pose
            self._emit("/pose", PoseRecord(cycle=n, t=t, x=x, y=y, yaw=yaw), t, n)
        owners: dict[str, str | None] = {m: None for m in auctions}
        for m, c in applied.items():
            owners[m] = c.behavior
            rec = CommandRecord(
                cycle=n,
                t=t,
                mutex=m,
                behavior=c.behavior,
                via=c.via,
                payload=encode_value(c.payload),
            )
            self._emit("/commands", rec, t, n)
        for m, b in applied_elsewhere.items():
            if m in applied:
                continue
            owners[m] = b
            rec = CommandRecord(
                cycle=n, t=t, mutex=m, behavior=b, via=None, payload=None, local=False
            )
            self._emit("/commands", rec, t, n)
        for r in rejected:
            self._emit(
                "/rejected",
                RejectedRecord(
                    cycle=n,
                    t=t,
                    mutex=r.command.mutex,
                    behavior=r.command.behavior,
                    reason=str(r.reason),
                ),
                t,
                n,
            )
        for f in faults:
            self._emit(
                "/faults",
                FaultRecord(cycle=n, t=t, behavior=f.behavior, hook=f.hook, error=f.error),
                t,
                n,
            )
        for ref in refused:
            refusal = RefusedRecord(
                cycle=n,
                t=t,
                host=ref.host,
                reason=ref.reason,
                sender=ref.sender,
                count=ref.count,
                detail=ref.detail,
            )
            self._emit("/refused", refusal, t, n)
        for phase, hosts in missed.items():
            self._emit("/missed", MissedRecord(cycle=n, t=t, phase=phase, hosts=list(hosts)), t, n)
        if membership is not None:
            members, joined, gone = (list(x) for x in membership)
            if n == 0 or joined or gone:
                change = MembershipRecord(cycle=n, t=t, members=members, joined=joined, gone=gone)
                self._emit("/membership", change, t, n)
        winners = {m: a.winner for m, a in auctions.items()}
        self._emit(
            "/cycle", CycleMarker(cycle=n, t=t, winners=winners, owners=owners, wall=wall), t, n
        )
        self._sync()
        self._cycles += 1
        self._last = (n, t)

    # -- closing ----------------------------------------------------------------------
    def close(self, reason: str | None = None) -> None:
        """Write ``/end``, the summary and the footer, and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            last_cycle, last_t = self._last if self._last is not None else (None, None)
            end = EndRecord(cycles=self._cycles, last_cycle=last_cycle, t=last_t, reason=reason)
            self._emit("/end", end, last_t or 0.0, last_cycle or 0)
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
