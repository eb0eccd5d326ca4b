"""What a mutex's auction takes in and gives out: requests, bids, results (III-C).

A :class:`Request` is one behavior's request for one mutex in one cycle; an
:class:`AuctionResult` is the auction's outcome, explaining itself: every
challenger's :class:`Bid` (its inputs, its activation level and the terms of eq. (6)),
the winner and the :class:`Reason` it won. These are values, built by the dozen
every cycle, so they are plain slotted classes whose derived fields are computed
when first read. How an auction scores and awards is :mod:`distarch.auction`, which
re-exports every name of this module.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar

from .activation import Counter, CounterSpec, compute_activation

__all__ = ["DENIAL", "AuctionResult", "Bid", "Rank", "Reason", "Request"]

#: The name of the denial counter in a request's counters.
DENIAL = "denial"

#: Deployment order of a behavior: (cycle its goal joined, position of the goal in
#: the deployment, behavior name). Goals of the deployment file join at cycle 0.
Rank = tuple[int, int, str]


class Reason(enum.StrEnum):
    """Why an auction's winner won."""

    HIGHEST = "highest"
    """Its activation level was strictly the highest (or it was alone)."""
    EARLIEST_RUN = "earliest_run"
    """Tie on activation; its unbroken run of requests started earliest."""
    DEPLOYMENT_ORDER = "deployment_order"
    """Tie on activation and on run start; its goal comes first in the deployment."""
    NO_REQUESTS = "no_requests"
    """Nobody asked for the mutex; there is no winner."""


@dataclass(slots=True)
class Request:
    """A behavior's request for one mutex in one cycle (a value: do not change one).

    Not a frozen dataclass on purpose: requests and bids are built by the dozen
    every cycle, and a frozen dataclass costs five times as much to build.

    ``distances`` and ``counters`` are the behavior's own; when ``denial`` is set,
    the mutex adds the denial counter (its own record of consecutive denials)
    under the name :data:`DENIAL` with that spec. ``custom_activation`` marks a
    behavior that computes its own activation from the maxima.
    """

    behavior: str
    mutex: str
    distances: Mapping[str, float]
    counters: Mapping[str, Counter] = field(default_factory=dict)
    rank: Rank = (0, 0, "")
    denial: CounterSpec | None = None
    custom_activation: bool = False


class _Value:
    """A value class with derived or lazily built fields (so not a dataclass): equality
    and repr over the public fields named in ``_FIELDS``; not hashable (maps inside)."""

    __slots__ = ()
    _FIELDS: ClassVar[tuple[str, ...]] = ()

    def _key(self) -> tuple[object, ...]:
        return tuple(getattr(self, f) for f in self._FIELDS)

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        assert isinstance(other, _Value)
        return self._key() == other._key()

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        fields = ", ".join(f"{f}={getattr(self, f)!r}" for f in self._FIELDS)
        return f"{type(self).__name__}({fields})"


class Bid(_Value):
    """One challenger's line in an auction result: its inputs and its score (a value,
    like :class:`Request`).

    ``ratios`` and ``counter_terms`` (the terms of eq. (6), for records and ``why``)
    are derived from the inputs and ``maxima`` when first read, unless given: an
    auction scores every challenger every cycle, and most bids are never explained.
    """

    __slots__ = (
        "_counter_terms",
        "_maxima",
        "_ratios",
        "activation",
        "behavior",
        "counters",
        "custom",
        "distances",
        "rank",
        "run_start",
    )

    def __init__(
        self,
        behavior: str,
        distances: Mapping[str, float],
        counters: Mapping[str, Counter],
        ratios: Mapping[str, float] | None = None,
        counter_terms: Mapping[str, float] | None = None,
        activation: float = 0.0,
        custom: bool = False,
        run_start: int = 0,
        rank: Rank = (0, 0, ""),
        maxima: Mapping[str, float] | None = None,
    ) -> None:
        if (ratios is None or counter_terms is None) and maxima is None:
            raise TypeError("Bid needs ratios and counter_terms, or the maxima to derive them")
        self.behavior = behavior
        self.distances = distances
        self.counters = counters
        self.activation = activation
        self.custom = custom
        self.run_start = run_start
        self.rank = rank
        self._maxima = maxima
        self._ratios = ratios
        self._counter_terms = counter_terms

    @staticmethod
    def deriving(
        behavior: str,
        distances: Mapping[str, float],
        counters: Mapping[str, Counter],
        activation: float,
        custom: bool,
        run_start: int,
        rank: Rank,
        maxima: Mapping[str, float],
    ) -> Bid:
        """A bid whose ``ratios`` and ``counter_terms`` derive from ``maxima`` when first
        read: what an auction builds for every challenger.

        The same as ``Bid(..., activation=..., maxima=...)`` at the cost of a positional
        call: CPython 3.11 builds a dict for keyword arguments to a class (measured 2.3
        times the cost), and the runtime builds every bid of every auction each cycle.
        """
        self = _new_bid(Bid)
        self.behavior = behavior
        self.distances = distances
        self.counters = counters
        self.activation = activation
        self.custom = custom
        self.run_start = run_start
        self.rank = rank
        self._maxima = maxima
        self._ratios = None
        self._counter_terms = None
        return self

    def _derive(self) -> None:
        assert self._maxima is not None
        act = compute_activation(self.distances, self.counters, self._maxima)
        if self._ratios is None:
            self._ratios = act.ratios
        if self._counter_terms is None:
            self._counter_terms = act.counter_terms

    @property
    def ratios(self) -> Mapping[str, float]:
        """``V / M`` per reported variable (eq. (1))."""
        if self._ratios is None:
            self._derive()
        assert self._ratios is not None
        return self._ratios

    @property
    def counter_terms(self) -> Mapping[str, float]:
        """``Y`` per counter (eq. (5))."""
        if self._counter_terms is None:
            self._derive()
        assert self._counter_terms is not None
        return self._counter_terms

    _FIELDS = (
        "behavior",
        "distances",
        "counters",
        "ratios",
        "counter_terms",
        "activation",
        "custom",
        "run_start",
        "rank",
    )


