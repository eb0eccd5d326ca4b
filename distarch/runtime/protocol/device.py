"""A device host's decisions: which commands it considers, when it refuses a cycle's
commands as stale, and when an actuator goes to its safe state.

The gate itself (only the owner's command of the cycle's award is applied) is the
core's (:func:`distarch.commands.gate`, :func:`~distarch.commands.select_offered`);
this module decides what reaches it. Pure: the time comes in as a number.
"""

from __future__ import annotations

from collections.abc import Container, Iterable, Mapping
from typing import Any, TypeVar

from ..layout import CycleMode, CycleSettings
from ..message_parts import C_MUTEX, C_VIA

__all__ = ["Watchdog", "candidates", "too_late"]

_C = TypeVar("_C", bound=tuple[Any, ...])  # a CommandItem: (mutex, behavior, via, payload)


def too_late(newest_tick: int, cycle: int, is_clock: bool) -> bool:
    """Whether a device host that is not the clock fell behind: a newer tick is here
    (it was frozen, or cut off), so the commands of ``cycle`` are stale and nothing of
    it is applied (its actuators go to their safe state)."""
    return newest_tick > cycle and not is_clock


def candidates(
    batches: Iterable[Iterable[_C]],
    guarded: Container[str],
    winners: Mapping[str, str | None],
    offered: bool,
) -> list[_C]:
    """The command items of the cycle this host considers, in order: those for its own
    actuators; with commands offered with the requests, only the winners' (and those
    sent on a parent's ownership, whose ``via`` names it)."""
    out = []
    for batch in batches:
        for c in batch:
            mutex, via = c[C_MUTEX], c[C_VIA]
            if mutex not in guarded:
                continue  # another device host's actuator
            if offered and via is not None and via != winners.get(mutex):
                continue  # a loser's offer: dropped unread (select_offered would)
            out.append(c)
    return out


class Watchdog:
    """Realtime device hosts: an actuator whose commands stop arriving (no owner, a
    dead behavior host, a stalled cycle) for ``max_age`` seconds goes to its safe
    state, once, until a command is applied again."""

    def __init__(self, max_age: float) -> None:
        self.max_age = max_age
        self.last_applied: dict[str, float] = {}
        self.safe: set[str] = set()

    @classmethod
    def of(cls, settings: CycleSettings) -> Watchdog:
        """The watchdog of a deployment's cycle settings (``command_max_age``, default
        two periods)."""
        return cls(settings.command_max_age or 2 * settings.period)

    @staticmethod
    def runs(settings: CycleSettings) -> bool:
        """Only in realtime: lockstep simulations pause time while they wait."""
        return settings.mode is CycleMode.REALTIME

    @property
    def check_every(self) -> float:
        """Seconds between two looks."""
        return self.max_age / 4

    def applied(self, actuator: str, now: float) -> None:
        """A command was applied to ``actuator``."""
        self.last_applied[actuator] = now
        self.safe.discard(actuator)

    def made_safe(self, actuators: Iterable[str]) -> None:
        """These actuators were sent to their safe state (for another reason)."""
        self.safe.update(actuators)

    def expired(self, now: float, guarded: Iterable[str]) -> list[str]:
        """The actuators to send to their safe state now (marked safe).

        An actuator that never had a command is left as it is: it was never driven.
        """
        out = []
        for m in guarded:
            if m not in self.safe and now - self.last_applied.get(m, now) > self.max_age:
                self.safe.add(m)
                out.append(m)
        return out
