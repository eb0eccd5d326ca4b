"""Re-run every recorded auction through the core and report where it disagrees.

For each cycle and mutex the record holds every request with its distances,
counters, run start and rank, and the maxima the mutex scored with. Replay
checks, with the core's own functions:

* the award: each bid re-scored with :func:`~distarch.auction.score` from the
  recorded maxima, counters, run start and rank, and the winner and reason
  re-picked with :func:`~distarch.auction.select_winner`; any activation level,
  winner or reason that differs is reported (``activation``, ``winner``, ``reason``);
* the mutex's memory: a :class:`~distarch.auction.MutexAuction` fed the recorded
  requests cycle after cycle must find the recorded run starts and denial
  counters (``run_start``, ``denial``). It follows the *replayed* awards, so one
  wrong winner is reported once, at its own cycle, not again in the cycles after.
  (A mutex missing from a cycle -- a late award in realtime mode -- ends this
  check for that mutex: its memory cannot be followed across the gap.)
* the maxima exchange: the recorded maxima must be the maxima of the cycle's
  recorded requests, over every mutex (``global``) or the mutex's own
  (``per_mutex``) as the record's ``/meta`` says (``maxima``).

Custom activation levels are not recomputed (the behavior's function is not in
the record); their recorded values are taken as given.

A sound record gives no difference. Exact comparison throughout: the record keeps
floats bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

from distarch.activation import CounterSpec, maxima_of, merge_maxima
from distarch.auction import DENIAL, AuctionResult, MutexAuction, Request, score, select_winner

from .reader import Record

__all__ = ["Difference", "format_differences", "replay"]


@dataclass(frozen=True)
class Difference:
    """One disagreement between the record and the replay."""

    cycle: int
    mutex: str
    what: str
    """``winner``, ``reason``, ``activation``, ``run_start``, ``denial`` or ``maxima``."""
    behavior: str | None
    recorded: object
    replayed: object

    def __str__(self) -> str:
        who = f" {self.behavior}" if self.behavior else ""
        return (
            f"cycle {self.cycle} mutex {self.mutex}:{who} {self.what} recorded"
            f" {self.recorded!r}, replayed {self.replayed!r}"
        )


def _requests(a: AuctionResult) -> list[Request]:
    """The requests behind a recorded auction (the denial counter back to a spec)."""
    out = []
    for b in a.bids:
        counters = dict(b.counters)
        denial = counters.pop(DENIAL, None)
        out.append(
            Request(
                behavior=b.behavior,
                mutex=a.mutex,
                distances=dict(b.distances),
                counters=counters,
                rank=b.rank,
                denial=None if denial is None else CounterSpec(denial.scalar, denial.res),
                custom_activation=b.custom,
            )
        )
    return out


def _award(a: AuctionResult) -> tuple[list[Difference], str | None]:
    diffs: list[Difference] = []
    bids = []
    for b in a.bids:
        again = score(
            b.behavior,
            b.distances,
            b.counters,
            a.maxima,
            run_start=b.run_start,
            rank=b.rank,
            custom=b.activation if b.custom else None,
        )
        if again.activation != b.activation:
            diffs.append(
                Difference(
                    a.cycle, a.mutex, "activation", b.behavior, b.activation, again.activation
                )
            )
        bids.append(again)
    winner, reason = select_winner(bids)
    if winner != a.winner:
        diffs.append(Difference(a.cycle, a.mutex, "winner", None, a.winner, winner))
    elif reason != a.reason:
        diffs.append(Difference(a.cycle, a.mutex, "reason", None, a.reason.value, reason.value))
    return diffs, winner


def _memory(auction: MutexAuction, a: AuctionResult, winner: str | None) -> list[Difference]:
    diffs: list[Difference] = []
    custom = {b.behavior: b.activation for b in a.bids if b.custom}
    again = auction.decide(a.cycle, _requests(a), a.maxima, custom)
    for b, r in zip(a.bids, sorted(again.bids, key=lambda x: x.rank), strict=True):
        if r.run_start != b.run_start:
            diffs.append(
                Difference(a.cycle, a.mutex, "run_start", b.behavior, b.run_start, r.run_start)
            )
        rec, rep = b.counters.get(DENIAL), r.counters.get(DENIAL)
        if rec is not None and rep is not None and rec.count != rep.count:
            diffs.append(Difference(a.cycle, a.mutex, "denial", b.behavior, rec.count, rep.count))
    # Follow the replayed award, so that a wrong winner is not blamed again later.
    auction.commit(
        AuctionResult(again.cycle, again.mutex, again.maxima, again.bids, winner, again.reason)
    )
    return diffs


def _maxima(record: Record, mode: str) -> list[Difference]:
    diffs: list[Difference] = []
    for c in record.cycles:
        local = {m: maxima_of(b.distances for b in a.bids) for m, a in c.auctions.items()}
        shared = merge_maxima(local.values())
        for m, a in c.auctions.items():
            want = shared if mode == "global" else dict(sorted(local[m].items()))
            if dict(a.maxima) != want:
                diffs.append(Difference(c.cycle, m, "maxima", None, dict(a.maxima), want))
    return diffs


def replay(record: Record) -> list[Difference]:
    """Every difference between the record and the core's replay of it, in cycle order."""
    diffs: list[Difference] = []
    houses: dict[str, MutexAuction | None] = {}
    last: dict[str, int] = {}
    for c in record.cycles:
        for m, a in c.auctions.items():
            award, winner = _award(a)
            diffs.extend(award)
            if m not in houses:
                houses[m] = MutexAuction(m) if c.cycle == record.cycles[0].cycle else None
            elif last[m] != c.cycle - 1:
                # A cycle of this mutex is missing (realtime: its award was late): the
                # mutex's memory cannot be followed across the gap.
                houses[m] = None
            last[m] = c.cycle
            house = houses[m]
            if house is not None:
                diffs.extend(_memory(house, a, winner))
    if record.meta.maxima in ("global", "per_mutex"):
        diffs.extend(_maxima(record, record.meta.maxima))
    return sorted(diffs, key=lambda d: (d.cycle, d.mutex))


def format_differences(record: Record, diffs: list[Difference]) -> str:
    """The replay's verdict in words: a count, then one line per difference."""
    n_auctions = sum(len(c.auctions) for c in record.cycles)
    if not diffs:
        return (
            f"replay: {n_auctions} auctions in {len(record.cycles)} cycles re-run;"
            " no difference from the record"
        )
    cycles = sorted({d.cycle for d in diffs})
    lines = [
        f"replay: {len(diffs)} difference(s) in {len(cycles)} cycle(s) of"
        f" {len(record.cycles)} ({n_auctions} auctions re-run):"
    ]
    lines += [f"  {d}" for d in diffs]
    return "\n".join(lines)
