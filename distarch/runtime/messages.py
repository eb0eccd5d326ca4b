"""The runtime's messages: pydantic models, msgpack on the wire, one protocol version.

Every message names its kind, the protocol version, the sending host, the epoch
of the run and (but ``hello``) the cycle it belongs to. :func:`decode` turns bytes
into a model or raises :class:`MessageError`, which a host counts and logs; a bad
message never crashes a host and is never applied.

This module declares one model per kind and the codec (:func:`encode`,
:func:`decode`, :func:`validate`). Two modules beside it hold the rest, and their
names are re-exported here, so ``M.RequestItem`` and ``M.request_wire`` read as
before:

* :mod:`~distarch.runtime.message_parts`: the protocol version, :class:`MessageError`,
  the field types and the items a message carries (requests, bids, commands, ...);
* :mod:`~distarch.runtime.message_wire`: the conversions to and from the core's
  values (:class:`~distarch.auction.Request`, :class:`~distarch.auction.AuctionResult`,
  :class:`~distarch.commands.Command`), so the core stays free of wire concerns, and
  the plain-data (:data:`Wire`) builders of the per-cycle messages.
"""

from __future__ import annotations

import threading
from typing import Annotated, Any, Literal

import msgpack
from pydantic import Field, TypeAdapter, ValidationError

# Re-exported (``X as X``) besides the names of __all__: every name this module held
# before its parts and conversions moved out reads as before (``M.BidMsg``).
from .message_parts import C_BEHAVIOR as C_BEHAVIOR
from .message_parts import C_MUTEX as C_MUTEX
from .message_parts import C_PAYLOAD as C_PAYLOAD
from .message_parts import C_VIA as C_VIA
from .message_parts import PROTOCOL_VERSION, GoalChange, MessageError, _Int, _Model
from .message_parts import R_BEHAVIOR as R_BEHAVIOR
from .message_parts import R_COUNTERS as R_COUNTERS
from .message_parts import R_CUSTOM as R_CUSTOM
from .message_parts import R_DENIAL as R_DENIAL
from .message_parts import R_DISTANCES as R_DISTANCES
from .message_parts import R_MUTEX as R_MUTEX
from .message_parts import R_RANK as R_RANK
from .message_parts import AuctionItem as AuctionItem
from .message_parts import AuctionMsg as AuctionMsg
from .message_parts import BidItem as BidItem
from .message_parts import BidMsg as BidMsg
from .message_parts import CommandItem as CommandItem
from .message_parts import CounterMsg as CounterMsg
from .message_parts import CounterTriple as CounterTriple
from .message_parts import Distance as Distance
from .message_parts import EventMsg as EventMsg
from .message_parts import FaultMsg as FaultMsg
from .message_parts import GoalState as GoalState
from .message_parts import Level as Level
from .message_parts import Name as Name
from .message_parts import RefusalItem as RefusalItem
from .message_parts import RequestItem as RequestItem
from .message_parts import RestoreMsg as RestoreMsg
from .message_parts import Score as Score
from .message_parts import ScoreRequest as ScoreRequest
from .message_parts import SpecMsg as SpecMsg
from .message_parts import SpecPair as SpecPair
from .message_parts import WireRank as WireRank
from .message_wire import Wire, commands_wire, requests_wire
from .message_wire import auction_from_item as auction_from_item
from .message_wire import auction_from_msg as auction_from_msg
from .message_wire import auction_to_msg as auction_to_msg
from .message_wire import auction_wire as auction_wire
from .message_wire import command_from_msg as command_from_msg
from .message_wire import command_to_msg as command_to_msg
from .message_wire import command_wire as command_wire
from .message_wire import counters_from_msg as counters_from_msg
from .message_wire import counters_to_msg as counters_to_msg
from .message_wire import event_from_msg as event_from_msg
from .message_wire import event_to_msg as event_to_msg
from .message_wire import fault_from_msg as fault_from_msg
from .message_wire import fault_to_msg as fault_to_msg
from .message_wire import readings_from_wire as readings_from_wire
from .message_wire import readings_to_wire as readings_to_wire
from .message_wire import request_from_msg as request_from_msg
from .message_wire import request_to_msg as request_to_msg
from .message_wire import request_wire as request_wire

__all__ = [
    "MAX_MESSAGE_BYTES",
    "PROTOCOL_VERSION",
    "Auctions",
    "Awards",
    "Commands",
    "Control",
    "CycleMessage",
    "Done",
    "GoalChange",
    "Hello",
    "Message",
    "MessageError",
    "Reply",
    "Requests",
    "Resend",
    "Scores",
    "Scoring",
    "Sense",
    "Stop",
    "Tick",
    "Wire",
    "commands_wire",
    "decode",
    "encode",
    "requests_wire",
    "validate",
]

