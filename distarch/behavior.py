"""Behaviors: the functional part of the architecture (paper section III-B).

Writing a behavior is what users of distarch do most, so it is one small class::

    class GoToDock(Behavior):
        mutexes = ("motor",)
        sensors = ("position2d",)
        denial = CounterSpec()            # let the motor mutex count our denials

        def distances(self, snap):
            pose = snap.reading("position2d", Odometry)
            return {"distance_m": math.hypot(DOCK_X - pose.x, DOCK_Y - pose.y)}

        def act(self, snap, owned):
            if "motor" not in owned:
                return {}
            return {"motor": VelocityCommand(v=0.3, w=0.0)}

Lifecycle, hook by hook (the engine calls them; none of them does I/O):

``setup()``
    once, when the behavior's goal joins the engine.
``initialise(snap)``
    when the behavior starts running: its goal became active (or its parent
    started running). Reset per-episode state here.
``distances(snap)`` and ``counters(snap)``
    every cycle while running, in the requests phase: the state distance to the
    goal state for each variable type the behavior uses (``>= 0``, or ``-1``
    when it cannot estimate one this cycle) and the behavior's own counters.
``activation(distances, counters, maxima)``
    optional; override it to replace the paper's equation with your own. It gets
    the same maxima as everybody and must return a number in [0, 1].
``act(snap, owned)``
    every cycle while running, in the act phase: ``owned`` is the set of mutexes
    whose award this behavior holds this cycle (directly, or delegated by the
    parent whose prerequisite it serves). Return the commands to send, keyed by
    mutex; commands for a mutex you do not own are rejected by the actuator and
    counted. A behavior may do useful work with ``owned`` empty.
    With ``act: with_requests`` (a deployment's cycle setting, or
    ``Engine(act=...)``) it is called in the requests phase instead, with ``owned``
    = the mutexes it would hold if it won every auction it entered; the actuator
    applies the winner's command and drops the others. Same results for a behavior
    whose command for a mutex depends only on the snapshot and on holding that mutex.
``terminate(snap)``
    when the behavior stops running (its goal was met, or its parent stopped).

A behavior that raises in any hook is withdrawn for that cycle; the error is
counted and logged and the other behaviors go on.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from .activation import Counter, CounterSpec, compute_activation
from .errors import ConfigError, DistarchError

__all__ = ["AbstractBehavior", "Behavior", "Snapshot"]

T = TypeVar("T")


@dataclass(frozen=True)
class Snapshot:
    """The sensor readings of one cycle, taken at its start, and the mode's time.

    Every decision of cycle ``n`` is made on the snapshot of cycle ``n``.
    """

    cycle: int
    t: float
    readings: Mapping[str, object] = field(default_factory=dict)

    def reading(self, device: str, kind: type[T]) -> T:
        """The reading of ``device``, checked to be a ``kind``.

        Raises :class:`~distarch.errors.DistarchError` naming the device when it is
        missing or of another type, so a behavior fails with a clear message.
        """
        try:
            value = self.readings[device]
        except KeyError:
            have = ", ".join(sorted(self.readings)) or "none"
            raise DistarchError(
                f"no reading from device {device!r} in cycle {self.cycle} (have: {have});"
                " list it in the behavior's sensors and check the deployment's devices"
            ) from None
        if not isinstance(value, kind):
            raise DistarchError(
                f"device {device!r} gave a {type(value).__name__}, expected {kind.__name__}"
            )
        return value

    def get(self, device: str) -> object | None:
        """The reading of ``device``, or ``None``."""
        return self.readings.get(device)


_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


def _snake(name: str) -> str:
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


def check_name(kind: str, name: str) -> str:
    """Names travel in Zenoh keys and records: keep them to ``[A-Za-z0-9_.-]``."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError(
            f"{kind} name {name!r} is not valid: use letters, digits, '_', '-' and '.'"
        )
    return name


class Behavior:
    """Base class of every behavior. Subclass it and override :meth:`act`.

    Class attributes (or instance attributes set in ``__init__``):

    ``mutexes``: the mutexes the behavior competes for (``()`` for none).
    ``sensors``: the devices whose readings it reads (the runtime ships only those).
    ``denial``: a :class:`CounterSpec` to have each mutex count this behavior's
    consecutive denials as a counter in its activation, or ``None``.
    """

    mutexes: tuple[str, ...] = ()
    sensors: tuple[str, ...] = ()
    denial: CounterSpec | None = None

    def __init__(self, name: str | None = None) -> None:
        self.name = check_name("behavior", name or _snake(type(self).__name__))

    # -- lifecycle hooks -------------------------------------------------------------
    def setup(self) -> None:
        """Once, when the behavior joins an engine."""

    def initialise(self, snap: Snapshot) -> None:
        """When the behavior starts running."""

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        """State distance to the goal state per variable type (-1: cannot estimate)."""
        return {}

    def counters(self, snap: Snapshot) -> Mapping[str, Counter]:
        """The behavior's own state counters (the denial counter is the mutex's)."""
        return {}

    def activation(
        self,
        distances: Mapping[str, float],
        counters: Mapping[str, Counter],
        maxima: Mapping[str, float],
    ) -> float:
        """The activation level; by default the paper's eq. (6). Override to customise."""
        return compute_activation(distances, counters, maxima).activation

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        """The functional step: commands to send, keyed by mutex."""
        raise NotImplementedError(f"{type(self).__name__} must implement act()")

    def terminate(self, snap: Snapshot) -> None:
        """When the behavior stops running."""

    # -- introspection ---------------------------------------------------------------
    @property
    def custom_activation(self) -> bool:
        """Whether this behavior overrides :meth:`activation`."""
        return type(self).activation is not Behavior.activation

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} mutexes={list(self.mutexes)}>"


class AbstractBehavior(Behavior):
    """A behavior that only activates other goals (its prerequisites and
    co-requisites) and needs no mutex (paper section III-B)."""

    mutexes: tuple[str, ...] = ()

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        return {}
