"""The cycle's time: when a tick is due, when a phase is complete or past its deadline,
when to ask again for what has not come, when the run stops.

Pure decisions: every function and method here is given the time (``now``, seconds
on one monotonic clock: ``time.monotonic()`` in the runtime, plain numbers in tests)
and returns what to do and when to wake next; nothing here sleeps, awaits or reads a
clock. The asyncio host (:mod:`distarch.runtime.host`) waits on its inbox until the
instant these give it.

Phases are numbered by *stage* for their realtime deadlines: 0 requests (and sense),
1 scoring/scores, 2 awards, 3 commands, 4 done and auctions (the clock's close).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence, Set
from dataclasses import dataclass

from ..layout import CycleMode, CycleSettings

__all__ = [
    "RESEND_AFTER",
    "RESEND_MAX",
    "Asking",
    "PhaseWait",
    "Poll",
    "TickWait",
    "phase_deadline",
    "step_of",
    "stop_reason",
    "tick_due",
    "tick_time",
]

RESEND_AFTER = 0.1
"""Seconds a host waits for a message before it asks its sender for it again (then
twice as long each time, up to :data:`RESEND_MAX`)."""
RESEND_MAX = 1.0


def step_of(settings: CycleSettings) -> float:
    """The time a cycle advances the world: the step (lockstep) or the period."""
    return settings.step if settings.mode is CycleMode.LOCKSTEP else settings.period


def tick_time(settings: CycleSettings, n: int) -> float:
    """The time of cycle ``n`` in the mode's time (simulated or wall)."""
    return n * step_of(settings)


def tick_due(settings: CycleSettings, t0: float, n: int) -> float | None:
    """Realtime: the instant cycle ``n``'s tick is due (``t0``: when cycle 0 began);
    lockstep: ``None``, a tick goes out as soon as the last cycle is over."""
    if settings.mode is CycleMode.LOCKSTEP:
        return None
    return t0 + n * settings.period


def phase_deadline(settings: CycleSettings, start: float, stage: int) -> float | None:
    """Realtime: when the wait of ``stage`` ends in a cycle that began at ``start``.

    Requests get ``deadline`` of the period; the later stages share the rest in
    quarters, so a cycle's last wait ends just before the next tick. Lockstep: ``None``
    (a phase waits for all its parties, up to the phase timeout).
    """
    if settings.mode is CycleMode.LOCKSTEP:
        return None
    d = settings.deadline
    fraction = d + (1 - d) * stage / 4 if stage < 4 else 0.98
    return start + settings.period * fraction


def stop_reason(
    settings: CycleSettings,
    cycle: int,
    unmet: Sequence[str],
    has_goals: bool,
    adds_pending: bool,
) -> tuple[str | None, bool]:
    """The clock, at the end of ``cycle``: why the run stops (``None``: it goes on),
    and whether it stops at the cycle limit (then ``unmet`` are the goals left).

    ``has_goals``: the deployment has behavior hosts; ``adds_pending``: a person's
    added goal waits for its cycle (the run is not over before it joined).
    """
    if settings.until_goals_met and not unmet and has_goals and not adds_pending:
        return "all goals met", False
    if settings.max_cycles is not None and cycle + 1 >= settings.max_cycles:
        reason = f"cycle limit {settings.max_cycles} reached"
        if unmet:
            reason += f" with goals unmet: {', '.join(unmet)}"
        return reason, True
    return None, False


@dataclass
class Asking:
    """When to ask again for a message that has not come: after :data:`RESEND_AFTER`,
    then twice as long each time, up to :data:`RESEND_MAX` between asks."""

    at: float
    every: float = RESEND_AFTER

    @classmethod
    def starting(cls, now: float) -> Asking:
        return cls(now + RESEND_AFTER)

    def due(self, now: float) -> bool:
        """Whether to ask now; if so, the next ask is scheduled."""
        if now < self.at:
            return False
        self.every = min(2 * self.every, RESEND_MAX)
        self.at = now + self.every
        return True


