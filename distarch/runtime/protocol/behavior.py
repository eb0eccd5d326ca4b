"""A behavior host's decisions: whom it waits for custom activation levels, the levels
it answers, whether it acts on a cycle's awards at all.

The goals, requests and acting themselves are the core's
(:class:`distarch.goals.GoalSet`); this module decides what crosses the wire. Pure.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from distarch.auction import Request
from distarch.goals import GoalSet

from .. import messages as M

__all__ = ["acts_on", "custom_hosts", "scores"]


def acts_on(newest_tick: int, cycle: int) -> bool:
    """Whether to act on the awards of ``cycle``: not once a newer tick is here (the
    host fell behind: it was frozen, or cut off); the awards are stale."""
    return newest_tick <= cycle


def custom_hosts(requests: Iterable[Request], mutexes: Mapping[str, str]) -> list[str]:
    """The mutex hosts that will ask this host for custom activation levels (those of
    the mutexes its custom-activation behaviors requested), in order."""
    return sorted({mutexes[r.mutex] for r in requests if r.custom_activation})


def scores(gs: GoalSet, cycle: int, wanted: Iterable[M.ScoreRequest]) -> list[M.Score]:
    """The levels a mutex host asked for, each computed by its behavior with the
    counters and maxima the mutex sent (``None`` for a behavior that made no such
    request this cycle, or whose function failed)."""
    by_name = {(r.mutex, r.behavior): r for r in gs.requests_made(cycle)}
    out = []
    for w in wanted:
        req = by_name.get((w.mutex, w.behavior))
        value = (
            None
            if req is None
            else gs.custom_activation(cycle, req, M.counters_from_msg(w.counters), dict(w.maxima))
        )
        out.append(M.Score(mutex=w.mutex, behavior=w.behavior, activation=value))
    return out
