"""``distarch why``: why a mutex went to whom in one cycle, in words and numbers.

The core's :meth:`~distarch.auction.AuctionResult.explain` gives each challenger's
distances, ratios to the maxima, counter terms and activation, the winner and the
rule that decided; this adds what happened next (whose command the actuator
applied, delegation included) and the cycle's goal events.
"""

from __future__ import annotations

from .reader import CycleRecord, Record, RecordError

__all__ = ["explain_cycle", "why"]


def why(record: Record, cycle: int, mutex: str | None = None) -> str:
    """The explanation of cycle ``cycle``'s award at ``mutex`` (every mutex if ``None``).

    Raises :class:`~distarch.record.reader.RecordError` for a cycle or mutex the
    record does not hold.
    """
    c = record.cycle(cycle)
    if mutex is not None and mutex not in c.auctions:
        have = ", ".join(c.auctions) or "none"
        raise RecordError(f"{record.path}: no auction of mutex {mutex!r} in cycle {cycle} ({have})")
    return explain_cycle(record.deployment, c, mutex)


def explain_cycle(deployment: str, c: CycleRecord, mutex: str | None = None) -> str:
    """:func:`why` for a cycle already at hand (the live page's, say); ``mutex`` must be
    one of its auctions' (every one if ``None``)."""
    mutexes = [mutex] if mutex is not None else list(c.auctions)
    blocks = [f"{deployment}: cycle {c.cycle}, t = {c.t:.3f} s"]
    for m in mutexes:
        a = c.auctions[m]
        lines = [a.explain()]
        if len(a.bids) >= 2 and a.winner is not None:
            ranked = sorted(a.bids, key=lambda b: -b.activation)
            margin = ranked[0].activation - ranked[1].activation
            lines.append(
                f"  margin over {ranked[1].behavior}: {margin:.6f}"
                + (" (a tie: decided by the tie rule)" if margin == 0 else "")
            )
        cmd = c.applied.get(m)
        if cmd is None:
            lines.append("  applied: nothing (the actuator idled)")
        elif cmd.via is not None and cmd.via != cmd.behavior:
            lines.append(
                f"  applied: {cmd.behavior}'s command, by delegation from {cmd.via}"
                " (its prerequisite was unmet)"
            )
        else:
            lines.append(f"  applied: {cmd.behavior}'s command")
        for r in c.rejected:
            if r.mutex == m:
                lines.append(f"  rejected: {r.behavior}'s command ({r.reason})")
        blocks.append("\n".join(lines))
    if c.events:
        blocks.append("goal events: " + ", ".join(f"{e.goal} {e.event.value}" for e in c.events))
    for f in c.faults:
        blocks.append(f"fault: {f.behavior}.{f.hook}: {f.error}")
    return "\n".join(blocks)