@dataclass(frozen=True)
class Poll:
    """What a waiting host does now: ask these senders again, stop waiting (the
    deadline passed), or wake again in ``wake_in`` seconds (or on a message)."""

    ask: tuple[str, ...] = ()
    expired: bool = False
    wake_in: float = 0.0


class PhaseWait:
    """One phase's wait for a kind of message of one cycle from ``want``.

    Complete when every wanted sender that is neither dead nor said it has none has
    sent; in lockstep it ends at the phase timeout (the silent ones are then missed,
    and the clock declares them gone), in realtime at the phase's deadline.
    """

    def __init__(
        self,
        settings: CycleSettings,
        want: Set[str],
        now: float,
        deadline: float | None,
    ) -> None:
        self.want = want
        lockstep = settings.mode is CycleMode.LOCKSTEP
        self.limit = now + settings.phase_timeout if lockstep else deadline
        self.asking = Asking.starting(now)

    def complete(self, have: Set[str], dead: Set[str], none: Set[str]) -> bool:
        """Whether everyone still expected has sent."""
        return (self.want - dead - none) <= have

    def poll(self, now: float, have: Set[str], dead: Set[str], none: Set[str]) -> Poll:
        """Not complete: whom to ask again, whether the wait is over, when to wake."""
        ask: tuple[str, ...] = ()
        if self.asking.due(now):
            ask = tuple(sorted(self.want - dead - none - have))
        if self.limit is None:
            return Poll(ask, False, max(self.asking.at - now, 0.0))
        remaining = self.limit - now
        if remaining <= 0:
            return Poll(ask, True, 0.0)
        return Poll(ask, False, max(min(remaining, self.asking.at - now), 0.0))

    def missing(self, have: Iterable[str]) -> tuple[str, ...]:
        """The wanted senders that did not send (when the wait ended)."""
        return tuple(sorted(self.want - set(have)))


class TickWait:
    """A non-clock host's wait for the tick of cycle ``n`` or a later one.

    Lockstep runs every cycle in order; realtime skips to the newest tick when the
    host fell behind. The tick is asked for again like any message (not while the
    clock's token is gone: then the host wakes every :data:`CLOCK_GONE_POLL` seconds
    to see whether it is back). Without a tick for three phase timeouts the host
    gives up, unless the deployment is stepped by hand (it may idle as it likes).
    """

    CLOCK_GONE_POLL = 0.25

    def __init__(self, settings: CycleSettings, clock: str, n: int, now: float) -> None:
        self.clock = clock
        self.n = n
        self.lockstep = settings.mode is CycleMode.LOCKSTEP
        self.patience = 3 * settings.phase_timeout
        self.limit = None if settings.manual else now + self.patience
        self.asking = Asking.starting(now)

    def ready(self, cycles: Sequence[int]) -> tuple[int, int] | None:
        """(the cycle to run, how many were skipped) if a tick is here, else ``None``."""
        ready = [c for c in cycles if c >= self.n]
        if not ready:
            return None
        if self.lockstep:
            return ready[0], 0
        return ready[-1], ready[-1] - self.n

    def poll(self, now: float, clock_dead: bool) -> Poll:
        """No tick yet: ask the clock again, give up (expired), or wake later."""
        ask: tuple[str, ...] = ()
        if not clock_dead and now >= self.asking.at:
            self.asking.due(now)
            ask = (self.clock,)
        remaining = None if self.limit is None else self.limit - now
        if remaining is not None and remaining <= 0:
            return Poll(ask, True, 0.0)
        wait = self.asking.at - now
        if clock_dead:
            # Not asking while it is gone, so the asking time does not move on: past
            # it, a wait of zero would spin the loop until the clock came back.
            wait = self.CLOCK_GONE_POLL if wait <= 0 else min(wait, self.CLOCK_GONE_POLL)
        if remaining is not None:
            wait = min(wait, remaining)
        return Poll(ask, False, max(wait, 0.0))
