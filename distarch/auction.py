"""The auction house of one mutex (paper section III-C).

Every cycle a mutex records the requests for its resource, takes part in the
maxima exchange, scores each challenger with :func:`compute_activation` and
awards the resource to the highest. It keeps, across cycles, only what the tie
rule and the denial counter need: when each behavior's current unbroken run of
requests started, and how many consecutive cycles it has been denied.

The object is pure: :meth:`MutexAuction.decide` is a function of its state and
arguments, and :meth:`MutexAuction.commit` folds a result into the state. The
distributed runtime runs the same object on the actuator's host, so a run spread
over many processes awards exactly what the in-process engine awards.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from .activation import (
    Counter,
    CounterSpec,
    compute_activation,
    maxima_of,
    validate_activation,
)
from .errors import InvalidRequestError

__all__ = [
    "DENIAL",
    "AuctionResult",
    "Bid",
    "MutexAuction",
    "Rank",
    "Reason",
    "Request",
    "score",
    "select_winner",
]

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


@dataclass(slots=True)
class Bid:
    """One challenger's line in an auction result: its inputs and its score (a value,
    like :class:`Request`)."""

    behavior: str
    distances: Mapping[str, float]
    counters: Mapping[str, Counter]
    ratios: Mapping[str, float]
    counter_terms: Mapping[str, float]
    activation: float
    custom: bool
    run_start: int
    rank: Rank


@dataclass(frozen=True, slots=True)
class AuctionResult:
    """The outcome of one mutex's auction in one cycle, explaining itself."""

    cycle: int
    mutex: str
    maxima: Mapping[str, float]
    bids: tuple[Bid, ...]
    winner: str | None
    reason: Reason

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


def score(
    behavior: str,
    distances: Mapping[str, float],
    counters: Mapping[str, Counter],
    maxima: Mapping[str, float],
    *,
    run_start: int,
    rank: Rank,
    custom: float | None = None,
) -> Bid:
    """Score one challenger: eq. (6), or its custom activation when given."""
    act = compute_activation(distances, counters, maxima)
    level = act.activation if custom is None else validate_activation(behavior, custom)
    # No copies: a request's maps are its own (the goal set and the wire build them
    # fresh for every request) and results are not changed after the fact.
    return Bid(
        behavior=behavior,
        distances=distances,
        counters=counters,
        ratios=act.ratios,
        counter_terms=act.counter_terms,
        activation=level,
        custom=custom is not None,
        run_start=run_start,
        rank=rank,
    )


def select_winner(bids: Iterable[Bid]) -> tuple[str | None, Reason]:
    """The award rule: highest activation; ties to the earliest run, then deployment order.

    Activation levels are compared exactly. The order of ``bids`` does not matter.
    """
    pool = list(bids)
    if not pool:
        return None, Reason.NO_REQUESTS
    top = max(b.activation for b in pool)
    pool = [b for b in pool if b.activation == top]
    if len(pool) == 1:
        return pool[0].behavior, Reason.HIGHEST
    first = min(b.run_start for b in pool)
    pool = [b for b in pool if b.run_start == first]
    if len(pool) == 1:
        return pool[0].behavior, Reason.EARLIEST_RUN
    return min(pool, key=lambda b: b.rank).behavior, Reason.DEPLOYMENT_ORDER


@dataclass
class _History:
    run_start: int
    last_cycle: int
    denied: int


