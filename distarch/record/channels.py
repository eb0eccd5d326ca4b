"""A run's messages, channel by channel: what the record holds and the live view shows.

One place turns a cycle (the clock host's :class:`~distarch.runtime.reports.CycleReport`,
or an in-process engine's result) into the messages of the record's channels
(:data:`~distarch.record.schema.TOPICS`) and of the scene's
(:data:`~distarch.record.scene.SCENE_TOPICS`). :class:`~distarch.record.writer.RunRecorder`
writes them to MCAP; the clock publishes the same bytes to viewers
(:mod:`distarch.record.live`), which serve them on a Foxglove WebSocket
(:mod:`distarch.view`). So the record and the live view have the same channels, the
same schemas and the same messages, by construction.

A message here is ``(topic, log time in ns, JSON bytes)``; :data:`CHANNELS` gives
every topic's schema (name, JSON Schema).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from functools import cache
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel

from distarch.auction import AuctionResult
from distarch.commands import Command, Rejection
from distarch.goals import BehaviorFault, GoalEvent
from distarch.runtime.codec import encode_value
from distarch.runtime.messages import auction_to_msg

from .scene import SCENE_TOPICS, SceneBuilder, load_world, schema_name
from .schema import (
    TOPICS,
    AuctionRecord,
    CommandRecord,
    CycleMarker,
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
    from distarch.runtime.reports import CycleReport, Refusal

__all__ = [
    "CHANNELS",
    "Message",
    "RecordChannels",
    "auction_record",
    "channel_schemas",
    "encode",
    "pose_of",
]

Message = tuple[str, int, bytes]
"""``(topic, log time in ns, JSON bytes)``: one message of a channel."""


@cache
def channel_schemas() -> dict[str, tuple[str, bytes]]:
    """Topic -> (schema name, JSON Schema): the record's channels, then the scene's."""
    out: dict[str, tuple[str, bytes]] = {}
    for topic, model in {**TOPICS, **SCENE_TOPICS}.items():
        out[topic] = (schema_name(model), json.dumps(model.model_json_schema()).encode())
    return out


CHANNELS: tuple[str, ...] = (*TOPICS, *SCENE_TOPICS)
"""Every channel of a record and of the live view, in the order they are declared."""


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


def _ns(t: float) -> int:
    return max(0, round(t * 1e9)) if math.isfinite(t) else 0


def encode(topic: str, message: BaseModel | dict[str, Any] | bytes, t: float) -> Message:
    """One message (a model, plain JSON data, or JSON already written) as JSON at log
    time ``t`` (``json.dumps`` writes floats with ``repr``: they read back bit for bit)."""
    if isinstance(message, bytes):
        return topic, _ns(t), message
    data = message.model_dump(mode="json") if isinstance(message, BaseModel) else message
    return topic, _ns(t), json.dumps(data, separators=(",", ":")).encode()


class RecordChannels:
    """Turns a run into its channels' messages, cycle by cycle.

    ``scene=False`` leaves the scene's channels out. The scene's world comes from
    ``meta.world`` (a simulator world file), when it loads.
    """

    def __init__(self, meta: MetaRecord, *, scene: bool = True) -> None:
        self.meta = meta
        self._scene = SceneBuilder(load_world(meta.world)) if scene else None
        self._wall0: float | None = None

    def opening(self) -> list[Message]:
        """Before the first cycle: ``/meta``, and the scene's world."""
        out = [encode("/meta", self.meta, 0.0)]
        if self._scene is not None:
            out += [encode(topic, m, 0.0) for topic, m in self._scene.opening()]
        return out

    def report(self, report: CycleReport) -> list[Message]:
        """The messages of one cycle of a distributed run (the clock host's report)."""
        if self._wall0 is None:
            self._wall0 = report.tick_wall
        return self.cycle(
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

    def cycle(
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
    ) -> list[Message]:
        """The messages of cycle ``n``, ``/cycle`` last (the cycle's marker)."""
        out: list[tuple[str, BaseModel | dict[str, Any] | bytes]] = []
        for a in auctions.values():
            out.append(("/auction", auction_record(a, t)))
        for e in events:
            out.append(("/goals", GoalRecord(cycle=n, t=t, goal=e.goal, event=e.event)))
        pose = pose_of(readings)
        if pose is not None:
            x, y, yaw = pose
            out.append(("/pose", PoseRecord(cycle=n, t=t, x=x, y=y, yaw=yaw)))
        owners: dict[str, str | None] = {m: None for m in auctions}
        for m, c in applied.items():
            owners[m] = c.behavior
            payload = encode_value(c.payload)
            rec = CommandRecord(
                cycle=n, t=t, mutex=m, behavior=c.behavior, via=c.via, payload=payload
            )
            out.append(("/commands", rec))
        for m, b in applied_elsewhere.items():
            if m in applied:
                continue
            owners[m] = b
            rec = CommandRecord(
                cycle=n, t=t, mutex=m, behavior=b, via=None, payload=None, local=False
            )
            out.append(("/commands", rec))
        for r in rejected:
            c = r.command
            why = str(r.reason)
            out.append(
                (
                    "/rejected",
                    RejectedRecord(cycle=n, t=t, mutex=c.mutex, behavior=c.behavior, reason=why),
                )
            )
        for f in faults:
            out.append(
                (
                    "/faults",
                    FaultRecord(cycle=n, t=t, behavior=f.behavior, hook=f.hook, error=f.error),
                )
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
            out.append(("/refused", refusal))
        for phase, hosts in missed.items():
            out.append(("/missed", MissedRecord(cycle=n, t=t, phase=phase, hosts=list(hosts))))
        if membership is not None:
            members, joined, gone = (list(x) for x in membership)
            if n == 0 or joined or gone:
                change = MembershipRecord(cycle=n, t=t, members=members, joined=joined, gone=gone)
                out.append(("/membership", change))
        if self._scene is not None:
            bidders = (b.behavior for a in auctions.values() for b in a.bids)
            out += self._scene.cycle(t, n, pose, readings, owners, bidders)
        winners = {m: a.winner for m, a in auctions.items()}
        out.append(("/cycle", CycleMarker(cycle=n, t=t, winners=winners, owners=owners, wall=wall)))
        return [encode(topic, m, t) for topic, m in out]
