"""Lost messages: what a host keeps of what it sent, and how it answers a ``resend``.

A host that waited too long for a message of its phase asks its senders for it
again (:class:`~.clock.PhaseWait` says when); each keeps what it sent for the last
cycles and sends its copy again, or, sure that it will never send one, answers
``none`` so the asker stops waiting (``docs/protocol.md``, "Lost messages"). Pure
decisions: given the time as a number, they return what to publish.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

__all__ = ["AGAIN_EVERY", "Answer", "Reply", "Resends", "out_of"]

AGAIN_EVERY = 0.1
"""Seconds between two copies of one message sent on request (asks come from every
host that lacks it)."""


class Answer(enum.Enum):
    """How a host answers a request for its message of a cycle."""

    NOTHING = "nothing"
    """Not asked of this host, answered lately, or nothing to say yet."""
    AGAIN = "again"
    """Publish the kept copy again (the bytes sent the first time)."""
    NONE = "none"
    """Say it has none and never will (starting, or its cycle is over)."""
    STOP = "stop"
    """The clock, asked for a tick after the run: its stop again."""


@dataclass(frozen=True)
class Reply:
    answer: Answer
    copy: tuple[str, bytes] | None = None
    """(key, payload) of the kept copy, for :attr:`Answer.AGAIN`."""


_NOTHING = Reply(Answer.NOTHING)


def out_of(
    started: bool, cycle: int, floor: int, tick_members: Mapping[str, int] | None, me: str,
    epoch: int,
) -> bool:  # fmt: skip
    """Whether this host (this epoch) is sure to send nothing more for ``cycle``.

    Started, a cycle at or below the inbox's floor is over. Starting, only a tick of
    that cycle that leaves this epoch out says so (``tick_members``: its members, or
    ``None`` without that tick): the asker may have had the tick that admits it before
    this host did, and a "none" then would get it declared gone.
    """
    if started:
        return cycle <= floor
    return tick_members is not None and tick_members.get(me) != epoch


class Resends:
    """What one host sent lately, what others said they have none of, what it asked."""

    def __init__(self) -> None:
        self.sent: dict[tuple[str, int], tuple[str, bytes]] = {}
        self.resent_at: dict[tuple[str, int], float] = {}
        self.none: dict[tuple[str, int], set[str]] = {}
        """(kind, cycle) -> the hosts that said they have none."""
        self.asked_for: set[tuple[str, int, str]] = set()
        self.asked = 0
        self.resent = 0

    def keep(self, kind: str, cycle: int, key: str, payload: bytes) -> None:
        """A per-cycle message sent: kept to send again if asked."""
        self.sent[(kind, cycle)] = (key, payload)

    def none_of(self, kind: str, cycle: int) -> set[str]:
        """The senders that said they have no ``kind`` of ``cycle`` (a live set)."""
        return self.none.setdefault((kind, cycle), set())

    def ask(self, kind: str, cycle: int, senders: Iterable[str]) -> list[str]:
        """Senders to ask for their ``kind`` of ``cycle`` again (sorted; empty: none)."""
        of = sorted(senders)
        if of:
            self.asked += 1
            self.asked_for.update((kind, cycle, h) for h in of)
        return of

    def was_asked(self, kind: str, cycle: int, sender: str) -> bool:
        """Whether a copy of this message was asked for (a late copy is not stale)."""
        return (kind, cycle, sender) in self.asked_for

    def answer(
        self,
        want: str,
        cycle: int,
        now: float,
        *,
        asked_me: bool,
        clock_stopped: bool,
        out: bool,
    ) -> Reply:
        """How to answer a request for our ``want`` of ``cycle`` at ``now``.

        ``asked_me``: this host is among those asked; ``clock_stopped``: this is the
        clock and the run is over; ``out``: :func:`out_of` for that cycle.
        """
        if not asked_me:
            return _NOTHING
        if want == "tick" and clock_stopped:
            return Reply(Answer.STOP)
        k = (want, cycle)
        if now - self.resent_at.get(k, -1.0) < AGAIN_EVERY:
            return _NOTHING
        copy = self.sent.get(k)
        if copy is None:
            if want != "tick" and out:
                self.resent_at[k] = now
                return Reply(Answer.NONE)
            return _NOTHING
        self.resent_at[k] = now
        self.resent += 1
        return Reply(Answer.AGAIN, copy)

    def forget(self, before: int) -> None:
        """Keep what was sent for the cycles from ``before`` on only (the rest is never
        asked for)."""
        for k in [k for k in self.sent if k[1] < before]:
            del self.sent[k]
        for d in (self.resent_at, self.none):
            for k in [k for k in d if k[1] < before]:
                del d[k]
        if len(self.asked_for) > 256:  # copies come late by a few cycles at most
            self.asked_for = {a for a in self.asked_for if a[1] >= before - 16}