class MutexAuction:
    """The auction house of one mutex: requests, maxima, award, denial counters.

    Typical use, once per cycle::

        local = auction.local_maxima(requests)        # phase 3, before the exchange
        result = auction.decide(cycle, requests, maxima, custom)   # phase 4
        auction.commit(result)
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self._history: dict[str, _History] = {}
        self._last_cycle: int | None = None

    def denial_count(self, behavior: str) -> int:
        """Consecutive cycles, up to the last committed one, that ``behavior`` was denied."""
        h = self._history.get(behavior)
        return 0 if h is None else h.denied

    def _run_start(self, behavior: str, cycle: int) -> int:
        h = self._history.get(behavior)
        if h is not None and h.last_cycle == cycle - 1:
            return h.run_start
        return cycle

    def _denied_before(self, behavior: str, cycle: int) -> int:
        h = self._history.get(behavior)
        # A behavior that did not request in the previous cycle stopped its run:
        # its denial counter starts again from zero.
        if h is not None and h.last_cycle == cycle - 1:
            return h.denied
        return 0

    def counters_for(self, request: Request, cycle: int) -> dict[str, Counter]:
        """The request's counters, plus the mutex's denial counter when it asks for one."""
        if request.denial is None:
            return dict(request.counters)
        denial = request.denial.at(self._denied_before(request.behavior, cycle))
        if not request.counters:
            return {DENIAL: denial}
        if DENIAL in request.counters:
            raise InvalidRequestError(
                request.behavior,
                f"counter name {DENIAL!r} is reserved for the mutex's denial counter",
            )
        counters = dict(request.counters)
        counters[DENIAL] = denial
        return dict(sorted(counters.items()))

    @staticmethod
    def local_maxima(requests: Iterable[Request]) -> dict[str, float]:
        """The maxima over this mutex's own requests (its share of the exchange)."""
        return maxima_of(r.distances for r in requests)

    def decide(
        self,
        cycle: int,
        requests: Iterable[Request],
        maxima: Mapping[str, float],
        custom: Mapping[str, float] | None = None,
    ) -> AuctionResult:
        """Score every request with ``maxima`` and pick the winner; changes nothing.

        ``custom`` holds the activation levels of behaviors that compute their own.
        Raises :class:`InvalidRequestError` for a request to another mutex, two
        requests of one behavior, or a custom activation outside [0, 1].
        """
        if self._last_cycle is not None and cycle <= self._last_cycle:
            raise ValueError(
                f"mutex {self.name!r}: cycle {cycle} is not after the last committed"
                f" cycle {self._last_cycle}"
            )
        custom = custom or {}
        seen: set[str] = set()
        bids: list[Bid] = []
        for r in requests:
            if r.mutex != self.name:
                raise InvalidRequestError(
                    r.behavior, f"request for mutex {r.mutex!r} sent to mutex {self.name!r}"
                )
            if r.behavior in seen:
                raise InvalidRequestError(
                    r.behavior, f"requested mutex {self.name!r} twice in cycle {cycle}"
                )
            seen.add(r.behavior)
            if r.custom_activation and r.behavior not in custom:
                raise InvalidRequestError(
                    r.behavior, "declares a custom activation but none was computed"
                )
            bids.append(
                score(
                    r.behavior,
                    r.distances,
                    self.counters_for(r, cycle),
                    maxima,
                    run_start=self._run_start(r.behavior, cycle),
                    rank=r.rank,
                    custom=custom.get(r.behavior) if r.custom_activation else None,
                )
            )
        bids.sort(key=lambda b: b.rank)
        winner, reason = select_winner(bids)
        return AuctionResult(cycle, self.name, dict(maxima), tuple(bids), winner, reason)

    def commit(self, result: AuctionResult) -> None:
        """Fold a decided cycle into the state: run starts and denial counters."""
        history: dict[str, _History] = {}
        for b in result.bids:
            prev = self._history.get(b.behavior)
            denied_before = prev.denied if prev and prev.last_cycle == result.cycle - 1 else 0
            denied = 0 if b.behavior == result.winner else denied_before + 1
            history[b.behavior] = _History(b.run_start, result.cycle, denied)
        # Behaviors that did not request this cycle are forgotten: their run ended.
        self._history = history
        self._last_cycle = result.cycle

    def run(
        self,
        cycle: int,
        requests: Iterable[Request],
        maxima: Mapping[str, float],
        custom: Mapping[str, float] | None = None,
    ) -> AuctionResult:
        """:meth:`decide` then :meth:`commit`."""
        result = self.decide(cycle, requests, maxima, custom)
        self.commit(result)
        return result
