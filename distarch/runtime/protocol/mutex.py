"""A mutex host's decisions: the cycle's requests per mutex, the maxima they share,
which levels to ask behavior hosts for (custom activations), and the auctions.

Every mutex host receives every behavior host's requests (each sends all of its
requests, for every mutex, in one message), so with ``maxima: global`` each takes the
maxima over all requests of the cycle at all mutexes itself: the paper's exchange
phase costs no message. Pure: it takes the cycle's messages and returns the
auctions' results and the ``scoring`` items to send.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from distarch.activation import maxima_of
from distarch.auction import AuctionResult, MutexAuction, Request
from distarch.engine import MaximaMode

from .. import messages as M

__all__ = ["Auctions", "Bids"]


@dataclass
class Bids:
    """One cycle's requests at this host's mutexes, and whose they are."""

    by_mutex: dict[str, list[Request]]
    sender: dict[tuple[str, str], str] = field(default_factory=dict)
    """(mutex, behavior) -> the behavior host that sent the request."""
    maxima: dict[str, dict[str, float]] = field(default_factory=dict)
    """Mutex -> the maxima its auction scores with."""
    refused: list[tuple[str, str, str]] = field(default_factory=list)
    """``(host, mutex, behavior)``: a request left out, because a host that comes
    earlier in host order sent one for the same behavior at that mutex (two hosts
    whose behaviors share a name: a discovery rule on both adding the same goal, say).
    A behavior requests a mutex once a cycle; the auction would refuse the cycle."""


class Auctions:
    """The auction houses of one mutex host (``names``), cycle after cycle."""

    def __init__(self, names: Iterable[str], maxima: MaximaMode) -> None:
        self.houses = {m: MutexAuction(m) for m in names}
        self.maxima_mode = maxima

    def __bool__(self) -> bool:
        return bool(self.houses)

    def __contains__(self, mutex: object) -> bool:
        return mutex in self.houses

    def bids(self, requests: Mapping[str, M.Requests]) -> Bids:
        """The requests of a cycle (behavior host -> its message) at these mutexes, in
        host order, with the maxima each auction uses."""
        by_mutex: dict[str, list[Request]] = {m: [] for m in self.houses}
        sender: dict[tuple[str, str], str] = {}
        refused: list[tuple[str, str, str]] = []
        for h in sorted(requests):
            for r in requests[h].requests:
                mutex = r[M.R_MUTEX]
                if mutex in by_mutex:
                    key = (mutex, r[M.R_BEHAVIOR])
                    if key in sender:
                        refused.append((h, mutex, r[M.R_BEHAVIOR]))
                        continue
                    by_mutex[mutex].append(M.request_from_msg(r))
                    sender[key] = h
        if self.maxima_mode is MaximaMode.GLOBAL:
            shared = dict(
                sorted(
                    maxima_of(
                        r[M.R_DISTANCES] for h in sorted(requests) for r in requests[h].requests
                    ).items()
                )
            )
            maxima = {m: dict(shared) for m in by_mutex}
        else:
            maxima = {
                m: dict(sorted(MutexAuction.local_maxima(rs).items())) for m, rs in by_mutex.items()
            }
        return Bids(by_mutex, sender, maxima, refused)

    def wanted(self, cycle: int, bids: Bids) -> dict[str, list[M.ScoreRequest]]:
        """Behavior host -> the custom activation levels to ask it for (each with the
        counters and maxima its behavior computes its level from)."""
        wanted: dict[str, list[M.ScoreRequest]] = {}
        for m in sorted(bids.by_mutex):
            for r in bids.by_mutex[m]:
                if r.custom_activation:
                    counters = self.houses[m].counters_for(r, cycle)
                    wanted.setdefault(bids.sender[(m, r.behavior)], []).append(
                        M.ScoreRequest(
                            mutex=m,
                            behavior=r.behavior,
                            counters=M.counters_to_msg(counters),
                            maxima=dict(bids.maxima[m]),
                        )
                    )
        return wanted

    def run(
        self, cycle: int, bids: Bids, custom: Mapping[tuple[str, str], float | None]
    ) -> list[AuctionResult]:
        """Every auction of the cycle, in mutex order. A behavior with a custom
        activation that sent no level is left out of its auction."""
        results = []
        for m in sorted(self.houses):
            kept = [
                r
                for r in bids.by_mutex[m]
                if not r.custom_activation or custom.get((m, r.behavior)) is not None
            ]
            levels = {b: v for (mm, b), v in custom.items() if mm == m and v is not None}
            results.append(self.houses[m].run(cycle, kept, bids.maxima[m], levels))
        return results
