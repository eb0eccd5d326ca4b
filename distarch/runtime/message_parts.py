"""What the runtime's messages are made of: the protocol version, the error a bad
message raises, the field types, and the items and small models a message carries.

:mod:`distarch.runtime.messages` declares one model per message kind (``tick``,
``requests``, ...) out of these parts; :mod:`distarch.runtime.message_wire` builds
them from the core's values. Both import this module and re-export its names
(``M.RequestItem``, ``M.PROTOCOL_VERSION``), so a reader opens ``messages.py``
first and comes here for what a field of a message holds.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, NotRequired

from pydantic import BaseModel, ConfigDict, Field, with_config
from typing_extensions import TypedDict  # pydantic needs this one before Python 3.12

from distarch.auction import Rank, Reason
from distarch.errors import DistarchError
from distarch.goals import GoalEventKind

__all__ = [
    "PROTOCOL_VERSION",
    "AuctionItem",
    "AuctionMsg",
    "BidItem",
    "BidMsg",
    "CommandItem",
    "CounterItem",
    "CounterMsg",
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
    "SpecItem",
    "SpecMsg",
]

#: Bumped whenever a message changes shape; hosts refuse other versions.
PROTOCOL_VERSION = 7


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
    """One request in a :class:`~.messages.Requests` message (fields at their defaults left out)."""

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
    """One bid in an :class:`~.messages.Auctions` message: the challenger's inputs and its level.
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
    """One auction in an :class:`~.messages.Auctions` message."""

    cycle: int
    mutex: Name
    maxima: dict[str, float]
    bids: list[BidItem]
    winner: Name | None
    reason: Reason


@with_config(_ITEM)
class CommandItem(TypedDict):
    """One command (or offer) in a :class:`~.messages.Requests` or
    :class:`~.messages.Commands` message."""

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


class GoalState(_Model):
    goal: Name
    host: Name | None
    state: str
    cycle: int


class ScoreRequest(_Model):
    mutex: Name
    behavior: Name
    counters: dict[str, CounterMsg]
    maxima: dict[str, float]


class Score(_Model):
    mutex: Name
    behavior: Name
    activation: Annotated[float, Field(ge=0.0, le=1.0)] | None
    """``None``: the behavior raised or returned a bad value and is withdrawn."""
