"""What a host files, and what it refuses: the inbox of the cycles under way.

Pure decisions (no asyncio, no clock: the time comes in as a number). A host
hands every decoded message that passed the sender check (the key's host is the
payload's ``host`` and may send that kind, see :mod:`.kinds`) to
:meth:`Inbox.file`, which files it by kind, cycle and sender or returns why not:

=============  ===============================================================
refusal        when
=============  ===============================================================
``stale``      its cycle is over here (counted apart, as ``stale_messages``)
``future``     its cycle is beyond the window: more than ``window`` cycles after
               the newest tick this host has taken (nobody can have a message of
               a cycle whose tick the clock has not sent)
``epoch``      a tick or stop that is not of the clock's epoch (the first clock
               epoch heard is the run's: the clock never restarts within a run);
               or a second message of a cycle from an old epoch of a host
``tick``       a tick far beyond the newest one: more cycles ahead than could have
               passed since it arrived (at most one cycle per ``min_cycle`` s)
``budget``     the sender already has ``max_messages`` messages or ``max_bytes``
               bytes waiting here: a host cannot be made to hold more than that
               for anyone
``conflict``   a second, different message of the same kind, cycle, sender and
               epoch (a forgery, or a bug); the first stays
=============  ===============================================================

A second copy of a message already filed (a host that sent it again because it
was asked to, see ``resend``) is not a refusal: :meth:`Inbox.file` returns
``"again"`` and the host ignores it quietly.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple, Protocol

__all__ = ["AGAIN", "Filed", "Inbox", "Message"]

AGAIN = "again"
"""What :meth:`Inbox.file` returns for a copy of a message already filed."""


class Message(Protocol):
    """What the inbox reads of a message (every per-cycle message has these)."""

    @property
    def kind(self) -> str: ...
    @property
    def host(self) -> str: ...
    @property
    def epoch(self) -> int: ...
    @property
    def cycle(self) -> int: ...


class Filed(NamedTuple):
    """A filed message, its size on the wire and a digest of its bytes (a tuple: one
    is made per message, and a class's ``__init__`` would be a Python call each)."""

    msg: Message
    size: int
    digest: int


# Filed(msg, size, digest) without the Python-level __new__ of a named tuple.
_new_filed = tuple.__new__


class Inbox:
    """Messages of the cycles under way, by kind, cycle and sender.

    ``window``: how many cycles past the newest tick a message may be for.
    ``max_messages``/``max_bytes``: what one sender may have waiting here at once.
    ``min_cycle``: the shortest a cycle can take (s): a tick may be ahead of the
    newest one by at most the cycles that could have passed since that one came.
    """

    def __init__(
        self,
        *,
        window: int = 2,
        max_messages: int = 64,
        max_bytes: int = 16 * 1024 * 1024,
        min_cycle: float = 0.001,
    ) -> None:
        self.window = window
        self.max_messages = max_messages
        self.max_bytes = max_bytes
        self.min_cycle = min_cycle
        self.floor = -1
        """Cycles at or below this are over here: their messages are stale."""
        self.newest_tick = -1
        """The newest tick filed (or, on the clock, sent)."""
        self._newest_tick_at: float | None = None
        self.clock_epoch: int | None = None
        """The clock's epoch, once heard (its hello, or its first tick)."""
        self._by: dict[str, dict[int, dict[str, Filed]]] = {}
        # What each sender has waiting here (a host with nothing waiting has no entry).
        self._count: dict[str, int] = {}
        self._bytes: dict[str, int] = {}

    # -- the clock's epoch and ticks ---------------------------------------------------
    def clock_heard(self, epoch: int) -> str | None:
        """The clock said hello with ``epoch``: pinned if first, else checked."""
        if self.clock_epoch is None:
            self.clock_epoch = epoch
            return None
        return None if epoch == self.clock_epoch else "epoch"

    def check_tick(self, epoch: int, cycle: int, now: float) -> str | None:
        """Whether a tick (already known to come from the clock's key) can be taken."""
        if self.clock_epoch is None:
            self.clock_epoch = epoch
        elif epoch != self.clock_epoch:
            return "epoch"
        if self._newest_tick_at is not None:
            passed = max(0.0, now - self._newest_tick_at)
            if cycle > self.newest_tick + self.window + int(passed / self.min_cycle):
                return "tick"
        return None

    def tick_taken(self, cycle: int, now: float) -> None:
        """A tick was filed (or sent, on the clock): the window moves with it."""
        if cycle > self.newest_tick:
            self.newest_tick = cycle
            self._newest_tick_at = now

    @property
    def horizon(self) -> int:
        """The last cycle whose messages (other than ticks) are filed."""
        return max(self.newest_tick, self.floor) + self.window

    # -- filing ------------------------------------------------------------------------
    def file(
        self, msg: Message, size: int, digest: int, member_epoch: int | None = None
    ) -> str | None:
        """File ``msg``; ``None`` if filed, :data:`AGAIN` for a copy, else the refusal.

        ``member_epoch``: the epoch the sender is a member with, if known (a second
        message of a cycle from another epoch of the same host: the member's stays).
        """
        cycle = msg.cycle
        if cycle <= self.floor:
            return "stale"
        if msg.kind != "tick" and cycle > self.horizon:
            return "future"
        host = msg.host
        by_cycle = self._by.get(msg.kind)
        if by_cycle is None:
            by_cycle = self._by[msg.kind] = {}
        senders = by_cycle.get(cycle)
        if senders is None:
            senders = by_cycle[cycle] = {}
        old = senders.get(host)
        count = self._count.get(host, 0)
        held_bytes = self._bytes.get(host, 0)
        if old is not None:
            if old.msg.epoch == msg.epoch:
                return AGAIN if old.digest == digest and old.size == size else "conflict"
            if member_epoch == old.msg.epoch:
                return "epoch"  # the member's message stays; this one is of another epoch
            count -= 1
            held_bytes -= old.size
        if count + 1 > self.max_messages or held_bytes + size > self.max_bytes:
            if not senders:
                by_cycle.pop(cycle, None)
            return "budget"
        senders[host] = _new_filed(Filed, (msg, size, digest))
        self._count[host] = count + 1
        self._bytes[host] = held_bytes + size
        # A replaced message of an old epoch is reported by the caller as "epoch".
        return None if old is None else "replaced"

    def _forget(self, host: str, filed: Filed) -> None:
        n = self._count.get(host, 0) - 1
        if n <= 0:
            self._count.pop(host, None)
            self._bytes.pop(host, None)
        else:
            self._count[host] = n
            self._bytes[host] -= filed.size

    # -- reading -----------------------------------------------------------------------
    def of(self, kind: str, cycle: int) -> dict[str, Message]:
        """The messages of ``kind`` and ``cycle`` filed so far, by sender."""
        return self.current(kind, cycle, {})

    def current(self, kind: str, cycle: int, members: Mapping[str, int]) -> dict[str, Message]:
        """:meth:`of`, only the messages of ``members`` (host -> epoch) of their member
        epoch (every message when ``members`` is empty: before the first tick)."""
        senders = self._by.get(kind, {}).get(cycle)
        if not senders:
            return {}
        if not members:
            return {h: f.msg for h, f in senders.items()}
        get = members.get
        return {h: f.msg for h, f in senders.items() if get(h) == f.msg.epoch}

    def cycles(self, kind: str) -> list[int]:
        """The cycles with a message of ``kind`` filed, oldest first."""
        return sorted(self._by.get(kind, {}))

    def held(self, host: str) -> tuple[int, int]:
        """How many messages, and bytes, of ``host`` are waiting here."""
        return self._count.get(host, 0), self._bytes.get(host, 0)

    # -- closing -----------------------------------------------------------------------
    def drop(self, kind: str, below: int) -> None:
        """Forget the messages of ``kind`` of the cycles before ``below``."""
        box = self._by.get(kind)
        if not box:
            return
        for c in [c for c in box if c < below]:
            for h, f in box.pop(c).items():
                self._forget(h, f)

    def close(self, cycle: int) -> list[Message]:
        """Cycle ``cycle`` is over here: forget it and every earlier one, raise the
        floor; returns the messages that were filed for ``cycle`` itself."""
        self.floor = max(self.floor, cycle)
        last: list[Message] = []
        for box in self._by.values():
            for c in [c for c in box if c <= cycle]:
                for h, f in box.pop(c).items():
                    self._forget(h, f)
                    if c == cycle:
                        last.append(f.msg)
        return last
