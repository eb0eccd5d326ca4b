"""The runtime's messages: pydantic models, msgpack on the wire, one protocol version.

Every message names its kind, the protocol version, the sending host, the epoch
of the run and (but ``hello``) the cycle it belongs to. :func:`decode` turns bytes
into a model or raises :class:`MessageError`, which a host counts and logs; a bad
message never crashes a host and is never applied.

Conversions to and from the core's values (:class:`~distarch.auction.Request`,
:class:`~distarch.auction.AuctionResult`, :class:`~distarch.commands.Command`)
live here too, so the core stays free of wire concerns.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Annotated, Any, Literal, NotRequired

import msgpack
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, with_config
from typing_extensions import TypedDict  # pydantic needs this one before Python 3.12

from distarch.activation import Counter, CounterSpec
from distarch.auction import AuctionResult, Bid, Rank, Reason, Request
from distarch.commands import Command
from distarch.errors import DistarchError
from distarch.goals import BehaviorFault, GoalEvent, GoalEventKind

from .codec import WireDecodeError, decode_value, encode_value

__all__ = [
    "MAX_MESSAGE_BYTES",
    "PROTOCOL_VERSION",
    "Auctions",
    "Awards",
    "Commands",
    "Control",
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

#: Bumped whenever a message changes shape; hosts refuse other versions.
PROTOCOL_VERSION = 7
#: Larger payloads are refused before decoding (a deployment's messages are KiBs).
MAX_MESSAGE_BYTES = 4 * 1024 * 1024


class MessageError(DistarchError):
    """Bytes that are not a valid message of this protocol version."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        """A short class of error (``msgpack``, ``schema``, ``version``, ``size``, ...)."""


class _Model(BaseModel):
    # Empty containers default through default_factory: a literal {} or [] default is
    # deep-copied for every message that leaves the field out (copy.deepcopy in the
    # clock's profile, ~16 calls a cycle).
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


Name = Annotated[str, Field(min_length=1, max_length=200, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")]
Distance = Annotated[float, Field(ge=-1.0)]
#: An activation level (eq. (6)), in the wire's bids and the record's alike.
Level = Annotated[float, Field(ge=0.0, le=1.0)]


class CounterMsg(_Model):
    count: Annotated[int, Field(ge=0)]
    scalar: Annotated[float, Field(gt=0)]
    res: Annotated[float, Field(gt=0)]


class SpecMsg(_Model):
    scalar: Annotated[float, Field(gt=0)]
    res: Annotated[float, Field(gt=0)]


# The items a cycle's messages carry by the dozen (requests, offered commands) are
# TypedDicts, not models: pydantic validates them just as strictly but builds no model
# object per item (a requests message of 14 requests and 14 offers: 36 -> 23 us).
_ITEM = ConfigDict(extra="forbid", allow_inf_nan=False)


@with_config(_ITEM)
class SpecItem(TypedDict):
    scalar: Annotated[float, Field(gt=0)]
    res: Annotated[float, Field(gt=0)]


@with_config(_ITEM)
class CounterItem(TypedDict):
    count: Annotated[int, Field(ge=0)]
    scalar: Annotated[float, Field(gt=0)]
    res: Annotated[float, Field(gt=0)]


@with_config(_ITEM)
class RequestItem(TypedDict):
    """One request in a :class:`Requests` message (fields at their defaults left out)."""

    behavior: Name
    mutex: Name
    distances: dict[str, Distance]
    rank: Rank
    counters: NotRequired[dict[str, CounterItem]]
    denial: NotRequired[SpecItem | None]
    custom: NotRequired[bool]


class BidMsg(_Model):
    """A bid with its terms (a record's); on the wire, :class:`BidItem` without them."""

    behavior: Name
    distances: dict[str, Distance]
    counters: dict[str, CounterMsg]
    ratios: dict[str, float]
    counter_terms: dict[str, float]
    activation: Level
    custom: bool
    run_start: int
    rank: Rank


class AuctionMsg(_Model):
    """An auction with every term of every bid: what a run record keeps."""

    cycle: int
    mutex: Name
    maxima: dict[str, float]
    bids: list[BidMsg]
    winner: Name | None
    reason: Reason


@with_config(_ITEM)
class BidItem(TypedDict):
    """One bid in an :class:`Auctions` message: the challenger's inputs and its level.
    The terms of eq. (6) (ratios, counter terms) are left out: they follow from these
    and the auction's maxima, and are derived where they are read (the record)."""

    behavior: Name
    distances: dict[str, Distance]
    counters: dict[str, CounterItem]
    activation: Level
    custom: bool
    run_start: int
    rank: Rank


@with_config(_ITEM)
class AuctionItem(TypedDict):
    """One auction in an :class:`Auctions` message."""

    cycle: int
    mutex: Name
    maxima: dict[str, float]
    bids: list[BidItem]
    winner: Name | None
    reason: Reason


@with_config(_ITEM)
class CommandItem(TypedDict):
    """One command (or offer) in a :class:`Requests` or :class:`Commands` message."""

    mutex: Name
    behavior: Name
    via: Name | None
    payload: Any


@with_config(_ITEM)
class RefusalItem(TypedDict):
    """Messages a host refused since its last message to the clock (for the record)."""

    reason: Annotated[str, Field(max_length=40)]
    sender: Annotated[str, Field(max_length=200)]
    count: Annotated[int, Field(ge=1)]
    detail: Annotated[str, Field(max_length=200)]


class EventMsg(_Model):
    goal: Name
    event: GoalEventKind


class FaultMsg(_Model):
    behavior: str
    hook: str
    error: str


class GoalChange(_Model):
    """A person's change to the user goals, applied at the start of ``cycle``.

    ``spec`` is a deployment file's goal entry (see ``deployment.GoalSpec``);
    ``position`` orders the goal for the tie rule (the clock assigns it).
    """

    op: Literal["add", "remove"]
    goal: Name
    host: Name | None = None
    spec: dict[str, Any] | None = None
    cycle: Annotated[int, Field(ge=0)] | None = None
    position: int | None = None


class RestoreMsg(_Model):
    """What the clock tells a behavior host that joins again (restarted, or back after
    being declared gone): its user goals already met (latched ones stay met, goals
    found before are not found again), and the goal changes it has taken so far."""

    met: list[Name] = Field(default_factory=list)
    changes: list[GoalChange] = Field(default_factory=list)


class _Base(_Model):
    kind: str
    v: int
    host: Name
    epoch: int = 0


class _CycleMsg(_Base):
    cycle: Annotated[int, Field(ge=0)]


class Hello(_Base):
    """Start-up: I have declared my subscribers; these are the hosts I have heard."""

    kind: Literal["hello"] = "hello"
    heard: list[Name]


class Tick(_CycleMsg):
    """The clock opens a cycle: the mode's time and the clock host's readings."""

    kind: Literal["tick"] = "tick"
    t: float
    readings: dict[str, Any]
    changes: list[GoalChange] = Field(default_factory=list)
    members: dict[Name, int] = Field(default_factory=dict)
    """The hosts taking part in this cycle, with the epoch of each (a host that
    restarts, or rejoins after being declared gone, has a new epoch)."""
    joined: list[Name] = Field(default_factory=list)
    gone: list[Name] = Field(default_factory=list)
    """Membership changes at this cycle's boundary (for the record)."""
    anew: dict[Name, int] = Field(default_factory=dict)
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


class GoalState(_Model):
    goal: Name
    host: Name | None
    state: str
    cycle: int


class Reply(_Base):
    """The clock's answer to a :class:`Control`."""

    kind: Literal["reply"] = "reply"
    request: Name
    ok: bool
    detail: str
    cycle: int | None = None
    """The cycle the change takes effect (add, remove) or the current cycle (list)."""
    goals: list[GoalState] = Field(default_factory=list)


class ScoreRequest(_Model):
    mutex: Name
    behavior: Name
    counters: dict[str, CounterMsg]
    maxima: dict[str, float]


class Scoring(_CycleMsg):
    """A mutex host asks a behavior host for custom activation levels."""

    kind: Literal["scoring"] = "scoring"
    to: Name
    wanted: list[ScoreRequest]


class Score(_Model):
    mutex: Name
    behavior: Name
    activation: Annotated[float, Field(ge=0.0, le=1.0)] | None
    """``None``: the behavior raised or returned a bad value and is withdrawn."""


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
    none: bool = False
    """The answer of a host that has no such message and will send none (it was not
    in that cycle: starting, rejoining, or the cycle is over here without it): the
    asker stops waiting for it."""


class Stop(_Base):
    """The run ends (goals met, cycle limit, or a failure)."""

    kind: Literal["stop"] = "stop"
    cycle: int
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


Wire = dict[str, Any]
"""A message as plain data, built straight from the core's values by the ``*_wire``
functions below: what :func:`encode` packs. Hosts build the per-cycle messages this
way because a pydantic model per message (and per request, counter and command in
it) costs more than the rest of a behavior host's cycle; every message is still
validated by its pydantic model where it is received (:func:`decode`)."""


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


# -- conversions to and from the core ---------------------------------------------------


def _counter_msg(c: Counter) -> CounterMsg:
    return CounterMsg(count=c.count, scalar=c.scalar, res=c.res)


def _counter(m: CounterMsg) -> Counter:
    return Counter(m.count, m.scalar, m.res)


def counters_to_msg(counters: Mapping[str, Counter]) -> dict[str, CounterMsg]:
    return {k: _counter_msg(c) for k, c in counters.items()}


def counters_from_msg(counters: Mapping[str, CounterMsg]) -> dict[str, Counter]:
    return {k: _counter(c) for k, c in counters.items()}


def request_to_msg(r: Request) -> RequestItem:
    """A request as its :class:`RequestItem` (what :func:`request_wire` builds)."""
    return request_wire(r)  # type: ignore[return-value]


@functools.lru_cache(maxsize=256)
def _spec(scalar: float, res: float) -> CounterSpec:
    # Every request of a behavior carries the same denial spec: build (and check) it once.
    return CounterSpec(scalar, res)


def request_from_msg(m: RequestItem) -> Request:
    """A validated request item as the core's :class:`Request`."""
    # The validated item's maps are fresh objects of this message: no copies needed.
    counters = m.get("counters")
    denial = m.get("denial")
    return Request(
        m["behavior"],
        m["mutex"],
        m["distances"],
        {k: Counter(c["count"], c["scalar"], c["res"]) for k, c in counters.items()}
        if counters
        else {},
        m["rank"],
        None if denial is None else _spec(denial["scalar"], denial["res"]),
        m.get("custom", False),
    )


def auction_to_msg(a: AuctionResult) -> AuctionMsg:
    return AuctionMsg(
        cycle=a.cycle,
        mutex=a.mutex,
        maxima=dict(a.maxima),
        bids=[
            BidMsg(
                behavior=b.behavior,
                distances=dict(b.distances),
                counters={k: _counter_msg(c) for k, c in b.counters.items()},
                ratios=dict(b.ratios),
                counter_terms=dict(b.counter_terms),
                activation=b.activation,
                custom=b.custom,
                run_start=b.run_start,
                rank=b.rank,
            )
            for b in a.bids
        ],
        winner=a.winner,
        reason=a.reason,
    )


def auction_from_msg(m: AuctionMsg) -> AuctionResult:
    return AuctionResult(
        cycle=m.cycle,
        mutex=m.mutex,
        maxima=dict(m.maxima),
        bids=tuple(
            Bid(
                behavior=b.behavior,
                distances=dict(b.distances),
                counters={k: _counter(c) for k, c in b.counters.items()},
                ratios=dict(b.ratios),
                counter_terms=dict(b.counter_terms),
                activation=b.activation,
                custom=b.custom,
                run_start=b.run_start,
                rank=(b.rank[0], b.rank[1], b.rank[2]),
            )
            for b in m.bids
        ),
        winner=m.winner,
        reason=Reason(m.reason),
    )


def auction_wire(a: AuctionResult) -> Wire:
    """An auction as its :class:`AuctionItem` (plain data; no terms, see :class:`BidItem`)."""
    return {
        "cycle": a.cycle,
        "mutex": a.mutex,
        "maxima": dict(a.maxima),
        "bids": [
            {
                "behavior": b.behavior,
                "distances": b.distances,  # packed as it is, like a request's
                "counters": {k: _counter_wire(c) for k, c in b.counters.items()},
                "activation": b.activation,
                "custom": b.custom,
                "run_start": b.run_start,
                "rank": b.rank,
            }
            for b in a.bids
        ],
        "winner": a.winner,
        "reason": a.reason.value,
    }


def auction_from_item(m: AuctionItem) -> AuctionResult:
    """An :class:`AuctionItem` as the core's result; its bids derive their terms from
    the auction's maxima when first read."""
    maxima = dict(m["maxima"])
    return AuctionResult(
        cycle=m["cycle"],
        mutex=m["mutex"],
        maxima=maxima,
        bids=tuple(
            Bid.deriving(
                b["behavior"],
                b["distances"],
                {k: Counter(c["count"], c["scalar"], c["res"]) for k, c in b["counters"].items()},
                b["activation"],
                b["custom"],
                b["run_start"],
                b["rank"],
                maxima,
            )
            for b in m["bids"]
        ),
        winner=m["winner"],
        reason=m["reason"],
    )


def command_to_msg(c: Command) -> CommandItem:
    """A command as its :class:`CommandItem` (what :func:`command_wire` builds)."""
    return command_wire(c)  # type: ignore[return-value]


def command_from_msg(cycle: int, m: CommandItem) -> Command:
    """Raises :class:`MessageError` when the payload is not a registered value."""
    try:
        payload = decode_value(m["payload"])
    except WireDecodeError as e:
        raise MessageError("payload", str(e)) from None
    return Command(cycle, m["mutex"], m["behavior"], m["via"], payload)


def readings_to_wire(readings: dict[str, object]) -> dict[str, Any]:
    return {k: encode_value(v) for k, v in readings.items()}


def readings_from_wire(
    data: Mapping[str, Any], on_error: Callable[[str, MessageError], None] | None = None
) -> dict[str, object]:
    """Decode a message's readings.

    Without ``on_error``, the first reading that does not decode raises
    :class:`MessageError`. With it, each such reading is handed to ``on_error`` and
    left out, and the others are kept: a host that does not know one device's type
    (a newer device host, a type registered on one side only) loses that device,
    not the cycle; a behavior that needs it then fails with a clear "no reading".
    """
    if on_error is None:
        try:
            return {k: decode_value(v) for k, v in data.items()}
        except WireDecodeError as e:
            raise MessageError("payload", str(e)) from None
    out: dict[str, object] = {}
    for k, v in data.items():
        try:
            out[k] = decode_value(v)
        except WireDecodeError as e:
            on_error(k, MessageError("payload", f"reading {k!r}: {e}"))
    return out


def event_to_msg(e: GoalEvent) -> EventMsg:
    return EventMsg(goal=e.goal, event=e.event)


def event_from_msg(cycle: int, t: float, m: EventMsg) -> GoalEvent:
    return GoalEvent(cycle, t, m.goal, GoalEventKind(m.event))


def fault_to_msg(f: BehaviorFault) -> FaultMsg:
    return FaultMsg(behavior=f.behavior, hook=f.hook, error=f.error)


def fault_from_msg(cycle: int, m: FaultMsg) -> BehaviorFault:
    return BehaviorFault(cycle, m.behavior, m.hook, m.error)


# -- wire forms (plain data, the same fields as the models) ----------------------------


def _counter_wire(c: Counter) -> Wire:
    return {"count": c.count, "scalar": c.scalar, "res": c.res}


def request_wire(r: Request) -> Wire:
    """:func:`request_to_msg` as plain data; fields at their defaults are left out
    (the message is on the critical path twice: built here, validated at the mutex)."""
    out: Wire = {
        "behavior": r.behavior,
        "mutex": r.mutex,
        "distances": r.distances,  # packed as it is: a request's maps are its own
        "rank": r.rank,
    }
    if r.counters:
        out["counters"] = {k: _counter_wire(c) for k, c in r.counters.items()}
    d = r.denial
    if d is not None:
        out["denial"] = {"scalar": d.scalar, "res": d.res}
    if r.custom_activation:
        out["custom"] = True
    return out


def command_wire(c: Command) -> Wire:
    """:func:`command_to_msg` as plain data."""
    return {
        "mutex": c.mutex,
        "behavior": c.behavior,
        "via": c.via,
        "payload": encode_value(c.payload),
    }


def _faults_wire(faults: Iterable[BehaviorFault]) -> list[Wire]:
    return [{"behavior": f.behavior, "hook": f.hook, "error": f.error} for f in faults]


def requests_wire(
    *,
    host: str,
    epoch: int,
    cycle: int,
    requests: Iterable[Request],
    events: Sequence[GoalEvent] = (),
    faults: Sequence[BehaviorFault] = (),
    unmet: Sequence[str] = (),
    goals: Mapping[str, str] | None = None,
    commands: Sequence[Command] = (),
    refused: Sequence[RefusalItem] = (),
) -> Wire:
    """A :class:`Requests` message as plain data (empty lists left out)."""
    out: Wire = {
        "kind": "requests",
        "v": PROTOCOL_VERSION,
        "host": host,
        "epoch": epoch,
        "cycle": cycle,
        "requests": [request_wire(r) for r in requests],
        "unmet": list(unmet),
        "goals": dict(goals or {}),
    }
    if events:
        out["events"] = [{"goal": e.goal, "event": e.event.value} for e in events]
    if faults:
        out["faults"] = _faults_wire(faults)
    if commands:
        out["commands"] = [command_wire(c) for c in commands]
    if refused:
        out["refused"] = list(refused)
    return out


def commands_wire(
    *,
    host: str,
    epoch: int,
    cycle: int,
    commands: Iterable[Command],
    faults: Iterable[BehaviorFault] = (),
) -> Wire:
    """A :class:`Commands` message as plain data."""
    return {
        "kind": "commands",
        "v": PROTOCOL_VERSION,
        "host": host,
        "epoch": epoch,
        "cycle": cycle,
        "commands": [command_wire(c) for c in commands],
        "faults": _faults_wire(faults),
    }