#: Larger payloads are refused before decoding (a deployment's messages are KiBs).
MAX_MESSAGE_BYTES = 4 * 1024 * 1024


class _Base(_Model):
    kind: str
    v: int
    host: Name
    epoch: _Int = 0


class _CycleMsg(_Base):
    cycle: Annotated[int, Field(strict=True, ge=0)]


class Hello(_Base):
    """Start-up: I have declared my subscribers; these are the hosts I have heard."""

    kind: Literal["hello"] = "hello"
    heard: list[Name]


class Tick(_CycleMsg):
    """The clock opens a cycle: the mode's time and the clock host's readings."""

    kind: Literal["tick"] = "tick"
    t: Annotated[float, Field(strict=True)]
    readings: dict[str, Any]
    changes: list[GoalChange] = Field(default_factory=list)
    members: dict[Name, _Int] = Field(default_factory=dict)
    """The hosts taking part in this cycle, with the epoch of each (a host that
    restarts, or rejoins after being declared gone, has a new epoch)."""
    joined: list[Name] = Field(default_factory=list)
    gone: list[Name] = Field(default_factory=list)
    """Membership changes at this cycle's boundary (for the record)."""
    anew: dict[Name, _Int] = Field(default_factory=dict)
    """Hosts that say hello under an epoch that was declared gone (host -> that epoch):
    they must rejoin under a new one (a host that never saw the tick that left it out
    learns it here)."""
    restore: dict[Name, RestoreMsg] = Field(default_factory=dict)
    """For each behavior host in ``joined``: the state of its goals it must take on."""


class Sense(_CycleMsg):
    """Another device host's readings for the cycle."""

    kind: Literal["sense"] = "sense"
    readings: dict[str, Any]


class Requests(_CycleMsg):
    """A behavior host's requests of the cycle (all of them, possibly none)."""

    kind: Literal["requests"] = "requests"
    requests: list[RequestItem]
    events: list[EventMsg] = Field(default_factory=list)
    faults: list[FaultMsg] = Field(default_factory=list)
    unmet: list[Name] = Field(default_factory=list)
    """User goals of the host not met yet (the clock stops when no host has any)."""
    goals: dict[str, str] = Field(default_factory=dict)
    """Every user goal of the host and its state (for ``distarch goal list``)."""
    commands: list[CommandItem] = Field(default_factory=list)
    """``act: with_requests``: the commands offered, each for one requester's award."""
    refused: list[RefusalItem] = Field(default_factory=list)


class Awards(_CycleMsg):
    """A mutex host's winners of the cycle: all that behavior and device hosts need."""

    kind: Literal["awards"] = "awards"
    winners: dict[Name, Name | None]


class Auctions(_CycleMsg):
    """A mutex host's whole auction results (every bid's inputs and level; the clock
    derives the terms), for the clock's record; not sent when the mutex host is the
    clock. Built as plain data by :func:`auction_wire`."""

    kind: Literal["auctions"] = "auctions"
    results: list[AuctionItem]
    refused: list[RefusalItem] = Field(default_factory=list)


class Commands(_CycleMsg):
    """A behavior host's commands of the cycle (possibly none)."""

    kind: Literal["commands"] = "commands"
    commands: list[CommandItem]
    faults: list[FaultMsg] = Field(default_factory=list)


class Done(_CycleMsg):
    """A device host applied the cycle's commands."""

    kind: Literal["done"] = "done"
    applied: dict[str, str] = Field(default_factory=dict)
    rejected: list[tuple[str, str, str]] = Field(default_factory=list)
    refused: list[RefusalItem] = Field(default_factory=list)


class Control(_Base):
    """A person's request to the clock: change the goals, or list them.

    ``host`` is the operator's own name; the clock answers with a :class:`Reply`
    carrying the same ``request``.
    """

    kind: Literal["control"] = "control"
    request: Name
    op: Literal["add", "remove", "list"]
    change: GoalChange | None = None


class Reply(_Base):
    """The clock's answer to a :class:`Control`."""

    kind: Literal["reply"] = "reply"
    request: Name
    ok: Annotated[bool, Field(strict=True)]
    detail: str
    cycle: _Int | None = None
    """The cycle the change takes effect (add, remove) or the current cycle (list)."""
    goals: list[GoalState] = Field(default_factory=list)


