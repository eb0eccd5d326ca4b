"""Read a run record back: per-cycle auctions (as core ``AuctionResult``), goal
events, poses, commands.

The reader is tolerant of a record cut short (its writer was killed, the disk
filled): it reads the file up to its last complete MCAP record and keeps every
cycle whose messages all made it (a cycle is one chunk, see
:mod:`distarch.record.writer`). Anything else -- a missing or empty file, not MCAP,
a chunk whose checksum fails, a message that is not what its channel says --
raises :class:`RecordError` with a one-line reason.
"""

from __future__ import annotations

import io
import json
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from distarch.auction import AuctionResult
from distarch.errors import DistarchError
from distarch.goals import BehaviorFault, GoalEvent
from distarch.runtime.messages import AuctionMsg, auction_from_msg

from .schema import (
    FORMAT_VERSION,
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

__all__ = ["CycleRecord", "Record", "RecordBuilder", "RecordError", "parse_message", "read_record"]

_MAGIC = bytes((137, 77, 67, 65, 80, 48, 13, 10))
_FOOTER = 0x02
_CHANNEL = 0x04
_MESSAGE = 0x05
_CHUNK = 0x06
_DATA_END = 0x0F
_OPCODES = frozenset(range(0x01, 0x11))


MAX_RECORD_BYTES = 1 << 30
"""The largest record read (1 GiB: about a million cycles of experiment A's size)."""


class RecordError(DistarchError):
    """A record that cannot be read (missing, empty, not MCAP, corrupt, not distarch's)."""


@dataclass(frozen=True)
class CycleRecord:
    """Everything recorded of one cycle."""

    cycle: int
    t: float
    auctions: dict[str, AuctionResult]
    """Mutex -> its auction, rebuilt as the core's result (``.explain()`` works)."""
    events: tuple[GoalEvent, ...]
    pose: PoseRecord | None
    applied: dict[str, CommandRecord]
    """Mutex -> the command its actuator applied."""
    rejected: tuple[RejectedRecord, ...]
    faults: tuple[BehaviorFault, ...]
    missed: dict[str, tuple[str, ...]]
    marker: CycleMarker
    joined: tuple[str, ...] = ()
    """Hosts admitted at this cycle (restarted, or back after being gone)."""
    gone: tuple[str, ...] = ()
    """Hosts declared gone before this cycle."""
    refused: tuple[RefusedRecord, ...] = ()
    """Messages the hosts refused, as reported this cycle."""

    def owner(self, mutex: str) -> str | None:
        """The behavior whose command the actuator behind ``mutex`` applied."""
        return self.marker.owners.get(mutex)

    def winner(self, mutex: str) -> str | None:
        """The award's winner at ``mutex`` (``None``: no auction or no requests)."""
        a = self.auctions.get(mutex)
        return None if a is None else a.winner


@dataclass(frozen=True)
class Record:
    """A run record, read back."""

    path: Path
    meta: MetaRecord
    cycles: tuple[CycleRecord, ...]
    end: EndRecord | None
    """``/end``: present when the recorder was closed; ``None`` for a run cut short."""
    finished: bool
    """The file has its footer (the writer finished it)."""
    dropped_bytes: int = 0
    """Bytes after the last complete MCAP record (an incomplete chunk), ignored."""
    _index: dict[int, int] = field(default_factory=dict, repr=False, compare=False)

    @property
    def complete(self) -> bool:
        """The recorder was closed normally (``/end`` and footer present)."""
        return self.end is not None and self.finished

    @property
    def deployment(self) -> str:
        return self.meta.deployment

    @property
    def mutexes(self) -> tuple[str, ...]:
        """Every mutex with an auction in the record, in order of first appearance."""
        seen: dict[str, None] = dict.fromkeys(self.meta.mutexes)
        for c in self.cycles:
            seen.update(dict.fromkeys(c.auctions))
        return tuple(m for m in seen if any(m in c.auctions for c in self.cycles))

    def cycle(self, n: int) -> CycleRecord:
        """Cycle ``n``; :class:`RecordError` when the record does not hold it."""
        i = self._index.get(n)
        if i is None:
            span = (
                f"cycles {self.cycles[0].cycle}..{self.cycles[-1].cycle}"
                if self.cycles
                else "no cycles"
            )
            raise RecordError(f"{self.path}: no cycle {n} in the record ({span})")
        return self.cycles[i]

    def auction(self, n: int, mutex: str) -> AuctionResult:
        """The auction of ``mutex`` in cycle ``n``; :class:`RecordError` if absent."""
        c = self.cycle(n)
        a = c.auctions.get(mutex)
        if a is None:
            have = ", ".join(c.auctions) or "none"
            raise RecordError(f"{self.path}: no auction of mutex {mutex!r} in cycle {n} ({have})")
        return a

    @property
    def events(self) -> list[GoalEvent]:
        """Every goal event, in order."""
        return [e for c in self.cycles for e in c.events]

    @property
    def poses(self) -> list[PoseRecord]:
        """The pose of every cycle that has one."""
        return [c.pose for c in self.cycles if c.pose is not None]

    def owners(self, mutex: str) -> list[str | None]:
        """The applied command's behavior at ``mutex``, per cycle."""
        return [c.owner(mutex) for c in self.cycles]

    def winners(self, mutex: str) -> list[str | None]:
        """The award's winner at ``mutex``, per cycle."""
        return [c.winner(mutex) for c in self.cycles]


# -- reading ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Frame:
    opcode: int
    start: int
    """Offset of the record's body (after its opcode and length)."""
    end: int


def _frames(data: bytes, path: Path) -> tuple[list[_Frame], int, bool]:
    """The whole top-level MCAP records of ``data``, the length of the prefix they
    make, and whether the footer (and closing magic) is in it.

    A record that runs past the end of the file is where a record cut short ends.
    A file that ends with the closing magic but whose records do not reach a
    footer has had its framing damaged: :class:`RecordError`.
    """
    frames: list[_Frame] = []
    pos = len(_MAGIC)
    n = len(data)
    finished = False
    while pos + 9 <= n:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        end = pos + 9 + length
        if end > n:
            break
        if opcode not in _OPCODES:
            raise RecordError(
                f"{path}: corrupt MCAP data (unknown record type {opcode:#x} at byte {pos})"
            )
        frames.append(_Frame(opcode, pos + 9, end))
        pos = end
        if opcode == _FOOTER:
            finished = data[pos : pos + len(_MAGIC)] == _MAGIC
            if finished:
                pos += len(_MAGIC)
            break
    if not finished and n >= 2 * len(_MAGIC) and data.endswith(_MAGIC):
        raise RecordError(f"{path}: corrupt MCAP data (record framing broken at byte {pos})")
    return frames, pos, finished


def _records(data: bytes, frames: list[_Frame], path: Path) -> Iterator[Any]:
    """Channels and messages of the data section, chunks broken up (CRCs checked)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import breakup_chunk

    for f in frames:
        if f.opcode == _DATA_END:
            return  # the summary section only repeats what came before
        if f.opcode not in (_CHANNEL, _MESSAGE, _CHUNK):
            continue
        body = data[f.start : f.end]
        stream = ReadDataStream(io.BytesIO(body))
        try:
            if f.opcode == _CHANNEL:
                yield Channel.read(stream)
            elif f.opcode == _MESSAGE:
                yield Message.read(stream, len(body))
            else:
                yield from breakup_chunk(Chunk.read(stream), validate_crc=True)
        except Exception as e:  # mcap's, struct's and the decompressors' errors alike
            why = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
            raise RecordError(f"{path}: corrupt MCAP data at byte {f.start - 9} ({why})") from None


def parse_message(topic: str, payload: bytes) -> BaseModel:
    """One record message (``topic``'s JSON bytes) as its model; ``ValueError`` (or
    pydantic's ``ValidationError``, one) if it is not one."""
    return TOPICS[topic].model_validate(json.loads(payload))


def _parse(path: Path, topic: str, payload: bytes) -> BaseModel:
    model = TOPICS[topic]
    try:
        return model.model_validate(json.loads(payload))
    except (ValueError, ValidationError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise RecordError(f"{path}: bad {topic} message: {first}") from None


@dataclass
class _Pending:
    auctions: dict[str, AuctionResult] = field(default_factory=dict)
    events: list[GoalEvent] = field(default_factory=list)
    pose: PoseRecord | None = None
    applied: dict[str, CommandRecord] = field(default_factory=dict)
    rejected: list[RejectedRecord] = field(default_factory=list)
    faults: list[BehaviorFault] = field(default_factory=list)
    missed: dict[str, tuple[str, ...]] = field(default_factory=dict)
    joined: tuple[str, ...] = ()
    gone: tuple[str, ...] = ()
    refused: list[RefusedRecord] = field(default_factory=list)


def _auction(rec: AuctionRecord) -> AuctionResult:
    return auction_from_msg(
        AuctionMsg(
            cycle=rec.cycle,
            mutex=rec.mutex,
            maxima=rec.maxima,
            bids=rec.requests,
            winner=rec.winner,
            reason=rec.reason,
        )
    )


class RecordBuilder:
    """Files a record's messages, in the order written, into cycles.

    :func:`read_record` feeds it a file's messages; the live page
    (:mod:`distarch.view.page`) feeds it the cycles a viewer receives. A cycle is
    complete at its ``/cycle`` marker: :meth:`add` then returns it (and keeps it in
    :attr:`cycles` unless ``keep`` is false). A bad ``/auction`` message raises
    ``ValueError`` naming its cycle.
    """

    def __init__(self, *, keep: bool = True) -> None:
        self.meta: MetaRecord | None = None
        self.end: EndRecord | None = None
        self.cycles: list[CycleRecord] = []
        self._keep = keep
        self._pending: dict[int, _Pending] = {}

    def add(self, msg: BaseModel) -> CycleRecord | None:
        """File one parsed message; the cycle it completes, if it is a ``/cycle``."""
        if isinstance(msg, MetaRecord):
            self.meta = msg
            return None
        if isinstance(msg, EndRecord):
            self.end = msg
            return None
        n: int = getattr(msg, "cycle")  # noqa: B009 (every other model has one)
        t: float = getattr(msg, "t")  # noqa: B009
        box = self._pending.setdefault(n, _Pending())
        if isinstance(msg, AuctionRecord):
            try:
                box.auctions[msg.mutex] = _auction(msg)
            except (ValueError, ValidationError) as e:
                raise ValueError(f"bad /auction message in cycle {n}: {e}") from None
        elif isinstance(msg, GoalRecord):
            box.events.append(GoalEvent(n, t, msg.goal, msg.event))
        elif isinstance(msg, PoseRecord):
            box.pose = msg
        elif isinstance(msg, CommandRecord):
            box.applied[msg.mutex] = msg
        elif isinstance(msg, RejectedRecord):
            box.rejected.append(msg)
        elif isinstance(msg, FaultRecord):
            box.faults.append(BehaviorFault(n, msg.behavior, msg.hook, msg.error))
        elif isinstance(msg, RefusedRecord):
            box.refused.append(msg)
        elif isinstance(msg, MissedRecord):
            box.missed[msg.phase] = tuple(msg.hosts)
        elif isinstance(msg, MembershipRecord):
            box.joined = tuple(msg.joined)
            box.gone = tuple(msg.gone)
        elif isinstance(msg, CycleMarker):
            got = self._pending.pop(n)
            if self._pending:
                # An earlier cycle whose marker never came (lost, or unreadable) will
                # not complete now: its messages are dropped, not kept for ever.
                for k in [k for k in self._pending if k < n]:
                    del self._pending[k]
            done = CycleRecord(
                cycle=n,
                t=t,
                auctions=got.auctions,
                events=tuple(got.events),
                pose=got.pose,
                applied=got.applied,
                rejected=tuple(got.rejected),
                faults=tuple(got.faults),
                missed=got.missed,
                joined=got.joined,
                gone=got.gone,
                refused=tuple(got.refused),
                marker=msg,
            )
            if self._keep:
                self.cycles.append(done)
            return done
        return None


def read_record(path: str | Path) -> Record:
    """Read the record at ``path``; see the module's docstring for what is tolerated."""
    from mcap.records import Channel, Message

    p = Path(path)
    if not p.exists():
        raise RecordError(f"{p}: no such file")
    if p.is_dir():
        raise RecordError(f"{p}: is a directory, not a record")
    if not p.is_file():  # /dev/zero, a FIFO, a socket: no end to read to, or none yet
        raise RecordError(f"{p}: not a regular file, not a record")
    try:
        if p.stat().st_size > MAX_RECORD_BYTES:
            raise RecordError(f"{p}: larger than {MAX_RECORD_BYTES} bytes, the limit for a record")
        data = p.read_bytes()
    except OSError as e:
        raise RecordError(f"{p}: cannot read ({e.strerror})") from None
    if not data:
        raise RecordError(f"{p}: empty file (not a record)")
    if len(data) < len(_MAGIC) and _MAGIC.startswith(data):
        raise RecordError(f"{p}: not a distarch run record (cut short inside its header)")
    if not data.startswith(_MAGIC):
        raise RecordError(f"{p}: not an MCAP file")
    frames, size, finished = _frames(data, p)
    topics: dict[int, str] = {}
    build = RecordBuilder()
    for r in _records(data, frames, p):
        if isinstance(r, Channel):
            topics[r.id] = r.topic
            continue
        if not isinstance(r, Message):
            continue
        topic = topics.get(r.channel_id)
        if topic is None:
            raise RecordError(f"{p}: message on an undeclared channel {r.channel_id}")
        if topic not in TOPICS:
            continue  # a channel of a later format: skipped
        msg = _parse(p, topic, r.data)
        try:
            build.add(msg)
        except ValueError as e:
            raise RecordError(f"{p}: {e}") from None
    meta, end, cycles = build.meta, build.end, build.cycles
    if meta is None:
        raise RecordError(f"{p}: not a distarch run record (no /meta message)")
    if meta.format > FORMAT_VERSION:
        raise RecordError(
            f"{p}: record format {meta.format} is newer than this distarch reads ({FORMAT_VERSION})"
        )
    index = {c.cycle: i for i, c in enumerate(cycles)}
    return Record(
        path=p,
        meta=meta,
        cycles=tuple(cycles),
        end=end,
        finished=finished,
        dropped_bytes=len(data) - size,
        _index=index,
    )
