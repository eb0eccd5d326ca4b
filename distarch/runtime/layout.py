"""What every host knows of the whole deployment: who runs what, and the cycle settings.

A :class:`Layout` is pure data, built from a deployment file (or by hand in
tests); each host process builds the same one, and with it knows whom to wait
for in every phase.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

from distarch.engine import ActMode, MaximaMode
from distarch.errors import ConfigError

__all__ = ["CycleMode", "CycleSettings", "DeviceSet", "Layout"]


class CycleMode(enum.StrEnum):
    """How cycles are paced."""

    LOCKSTEP = "lockstep"
    """Each phase waits for every party; simulated time advances a fixed step."""
    REALTIME = "realtime"
    """A fixed wall-clock period; a party that misses a phase deadline is left out."""


@dataclass(frozen=True)
class CycleSettings:
    """Pacing and limits of the cycle."""

    mode: CycleMode = CycleMode.LOCKSTEP
    step: float = 0.1
    """Simulated seconds per cycle (lockstep), and the world's step in both modes."""
    period: float = 0.1
    """Wall-clock seconds per cycle (realtime)."""
    deadline: float = 0.5
    """Realtime: fraction of the period a phase may wait for its parties."""
    phase_timeout: float = 5.0
    """Lockstep: seconds a phase waits before the run fails naming the silent hosts."""
    startup_timeout: float = 60.0
    """Seconds to wait for every host to be ready before cycle 0."""
    max_cycles: int | None = 5000
    """Stop after this many cycles (``None``: no limit)."""
    until_goals_met: bool = True
    """Stop once every user goal is met."""
    max_missed: int = 3
    """Realtime: consecutive cycles a host may miss before it is declared gone
    (in lockstep one phase timeout suffices)."""
    command_max_age: float | None = None
    """Realtime: an actuator with no applied command for this long goes to its safe
    state (default: two periods). Lockstep simulations pause time while they wait,
    so there is no watchdog there."""
    act: ActMode = ActMode.AFTER_AWARD
    """When behaviors act: after the award (the paper's order: requests, awards,
    commands), or with their requests (``with_requests``: commands are offered with
    the requests and the actuator's host applies the winner's at once, so a cycle
    takes no awards and no commands messages)."""
    manual: bool = False
    """The clock waits for a test's permission before each cycle (the pytest harness);
    other hosts then wait for ticks without a timeout."""


class DeviceSet(Protocol):
    """The devices one host drives (a simulated world, stub devices, a real robot).

    The runtime reads every device at the start of a cycle, applies the cycle's
    owner command per guarded mutex, and advances time.

    Optional, for a real robot's drivers (``distarch.ros2.devices``), called by
    ``distarch host`` (:func:`distarch.hosts.process.run_host`) when present:
    ``async wait_ready()`` before the host joins the run (its first readings),
    ``report(cycle_report)`` after each cycle on the clock host, and ``close()`` on
    every way out of the host (where a robot publishes its safe state).
    """

    def readings(self) -> dict[str, object]:
        """Every device's reading now, by device name."""
        ...

    def apply(self, mutex: str, payload: object) -> None:
        """Send the owner's command to the actuator that ``mutex`` guards."""
        ...

    def idle(self, mutex: str) -> None:
        """No command for ``mutex`` this cycle."""
        ...

    def step(self, dt: float) -> None:
        """Advance the devices by ``dt`` seconds."""
        ...


@dataclass(frozen=True)
class Layout:
    """The deployment's hosts and roles, the same in every process."""

    deployment: str
    hosts: tuple[str, ...]
    behavior_hosts: tuple[str, ...]
    mutex_hosts: Mapping[str, tuple[str, ...]]
    """Host -> the mutexes whose auctions it runs."""
    device_hosts: Mapping[str, tuple[str, ...]]
    """Host -> the mutexes whose actuators it drives (and so gates)."""
    clock: str
    maxima: MaximaMode = MaximaMode.GLOBAL
    cycle: CycleSettings = field(default_factory=CycleSettings)

    def __post_init__(self) -> None:
        if len(set(self.hosts)) != len(self.hosts):
            raise ConfigError(f"host names must be unique: {list(self.hosts)}")
        if self.clock not in self.hosts:
            raise ConfigError(f"clock host {self.clock!r} is not among the hosts")
        seen: dict[str, str] = {}
        for h, ms in self.mutex_hosts.items():
            for m in ms:
                if m in seen:
                    raise ConfigError(f"mutex {m!r} is on two hosts: {seen[m]!r} and {h!r}")
                seen[m] = h
        for h, ms in self.device_hosts.items():
            for m in ms:
                if m not in seen:
                    raise ConfigError(
                        f"host {h!r} drives the actuator of mutex {m!r}, but no"
                        " host runs that mutex"
                    )

    @property
    def mutexes(self) -> dict[str, str]:
        """Mutex -> the host that runs its auction."""
        return {m: h for h, ms in self.mutex_hosts.items() for m in ms}

    @property
    def guards(self) -> dict[str, str]:
        """Mutex -> the host that drives its actuator."""
        return {m: h for h, ms in self.device_hosts.items() for m in ms}

    def audience(self, host: str) -> frozenset[str]:
        """The hosts ``host`` publishes cycle messages to (who must hear it), from
        the protocol's table of kinds (:func:`~distarch.runtime.protocol.kinds.audience`)."""
        from .protocol.kinds import audience

        return audience(self, host)

    def mutex_hosts_for(self, mutexes: tuple[str, ...]) -> tuple[str, ...]:
        """The hosts running the auctions of ``mutexes``."""
        where = self.mutexes
        return tuple(sorted({where[m] for m in mutexes}))
