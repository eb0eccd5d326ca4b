"""What the runtime's messages are made of: the protocol version, the error a bad
message raises, the field types, and the items and small models a message carries.

:mod:`distarch.runtime.messages` declares one model per message kind (``tick``,
``requests``, ...) out of these parts; :mod:`distarch.runtime.message_wire` builds
them from the core's values. Both import this module and re-export its names
(``M.RequestItem``, ``M.PROTOCOL_VERSION``), so a reader opens ``messages.py``
first and comes here for what a field of a message holds.
"""

from __future__ import annotations

from typing import Annotated, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, with_config
from typing_extensions import TypedDict  # pydantic needs this one before Python 3.12

from distarch.auction import Rank, Reason
from distarch.errors import DistarchError
from distarch.goals import GoalEventKind

__all__ = [
    "C_BEHAVIOR",
    "C_MUTEX",
    "C_PAYLOAD",
    "C_VIA",
    "PROTOCOL_VERSION",
    "R_BEHAVIOR",
    "R_COUNTERS",
    "R_CUSTOM",
    "R_DENIAL",
    "R_DISTANCES",
    "R_MUTEX",
    "R_RANK",
    "AuctionItem",
    "AuctionMsg",
    "BidItem",
    "BidMsg",
    "CommandItem",
    "CounterMsg",
    "CounterTriple",
    "Distance",
    "EventMsg",
    "FaultMsg",
    "GoalChange",
    "GoalState",
    "Level",
    "MessageError",
    "Name",
    "RefusalItem",
    "RequestItem",
    "RestoreMsg",
    "Score",
    "ScoreRequest",
    "SpecMsg",
    "SpecPair",
    "WireRank",
]

#: Bumped whenever a message changes shape; hosts refuse other versions.
PROTOCOL_VERSION = 8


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


# Strict where a cycle's numbers and names are read: a string is never taken for a
# number (pydantic's lax mode would read "1.0" as 1.0 and "true" as True), nor bytes
# for a name. An int is still a float (msgpack packs 1.0 as a float, but a user's
# reading may be an int).
Name = Annotated[
    str, Field(strict=True, min_length=1, max_length=200, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
]
Distance = Annotated[float, Field(strict=True, ge=-1.0)]
#: An activation level (eq. (6)), in the wire's bids and the record's alike.
Level = Annotated[float, Field(strict=True, ge=0.0, le=1.0)]


class CounterMsg(_Model):
    count: Annotated[int, Field(ge=0)]
    scalar: Annotated[float, Field(gt=0)]
    res: Annotated[float, Field(gt=0)]


class SpecMsg(_Model):
    scalar: Annotated[float, Field(gt=0)]
    res: Annotated[float, Field(gt=0)]


# The small maps of a message (an auction, a refusal) are TypedDicts, not models:
# pydantic validates them just as strictly but builds no model object per item.
_ITEM = ConfigDict(extra="forbid", allow_inf_nan=False)


# The items a cycle carries by the hundred (a request and an offer per behavior, at
# each mutex host) travel as arrays, not maps: no field name is packed, unpacked and
# matched per item. Measured for a requests message of 14 requests and 14 offers:
# 2565 -> 1515 bytes, unpacking 71 -> 29 us, validation 53 -> 27 us (protocol 8).
_Positive = Annotated[float, Field(strict=True, gt=0)]
_Bool = Annotated[bool, Field(strict=True)]
_Int = Annotated[int, Field(strict=True)]
_Float = Annotated[float, Field(strict=True)]
#: A behavior's rank on the wire, ``(user goal's position, depth, name)`` (the core's
#: ``Rank``, its elements strict).
WireRank = tuple[_Int, _Int, Annotated[str, Field(strict=True, max_length=200)]]
#: A request's counter: ``(count, scalar, res)``.
CounterTriple = tuple[Annotated[int, Field(strict=True, ge=0)], _Positive, _Positive]
#: A request's denial spec: ``(scalar, res)``.
SpecPair = tuple[_Positive, _Positive]
#: One request in a :class:`~.messages.Requests` message:
#: ``(behavior, mutex, distances, rank, counters, denial, custom)``, every element
#: present (empty counters ``{}``, no denial ``None``, custom ``False``). Read it
#: with the ``R_*`` indexes below, or as the core's ``Request`` (``request_from_msg``).
RequestItem = tuple[
    Name, Name, dict[str, Distance], WireRank, dict[str, CounterTriple], SpecPair | None, _Bool
]
R_BEHAVIOR: Final = 0
R_MUTEX: Final = 1
R_DISTANCES: Final = 2
R_RANK: Final = 3
R_COUNTERS: Final = 4
R_DENIAL: Final = 5
R_CUSTOM: Final = 6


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


#: One bid in an :class:`~.messages.Auctions` message: the challenger's inputs and
#: its level, ``(behavior, distances, counters, activation, custom, run_start, rank)``
#: (counters as in a request). The terms of eq. (6) (ratios, counter terms) are left
#: out: they follow from these and the auction's maxima, and are derived where they
#: are read (the record).
BidItem = tuple[Name, dict[str, Distance], dict[str, CounterTriple], Level, _Bool, _Int, WireRank]


@with_config(_ITEM)
class AuctionItem(TypedDict):
    """One auction in an :class:`~.messages.Auctions` message."""

    cycle: _Int
    mutex: Name
    maxima: dict[str, _Float]
    bids: list[BidItem]
    winner: Name | None
    reason: Reason


#: One command (or offer) in a :class:`~.messages.Requests` or
#: :class:`~.messages.Commands` message: ``(mutex, behavior, via, payload)`` (the
#: payload in its wire form, :func:`~.codec.encode_value`).
CommandItem = tuple[Name, Name, Name | None, Any]
C_MUTEX: Final = 0
C_BEHAVIOR: Final = 1
C_VIA: Final = 2
C_PAYLOAD: Final = 3


@with_config(_ITEM)
class RefusalItem(TypedDict):
    """Messages a host refused since its last message to the clock (for the record)."""

    reason: Annotated[str, Field(max_length=40)]
    sender: Annotated[str, Field(max_length=200)]
    count: Annotated[int, Field(strict=True, ge=1)]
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
    cycle: Annotated[int, Field(strict=True, ge=0)] | None = None
    position: _Int | None = None


class RestoreMsg(_Model):
    """What the clock tells a behavior host that joins again (restarted, or back after
    being declared gone): its user goals already met (latched ones stay met, goals
    found before are not found again), and the goal changes it has taken so far."""

    met: list[Name] = Field(default_factory=list)
    changes: list[GoalChange] = Field(default_factory=list)


class GoalState(_Model):
    goal: Name
    host: Name | None
    state: str
    cycle: _Int


class ScoreRequest(_Model):
    mutex: Name
    behavior: Name
    counters: dict[str, CounterMsg]
    maxima: dict[str, _Float]


class Score(_Model):
    mutex: Name
    behavior: Name
    activation: Annotated[float, Field(strict=True, ge=0.0, le=1.0)] | None
    """``None``: the behavior raised or returned a bad value and is withdrawn."""
