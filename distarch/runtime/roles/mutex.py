"""A mutex host's phases: the shared maxima, custom levels if any, every auction here.

Phases 3-4. Every mutex host receives every behavior host's requests, so it takes
the maxima itself (:class:`.protocol.mutex.Auctions`); it asks the hosts of
behaviors with custom activations for their levels, runs its auctions and sends the
awards (to the behavior hosts in the paper's order; under ``act: with_requests`` only
to device hosts elsewhere that guard its mutexes) and, unless it is the clock, the
auctions' results for the record.
"""

from __future__ import annotations

from collections.abc import Iterable

from distarch.engine import ActMode

from .. import messages as M
from ..endpoint import Endpoint
from ..protocol.mutex import Auctions
from ..waiting import Cycle, collect

__all__ = ["MutexRole"]


class MutexRole:
    """The auction houses of one mutex host (``mutexes``)."""

    def __init__(self, ep: Endpoint, mutexes: Iterable[str]) -> None:
        lay = ep.layout
        self.ep = ep
        self.auctions = Auctions(mutexes, lay.maxima)
        self.houses = self.auctions.houses
        self.offered = lay.cycle.act is ActMode.WITH_REQUESTS
        # Whether another host drives an actuator of a mutex auctioned here.
        self.remote_guards = any(
            h != ep.name and m in self.houses for h, ms in lay.device_hosts.items() for m in ms
        )

    async def award(self, cyc: Cycle) -> None:
        """Phases 3-4: the shared maxima, custom levels if any, every auction here."""
        ep = self.ep
        bids = self.auctions.bids(cyc.requests)
        for h, m, b in bids.refused:
            ep.reject(
                "duplicate",
                f"cycle {cyc.n}: host {h}'s request of {m!r} for behavior {b!r} left out:"
                f" host {bids.sender[(m, b)]} requested it for a behavior of that name",
                h,
            )
        custom: dict[tuple[str, str], float | None] = {}
        wanted = self.auctions.wanted(cyc.n, bids)
        if wanted:
            # Ask the hosts of behaviors with custom activations for their levels.
            for h, ws in wanted.items():
                ep.send(M.Scoring(**ep.head(), cycle=cyc.n, to=h, wanted=ws))
            for _, sc in await collect(ep, cyc, "scores", sorted(wanted), 1, M.Scores):
                for sco in sc.scores:
                    custom[(sco.mutex, sco.behavior)] = sco.activation
        results = self.auctions.run(cyc.n, bids, custom)
        winners = {r.mutex: r.winner for r in results}
        if not self.offered or self.remote_guards:
            ep.send(M.Awards(**ep.head(), cycle=cyc.n, winners=winners))
        if self.offered:
            cyc.winners.update(winners)
        if ep.is_clock:
            cyc.auctions.update({r.mutex: r for r in results})
        else:
            ep.send(
                {
                    "kind": "auctions",
                    **ep.head(),
                    "cycle": cyc.n,
                    "results": [M.auction_wire(r) for r in results],
                    "refused": ep.take_refused(),
                }
            )
