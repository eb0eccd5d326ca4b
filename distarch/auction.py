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

The values it takes and gives (:class:`Request`, :class:`Bid`, :class:`AuctionResult`,
:class:`Reason`) are in :mod:`distarch.bids` and re-exported here; this module holds
the award rule and the auction house.
"""

from __future__ import annotations

import operator
from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType

from .activation import (
    Counter,
    activation_level,
    level_of,
    maxima_of,
    validate_activation,
)
from .bids import DENIAL, AuctionResult, Bid, Rank, Reason, Request, _Row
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
    level = (
        activation_level(distances, counters, maxima)
        if custom is None
        else validate_activation(behavior, custom)
    )
    # No copies: a request's maps are its own (the goal set and the wire build them
    # fresh for every request) and results are not changed after the fact.
    return Bid.deriving(behavior, distances, counters, level, custom is not None, run_start, rank,
                        maxima)  # fmt: skip


def select_winner(bids: Iterable[Bid]) -> tuple[str | None, Reason]:
    """The award rule: highest activation; ties to the earliest run, then deployment order.

    Activation levels are compared exactly. The order of ``bids`` does not matter.
    """
    return _award([(b.activation, b.run_start, b.rank, b.behavior) for b in bids])


def _award(entries: Sequence[tuple[float, int, Rank, str] | _Row]) -> tuple[str | None, Reason]:
    """:func:`select_winner` over (activation, run start, rank, behavior, ...) entries."""
    if not entries:
        return None, _NO_REQUESTS
    best = entries[0]
    tie = False
    for e in entries[1:]:  # one pass for the common case: a strict highest
        if e[0] > best[0]:
            best, tie = e, False
        elif e[0] == best[0]:
            tie = True
    if not tie:
        return best[3], _HIGHEST
    top = best[0]
    pool = [e for e in entries if e[0] == top]
    first = min(e[1] for e in pool)
    pool = [e for e in pool if e[1] == first]
    if len(pool) == 1:
        return pool[0][3], Reason.EARLIEST_RUN
    return min(pool, key=_entry_rank)[3], Reason.DEPLOYMENT_ORDER


_entry_rank = operator.itemgetter(2)
_NO_REQUESTS, _HIGHEST = Reason.NO_REQUESTS, Reason.HIGHEST
_NO_CUSTOM: Mapping[str, float] = MappingProxyType({})


class MutexAuction:
    """The auction house of one mutex: requests, maxima, award, denial counters.

    Typical use, once per cycle::

        local = auction.local_maxima(requests)        # phase 3, before the exchange
        result = auction.decide(cycle, requests, maxima, custom)   # phase 4
        auction.commit(result)
    """

    def __init__(self, name: str) -> None:
        self.name = name
        # behavior -> (start of its unbroken run of requests, last cycle it requested,
        # consecutive denials up to then); plain tuples, rebuilt every cycle.
        self._history: dict[str, tuple[int, int, int]] = {}
        self._last_cycle: int | None = None

    def denial_count(self, behavior: str) -> int:
        """Consecutive cycles, up to the last committed one, that ``behavior`` was denied."""
        h = self._history.get(behavior)
        return 0 if h is None else h[2]

    def _run_start(self, behavior: str, cycle: int) -> int:
        h = self._history.get(behavior)
        if h is not None and h[1] == cycle - 1:
            return h[0]
        return cycle

    def _denied_before(self, behavior: str, cycle: int) -> int:
        h = self._history.get(behavior)
        # A behavior that did not request in the previous cycle stopped its run:
        # its denial counter starts again from zero.
        if h is not None and h[1] == cycle - 1:
            return h[2]
        return 0

    def counters_for(self, request: Request, cycle: int) -> dict[str, Counter]:
        """The request's counters, plus the mutex's denial counter when it asks for one."""
        return self._counters(request, self._denied_before(request.behavior, cycle))

    @staticmethod
    def _counters(request: Request, denied: int) -> dict[str, Counter]:
        if request.denial is None:
            return dict(request.counters)
        denial = request.denial.at(denied)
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

        ``maxima`` is kept in the result as given (not copied): do not change it after.
        """
        if self._last_cycle is not None and cycle <= self._last_cycle:
            raise ValueError(
                f"mutex {self.name!r}: cycle {cycle} is not after the last committed"
                f" cycle {self._last_cycle}"
            )
        if custom is None:
            custom = _NO_CUSTOM
        seen: set[str] = set()
        rows: list[_Row] = []
        history = self._history
        previous = cycle - 1
        name = self.name
        for r in requests:
            behavior = r.behavior
            if r.mutex != name:
                raise InvalidRequestError(
                    behavior, f"request for mutex {r.mutex!r} sent to mutex {name!r}"
                )
            if behavior in seen:
                raise InvalidRequestError(
                    behavior, f"requested mutex {name!r} twice in cycle {cycle}"
                )
            seen.add(behavior)
            h = history.get(behavior)
            if h is not None and h[1] == previous:  # its run of requests goes on
                run_start, denied = h[0], h[2]
            else:
                run_start, denied = cycle, 0
            spec = r.denial
            if spec is not None and not r.counters and not r.custom_activation:
                # The usual request: the denial counter alone. Its term is all the level
                # needs; the counter itself is made when the bids are read.
                y = 1.0 if denied >= spec.res else denied / spec.scalar
                level = level_of(r.distances, maxima, y, 1)
                rows.append((level, run_start, r.rank, behavior, r, None, denied))
                continue
            counters = self._counters(r, denied)
            if r.custom_activation:
                given = custom.get(behavior)
                if given is None:
                    raise InvalidRequestError(
                        behavior, "declares a custom activation but none was computed"
                    )
                level = validate_activation(behavior, given)
            else:
                level = activation_level(r.distances, counters, maxima)
            rows.append((level, run_start, r.rank, behavior, r, counters, denied))
        rows.sort(key=_entry_rank)
        winner, reason = _award(rows)
        return AuctionResult._scored(cycle, name, maxima, rows, winner, reason, history)

    def commit(self, result: AuctionResult) -> None:
        """Fold a decided cycle into the state: run starts and denial counters."""
        old = self._history
        history: dict[str, tuple[int, int, int]] = {}
        previous = result.cycle - 1
        winner = result.winner
        cycle = result.cycle
        rows = result._rows
        if rows is not None and result._basis is old:
            # Decided on this very state: the rows carry the denials before this cycle.
            for _, run_start, _, behavior, _, _, denied in rows:
                history[behavior] = (run_start, cycle, 0 if behavior == winner else denied + 1)
        else:
            for behavior, run_start in result._runs():
                if behavior == winner:
                    denied = 0
                else:
                    prev = old.get(behavior)
                    denied = prev[2] + 1 if prev is not None and prev[1] == previous else 1
                history[behavior] = (run_start, cycle, denied)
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