class Scoring(_CycleMsg):
    """A mutex host asks a behavior host for custom activation levels."""

    kind: Literal["scoring"] = "scoring"
    to: Name
    wanted: list[ScoreRequest]


class Scores(_CycleMsg):
    """A behavior host's custom activation levels for one mutex host."""

    kind: Literal["scores"] = "scores"
    to: Name
    scores: list[Score]


class Resend(_CycleMsg):
    """Ask the hosts ``of`` for their ``want`` message of ``cycle`` again: it has not
    come (a congested or cut link drops messages rather than block the sender)."""

    kind: Literal["resend"] = "resend"
    want: Literal["tick", "sense", "requests", "scoring", "scores", "awards", "auctions",
                  "commands", "done"]  # fmt: skip
    of: Annotated[list[Name], Field(max_length=256)]
    none: Annotated[bool, Field(strict=True)] = False
    """The answer of a host that has no such message and will send none (it was not
    in that cycle: starting, rejoining, or the cycle is over here without it): the
    asker stops waiting for it."""


class Stop(_Base):
    """The run ends (goals met, cycle limit, or a failure)."""

    kind: Literal["stop"] = "stop"
    cycle: _Int
    reason: str


Message = Annotated[
    Hello
    | Tick
    | Sense
    | Requests
    | Scoring
    | Scores
    | Awards
    | Auctions
    | Commands
    | Done
    | Control
    | Reply
    | Resend
    | Stop,
    Field(discriminator="kind"),
]
#: The messages of a cycle, filed in a host's inbox (the others are acted on at once).
CycleMessage = Tick | Sense | Requests | Scoring | Scores | Awards | Auctions | Commands | Done
_ADAPTER: TypeAdapter[Message] = TypeAdapter(Message)
#: Each kind's model: a message is validated by its own model straight away (its
#: ``kind`` field names it) rather than through the union (which costs about a
#: quarter more: measured 45 -> 35 us for a requests message of 14 requests). The
#: union still answers for a map whose kind is missing or unknown.
_BY_KIND: dict[str, type[_Base]] = {
    m.model_fields["kind"].default: m
    for m in (
        Hello,
        Tick,
        Sense,
        Requests,
        Scoring,
        Scores,
        Awards,
        Auctions,
        Commands,
        Done,
        Control,
        Reply,
        Resend,
        Stop,
    )
}


_PACKERS = threading.local()


def encode(msg: _Base | Wire) -> bytes:
    """The message (a model, or its :data:`Wire` form) as msgpack bytes."""
    data = msg if isinstance(msg, dict) else msg.model_dump(mode="python")
    # One Packer per thread, reused: msgpack.packb builds a Packer per call, and each
    # allocates (and frees) a 1 MiB buffer; reuse halves the cost of a cycle's message.
    packer = getattr(_PACKERS, "packer", None)
    if packer is None:
        packer = _PACKERS.packer = msgpack.Packer(use_bin_type=True)
    try:
        return packer.pack(data)  # type: ignore[no-any-return]
    except BaseException:
        packer.reset()  # a value it could not pack: nothing half-written stays behind
        raise


def validate(data: Wire) -> Message:
    """A :data:`Wire` message as its model (for a host's own messages), or
    :class:`MessageError`."""
    kind = data.get("kind")
    model = _BY_KIND.get(kind) if isinstance(kind, str) else None
    try:
        if model is None:
            return _ADAPTER.validate_python(data)
        return model.model_validate(data)  # type: ignore[return-value]
    except ValidationError as e:
        first = e.errors()[0]
        loc = ".".join(str(x) for x in first["loc"])
        if model is not None:  # the union's locations start with the kind: keep them so
            loc = f"{kind}.{loc}" if loc else str(kind)
        raise MessageError("schema", f"{loc}: {first['msg']}") from None


def decode(payload: bytes) -> Message:
    """Bytes to a validated message; :class:`MessageError` for anything else."""
    if len(payload) > MAX_MESSAGE_BYTES:
        raise MessageError("size", f"{len(payload)} bytes is over {MAX_MESSAGE_BYTES}")
    try:
        data = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as e:  # msgpack raises several unrelated types
        raise MessageError("msgpack", f"not msgpack: {type(e).__name__}") from None
    if not isinstance(data, dict):
        raise MessageError("schema", f"a message is a map, got {type(data).__name__}")
    v = data.get("v")
    if v != PROTOCOL_VERSION:
        raise MessageError(
            "version", f"protocol version {v!r}, this host speaks {PROTOCOL_VERSION}"
        )
    return validate(data)
