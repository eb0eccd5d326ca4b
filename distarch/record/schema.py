"""The messages of a run record, one pydantic model per MCAP channel.

A record is an MCAP file whose messages are JSON (``message_encoding: json``), one
JSON Schema (``jsonschema``) per channel, generated from these models. The models
validate what the reader reads back, so a damaged message is reported, not guessed at.

Channels (one message per cycle unless said otherwise):

============  =====================================================================
``/meta``     once, first: deployment name, world file, settings, mutexes, hosts
``/auction``  one per mutex: maxima, every request (bid) with its terms, winner, reason
``/goals``    one per goal event: ``added``, ``active``, ``met``, ``removed``
``/pose``     the robot's odometry pose (``position2d``, or a 1-D ``position``)
``/commands`` one per applied command: mutex, behavior, ``via``, wire-form payload
``/rejected`` one per rejected command: mutex, behavior, reason
``/faults``   one per behavior fault: behavior, hook, error
``/refused``  messages a host refused (a forgery, junk, a stale or future message):
              the host, why, from whom (the key's host), how many, the first's detail
``/missed``   one per phase with parties left out (realtime mode): phase, hosts
``/cycle``    the cycle's last message: winners and owners per mutex (the marker that
              the cycle is complete)
``/end``      once, last, when the recorder was closed: cycles, last time, reason
============  =====================================================================

Every message of a cycle carries ``cycle`` and ``t`` (the cycle's simulated or
scheduled time, s); its MCAP log time is ``t`` in nanoseconds.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

from distarch.auction import Reason
from distarch.goals import GoalEventKind
from distarch.runtime.messages import BidMsg

__all__ = [
    "FORMAT_VERSION",
    "TOPICS",
    "AuctionRecord",
    "CommandRecord",
    "CycleMarker",
    "EndRecord",
    "FaultRecord",
    "GoalRecord",
    "MembershipRecord",
    "MetaRecord",
    "MissedRecord",
    "PoseRecord",
    "RefusedRecord",
    "RejectedRecord",
]

#: Bumped when a channel's messages change shape.
FORMAT_VERSION = 1
#: The MCAP profile string of distarch records.
PROFILE = "distarch"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class _CycleModel(_Model):
    cycle: Annotated[int, Field(ge=0)]
    t: float


class MetaRecord(BaseModel):
    """What was run: written once, before the first cycle."""

    model_config = ConfigDict(extra="allow", frozen=True)

    format: int = FORMAT_VERSION
    deployment: str
    created: str = ""
    """Wall-clock start of the recording, ISO 8601."""
    source: str | None = None
    """The deployment file, when there was one."""
    world: str | None = None
    """The simulator's world file (absolute path), when the run had one."""
    maxima: str = "global"
    """The maxima mode (``global`` or ``per_mutex``), which ``replay`` checks."""
    settings: dict[str, Any] = {}
    """Cycle settings (mode, step, period, limits)."""
    mutexes: list[str] = []
    hosts: list[str] = []


class AuctionRecord(_CycleModel):
    """One mutex's auction: every request with its terms, the maxima, the award."""

    mutex: str
    maxima: dict[str, float]
    requests: list[BidMsg]
    """Each challenger: ``behavior``, ``distances`` (``-1`` kept: cannot estimate),
    ``counters`` (name -> count, scalar, res), ``ratios``, ``counter_terms``,
    ``activation``, ``custom``, ``run_start``, ``rank``."""
    winner: str | None
    reason: Reason


class GoalRecord(_CycleModel):
    """A goal's change of state."""

    goal: str
    event: GoalEventKind


class PoseRecord(_CycleModel):
    """The robot's pose at the start of the cycle (odometry frame)."""

    x: float
    y: float
    yaw: float


class CommandRecord(_CycleModel):
    """A command an actuator applied."""

    mutex: str
    behavior: str
    via: str | None
    """The award winner whose ownership it used (``behavior`` itself, or its parent
    when the behavior acted by delegation)."""
    payload: Any
    """The command in wire form (``distarch.runtime.codec.encode_value``); ``None``
    for a command applied by another device host (only its behavior is known)."""
    local: bool = True
    """Applied by the clock host's own actuators (else by another device host)."""


class RejectedRecord(_CycleModel):
    """A command an actuator refused."""

    mutex: str
    behavior: str
    reason: str


class FaultRecord(_CycleModel):
    """A behavior withdrawn for the cycle because a hook raised or returned a bad value."""

    behavior: str
    hook: str
    error: str


class RefusedRecord(_CycleModel):
    """Messages that one host refused, as it reported them this cycle."""

    host: str
    """The host that refused them."""
    reason: str
    """``sender``, ``role``, ``signature``, ``epoch``, ``future``, ``budget``,
    ``conflict``, ``tick``, ``msgpack``, ``schema``, ``version``, ``size``, ..."""
    sender: str
    """The host (or operator) named by the key they came on; ``?``: none."""
    count: Annotated[int, Field(ge=1)]
    detail: str


class MissedRecord(_CycleModel):
    """Realtime mode: hosts left out of one phase of the cycle."""

    phase: str
    hosts: list[str]


class MembershipRecord(_CycleModel):
    """The hosts taking part, at cycle 0 and whenever a host is declared gone or joins."""

    members: list[str]
    joined: list[str] = []
    gone: list[str] = []


class CycleMarker(_CycleModel):
    """The cycle's last message: its awards and owners at a glance."""

    winners: dict[str, str | None]
    owners: dict[str, str | None]
    """Mutex -> the behavior whose command was applied (``None``: none)."""
    wall: float | None = None
    """Wall-clock seconds from the first recorded cycle's tick to this one's (the
    clock host's monotonic clock; ``None`` for in-process runs)."""


class EndRecord(_Model):
    """Written by ``close()``: a record without it was cut short."""

    cycles: int
    last_cycle: int | None
    t: float | None
    reason: str | None = None


#: Topic -> the model of its messages.
TOPICS: dict[str, type[BaseModel]] = {
    "/meta": MetaRecord,
    "/auction": AuctionRecord,
    "/goals": GoalRecord,
    "/pose": PoseRecord,
    "/commands": CommandRecord,
    "/rejected": RejectedRecord,
    "/faults": FaultRecord,
    "/refused": RefusedRecord,
    "/missed": MissedRecord,
    "/membership": MembershipRecord,
    "/cycle": CycleMarker,
    "/end": EndRecord,
}
