"""Conversions between the core's values and the runtime's messages.

The core (:class:`~distarch.auction.Request`, :class:`~distarch.auction.AuctionResult`,
:class:`~distarch.commands.Command`, goal events and faults) knows nothing of the
wire; these functions turn its values into the items of
:mod:`distarch.runtime.messages` and back. The ``*_wire`` functions build the
per-cycle messages as plain data (:data:`Wire`) straight from the core's values, for
speed; every message is still validated by its model where it is received.

Separate from ``messages.py``, which declares what a message is; both are read
through it (``M.request_wire``, ``M.request_from_msg``: re-exported there).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from distarch.activation import Counter, CounterSpec
from distarch.auction import AuctionResult, Bid, Reason, Request
from distarch.commands import Command
from distarch.goals import BehaviorFault, GoalEvent, GoalEventKind

from .codec import WireDecodeError, decode_value, encode_value
from .message_parts import (
    PROTOCOL_VERSION,
    AuctionItem,
    AuctionMsg,
    BidMsg,
    CommandItem,
    CounterMsg,
    EventMsg,
    FaultMsg,
    MessageError,
    RefusalItem,
    RequestItem,
)

__all__ = [
    "Wire",
    "auction_from_item",
    "auction_from_msg",
    "auction_to_msg",
    "auction_wire",
    "command_from_msg",
    "command_to_msg",
    "command_wire",
    "commands_wire",
    "counters_from_msg",
    "counters_to_msg",
    "event_from_msg",
    "event_to_msg",
    "fault_from_msg",
    "fault_to_msg",
    "readings_from_wire",
    "readings_to_wire",
    "request_from_msg",
    "request_to_msg",
    "request_wire",
    "requests_wire",
]

Wire = dict[str, Any]
"""A message as plain data, built straight from the core's values by the ``*_wire``
functions below: what :func:`~.messages.encode` packs. Hosts build the per-cycle messages this
way because a pydantic model per message (and per request, counter and command in
it) costs more than the rest of a behavior host's cycle; every message is still
validated by its pydantic model where it is received (:func:`~.messages.decode`)."""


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
    return request_wire(r)


@functools.lru_cache(maxsize=256)
def _spec(scalar: float, res: float) -> CounterSpec:
    # Every request of a behavior carries the same denial spec: build (and check) it once.
    return CounterSpec(scalar, res)


def request_from_msg(m: RequestItem) -> Request:
    """A validated request item as the core's :class:`Request`."""
    # The validated item's maps are fresh objects of this message: no copies needed.
    behavior, mutex, distances, rank, counters, denial, custom = m
    return Request(
        behavior,
        mutex,
        distances,
        {k: Counter(*c) for k, c in counters.items()} if counters else {},
        rank,
        None if denial is None else _spec(*denial),
        custom,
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
            (
                b.behavior,
                b.distances,  # packed as it is, like a request's
                {k: (c.count, c.scalar, c.res) for k, c in b.counters.items()},
                b.activation,
                b.custom,
                b.run_start,
                b.rank,
            )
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
                behavior,
                distances,
                {k: Counter(*c) for k, c in counters.items()},
                activation,
                custom,
                run_start,
                rank,
                maxima,
            )
            for behavior, distances, counters, activation, custom, run_start, rank in m["bids"]
        ),
        winner=m["winner"],
        reason=m["reason"],
    )


def command_to_msg(c: Command) -> CommandItem:
    """A command as its :class:`CommandItem` (what :func:`command_wire` builds)."""
    return command_wire(c)


def command_from_msg(cycle: int, m: CommandItem) -> Command:
    """Raises :class:`MessageError` when the payload is not a registered value."""
    mutex, behavior, via, wire = m
    try:
        payload = decode_value(wire)
    except WireDecodeError as e:
        raise MessageError("payload", str(e)) from None
    return Command(cycle, mutex, behavior, via, payload)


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


def request_wire(r: Request) -> tuple[Any, ...]:
    """:func:`request_to_msg` as plain data: the positional :data:`RequestItem`
    (the message is on the critical path twice: built here, validated at the mutex)."""
    d = r.denial
    return (
        r.behavior,
        r.mutex,
        r.distances,  # packed as it is: a request's maps are its own
        r.rank,
        {k: (c.count, c.scalar, c.res) for k, c in r.counters.items()} if r.counters else {},
        None if d is None else (d.scalar, d.res),
        r.custom_activation,
    )


def command_wire(c: Command) -> tuple[Any, ...]:
    """:func:`command_to_msg` as plain data: the positional :data:`CommandItem`."""
    return (c.mutex, c.behavior, c.via, encode_value(c.payload))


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
    """A :class:`~.messages.Requests` message as plain data (empty lists left out)."""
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
    """A :class:`~.messages.Commands` message as plain data."""
    return {
        "kind": "commands",
        "v": PROTOCOL_VERSION,
        "host": host,
        "epoch": epoch,
        "cycle": cycle,
        "commands": [command_wire(c) for c in commands],
        "faults": _faults_wire(faults),
    }