#: One scored request, as :meth:`~distarch.auction.MutexAuction.decide` keeps it until
#: someone reads the result's bids (the award needs only the levels; most bids are never
#: read): ``(level, run_start, rank, behavior, request, counters, denied)`` = its activation
#: level, the cycle its unbroken run of requests started, its rank, its behavior, the
#: request, its counters with the denial counter (``None``: the denial counter alone,
#: made when the bid is read), its consecutive denials before this cycle. A plain
#: tuple, always unpacked by those names: a named tuple costs 3.5 to 6 times as much
#: to build (``tuple.__new__``, its ``__new__``), and ``decide`` builds one per request
#: every cycle (measured: the engine's cycle 5 % slower).
_Row = tuple[float, int, Rank, str, Request, Mapping[str, Counter] | None, int]


class AuctionResult(_Value):
    """The outcome of one mutex's auction in one cycle, explaining itself (a value:
    do not change one).

    ``bids`` are in rank order. An auction decided here builds them when they are
    first read: the award needs only the levels, and most results are never explained.
    """

    __slots__ = ("_basis", "_bids", "_rows", "cycle", "maxima", "mutex", "reason", "winner")

    def __init__(
        self,
        cycle: int,
        mutex: str,
        maxima: Mapping[str, float],
        bids: tuple[Bid, ...],
        winner: str | None,
        reason: Reason,
    ) -> None:
        self.cycle = cycle
        self.mutex = mutex
        self.maxima = maxima
        self.winner = winner
        self.reason = reason
        self._bids: tuple[Bid, ...] | None = bids
        self._rows: list[_Row] | None = None
        self._basis: object = None  # the auction state it was decided on

    @classmethod
    def _scored(
        cls,
        cycle: int,
        mutex: str,
        maxima: Mapping[str, float],
        rows: list[_Row],
        winner: str | None,
        reason: Reason,
        basis: object,
    ) -> AuctionResult:
        self = cls.__new__(cls)
        self.cycle, self.mutex, self.maxima = cycle, mutex, maxima
        self.winner, self.reason = winner, reason
        self._bids, self._rows, self._basis = None, rows, basis
        return self

    @property
    def bids(self) -> tuple[Bid, ...]:
        """Every challenger's bid, in rank order."""
        if self._bids is None:
            assert self._rows is not None
            maxima = self.maxima
            self._bids = tuple(
                Bid.deriving(
                    behavior,
                    r.distances,
                    _denial_only(r, denied) if counters is None else counters,
                    level,
                    r.custom_activation,
                    run_start,
                    rank,
                    maxima,
                )
                for level, run_start, rank, behavior, r, counters, denied in self._rows
            )
        return self._bids

    def _runs(self) -> list[tuple[str, int]]:
        """(behavior, run start) of every challenger, without building the bids."""
        if self._rows is not None:
            return [(behavior, run_start) for _, run_start, _, behavior, *_ in self._rows]
        assert self._bids is not None
        return [(b.behavior, b.run_start) for b in self._bids]

    _FIELDS = ("cycle", "mutex", "maxima", "bids", "winner", "reason")

    def bid(self, behavior: str) -> Bid:
        """The bid of ``behavior``; :class:`KeyError` if it did not request."""
        for b in self.bids:
            if b.behavior == behavior:
                return b
        raise KeyError(f"{behavior!r} did not request mutex {self.mutex!r} in cycle {self.cycle}")

    @property
    def activations(self) -> dict[str, float]:
        """Activation level by behavior."""
        return {b.behavior: b.activation for b in self.bids}

    def explain(self) -> str:
        """The award in words and numbers: each challenger's terms, the winner, the rule."""
        lines = [f"cycle {self.cycle}, mutex {self.mutex!r}"]
        if self.maxima:
            lines.append("  maxima: " + ", ".join(f"{k}={v:.6g}" for k, v in self.maxima.items()))
        for b in self.bids:
            lines.append(f"  {b.behavior}: activation {b.activation:.6f}")
            for k, v in b.distances.items():
                if v < 0:
                    lines.append(f"    {k} = -1 (cannot estimate; dropped)")
                else:
                    m = self.maxima.get(k, v)
                    lines.append(
                        f"    {k} = {v:.6g} / max {m:.6g} -> ratio {b.ratios.get(k, 0.0):.6f},"
                        f" term {1 - b.ratios.get(k, 0.0):.6f}"
                    )
            for k, c in b.counters.items():
                lines.append(
                    f"    counter {k} = {c.count} (scalar {c.scalar:g}, res {c.res:g})"
                    f" -> term {b.counter_terms.get(k, 0.0):.6f}"
                )
            if b.custom:
                lines.append("    (custom activation function)")
            lines.append(f"    run of requests since cycle {b.run_start}, rank {list(b.rank)}")
        if self.winner is None:
            lines.append("  no winner: no requests")
        else:
            why = {
                Reason.HIGHEST: "highest activation",
                Reason.EARLIEST_RUN: "tie on activation, earliest unbroken run of requests",
                Reason.DEPLOYMENT_ORDER: "tie on activation and run start, first in deployment",
                Reason.NO_REQUESTS: "",
            }[self.reason]
            lines.append(f"  winner: {self.winner} ({why})")
        return "\n".join(lines)


_new_bid = object.__new__


def _denial_only(r: Request, denied: int) -> dict[str, Counter]:
    assert r.denial is not None
    return {DENIAL: r.denial.at(denied)}
