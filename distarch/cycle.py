"""The five phases of a cycle and the one order they run in (semantics.md, "One cycle").

A :class:`CycleMachine` is a tiny state machine (one transition table, in the
manner of h2's connection states): the in-process engine steps one through each
cycle, so a phase out of order is a :class:`PhaseError` at the place it happens
instead of a wrong award later. The distributed runtime's hosts do not step one: a
host's phases are the order of ``Host._cycle`` in :mod:`distarch.runtime.host`,
each role's in :mod:`distarch.runtime.roles` (the messages of the table in
:mod:`distarch.runtime.protocol.kinds`), and the maxima
phase costs no message there (every mutex host takes the maxima of all requests).
"""

from __future__ import annotations

import enum

from .errors import DistarchError

__all__ = ["CycleMachine", "Phase", "PhaseError"]


class Phase(enum.Enum):
    """A phase of the cycle, in order."""

    IDLE = "idle"
    """Between cycles."""
    GOALS = "goals"
    """Every active goal evaluates its condition on the cycle's snapshot; discovery."""
    REQUESTS = "requests"
    """Every running behavior computes distances and counters and requests its mutexes."""
    MAXIMA = "maxima"
    """Mutexes share their maxima."""
    AWARD = "award"
    """Each mutex scores its challengers with the shared maxima and awards the highest."""
    ACT = "act"
    """Every behavior runs its functional step; owners' commands reach the actuators."""


_ORDER: tuple[Phase, ...] = tuple(Phase)
"""The phases in the one order (the transition table: each goes to the next, ACT back to
IDLE). Kept as positions, not a dict of members: an Enum member's hash is a Python
call, and the engine steps a machine through each cycle."""
_GOALS, _ACT = _ORDER.index(Phase.GOALS), _ORDER.index(Phase.ACT)


class PhaseError(DistarchError):
    """A phase was entered out of order."""


class CycleMachine:
    """Tracks the phase of the current cycle and refuses any other order."""

    def __init__(self) -> None:
        self.cycle: int | None = None
        self._i = 0  # position of the current phase in _ORDER

    @property
    def phase(self) -> Phase:
        """The current phase."""
        return _ORDER[self._i]

    def begin(self, cycle: int) -> None:
        """Start cycle ``cycle`` (must follow the previous one) in :attr:`Phase.GOALS`."""
        if self._i != 0:
            raise PhaseError(f"cycle {cycle} begun while cycle {self.cycle} is in {self.phase}")
        if self.cycle is not None and cycle <= self.cycle:
            raise PhaseError(f"cycle {cycle} begun after cycle {self.cycle}; cycles must increase")
        self.cycle = cycle
        self._i = _GOALS

    def enter(self, phase: Phase) -> None:
        """Move to ``phase``, which must be the next one."""
        i = self._i + 1
        if i > _ACT or _ORDER[i] is not phase:
            raise PhaseError(
                f"cycle {self.cycle}: cannot go from {self.phase.value} to {phase.value}"
            )
        self._i = i

    def end(self) -> None:
        """Close the cycle; only after :attr:`Phase.ACT`."""
        if self._i != _ACT:
            raise PhaseError(f"cycle {self.cycle} ended in phase {self.phase.value}")
        self._i = 0
