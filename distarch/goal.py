"""A goal and a discovery rule: what a deployment's goal trees are made of (paper III-A).

A :class:`Goal` links a condition over the world to the behavior that can make it
hold, with its prerequisite and co-requisite goals; a :class:`DiscoveryRule` adds
user goals found in the environment. :class:`GoalEvent` and :class:`BehaviorFault`
are what a goal set reports about them, cycle by cycle. How a goal set runs them is
:mod:`distarch.goals`, which re-exports every name of this module.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from .behavior import Behavior, Snapshot, check_name
from .errors import ConfigError

__all__ = ["BehaviorFault", "DiscoveryRule", "Goal", "GoalEvent", "GoalEventKind"]


class GoalEventKind(enum.StrEnum):
    """What happened to a goal."""

    ADDED = "added"
    """The goal joined (from the deployment, a discovery rule or a person); it takes
    part from the cycle after a discovery or from its named join cycle."""
    ACTIVE = "active"
    """The goal became unmet and relevant: its behavior runs."""
    MET = "met"
    """The goal's condition holds."""
    REMOVED = "removed"
    """The goal was taken away by a person."""


@dataclass(frozen=True)
class GoalEvent:
    """A change of a goal's state, for records and timelines."""

    cycle: int
    t: float
    goal: str
    event: GoalEventKind


@dataclass(frozen=True)
class BehaviorFault:
    """A behavior (or goal) whose hook raised or returned a bad value; it was
    withdrawn for the cycle."""

    cycle: int
    behavior: str
    hook: str
    error: str


class Goal:
    """A condition over the world, linked to the behavior that can make it hold.

    ``condition(snap)`` says whether the goal is met (``None``: never met, a
    standing goal). Subclasses may override :meth:`is_met` instead. ``latch=True``
    keeps the goal met once it has been met (a target visited stays visited).
    """

    def __init__(
        self,
        name: str,
        behavior: Behavior,
        condition: Callable[[Snapshot], bool] | None = None,
        *,
        prerequisites: Sequence[Goal] = (),
        corequisites: Sequence[Goal] = (),
        latch: bool = False,
    ) -> None:
        self.name = check_name("goal", name)
        if not isinstance(behavior, Behavior):
            raise ConfigError(
                f"goal {name!r} needs a behavior (a distarch.Behavior), got {behavior!r}"
            )
        self.behavior = behavior
        self.condition = condition
        self.prerequisites = tuple(prerequisites)
        self.corequisites = tuple(corequisites)
        self.latch = latch

    def is_met(self, snap: Snapshot) -> bool:
        """Whether the goal's condition holds on this cycle's snapshot."""
        return False if self.condition is None else bool(self.condition(snap))

    def walk(self) -> Iterable[Goal]:
        """This goal and every goal under it, depth first (each once)."""
        seen: set[int] = set()
        stack: list[Goal] = [self]
        while stack:
            g = stack.pop()
            if id(g) in seen:
                continue
            seen.add(id(g))
            yield g
            stack.extend(reversed(g.prerequisites + g.corequisites))

    def names(self) -> Iterable[tuple[str, str, Goal | Behavior]]:
        """``(kind, name, object)`` for every goal (kind ``goal``) and its behavior
        (``behavior``) in this tree, depth first: the two namespaces a goal set keeps."""
        for g in self.walk():
            yield "goal", g.name, g
            yield "behavior", g.behavior.name, g.behavior

    def __repr__(self) -> str:
        return f"<Goal {self.name!r} -> {self.behavior.name!r}>"


class DiscoveryRule:
    """Watches the sensors and adds user goals found in the environment.

    Override :meth:`discover`; return the goals found in this snapshot. A goal is
    added once: a goal whose name is already known (active or met) is ignored, so
    name discovered goals after the object they are for.
    """

    sensors: tuple[str, ...] = ()

    def __init__(self, name: str) -> None:
        self.name = check_name("discovery rule", name)

    def discover(self, snap: Snapshot) -> Iterable[Goal]:
        """Goals found in ``snap``."""
        raise NotImplementedError(f"{type(self).__name__} must implement discover()")
