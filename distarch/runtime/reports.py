"""What a host reports: its parts, each cycle's report (the record's unit), its
statistics and its refusals. Plain values: the record reads them without the host.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from distarch.auction import AuctionResult
from distarch.commands import Command, Rejection
from distarch.goals import BehaviorFault, GoalEvent, GoalSet

from .layout import DeviceSet

__all__ = ["CycleReport", "HostParts", "HostStatistics", "Refusal"]


@dataclass
class HostParts:
    """What one host runs."""

    name: str
    goals: GoalSet | None = None
    auctions: tuple[str, ...] = ()
    devices: DeviceSet | None = None


@dataclass(frozen=True)
class Refusal:
    """Messages that a host refused: how many, why, from whom (the key's host)."""

    host: str
    """The host that refused them."""
    reason: str
    """``sender``, ``role``, ``signature``, ``epoch``, ``future``, ``budget``, ... (see
    :mod:`distarch.runtime.protocol.inbox`) or a decoding error (``msgpack``, ...)."""
    sender: str
    count: int
    detail: str
    """The first one's description."""


@dataclass(frozen=True)
class CycleReport:
    """What the clock host saw of one cycle: the record's unit."""

    cycle: int
    t: float
    readings: Mapping[str, object]
    auctions: Mapping[str, AuctionResult]
    events: tuple[GoalEvent, ...]
    applied: Mapping[str, Command]
    """Commands applied by the clock host's own actuators."""
    applied_elsewhere: Mapping[str, str]
    """Mutex -> behavior whose command another device host applied."""
    rejected: tuple[Rejection, ...]
    faults: tuple[BehaviorFault, ...]
    missed: Mapping[str, tuple[str, ...]]
    """Realtime: phase -> hosts left out of this cycle."""
    tick_wall: float
    """``time.monotonic()`` on the clock host when the tick was sent."""
    members: tuple[str, ...] = ()
    """The hosts taking part in this cycle."""
    joined: tuple[str, ...] = ()
    """Hosts admitted at this cycle's start (restarted, or back after being gone)."""
    gone: tuple[str, ...] = ()
    """Hosts declared gone at the end of the previous cycle (token gone, or silent)."""
    refused: tuple[Refusal, ...] = ()
    """Messages the hosts refused, reported this cycle (each host reports its own)."""

    @property
    def owners(self) -> dict[str, str]:
        """Mutex -> the behavior whose command was applied this cycle."""
        out = dict(self.applied_elsewhere)
        out.update({m: c.behavior for m, c in self.applied.items()})
        return dict(sorted(out.items()))


@dataclass(frozen=True)
class HostStatistics:
    """Counts since the host started (an immutable snapshot)."""

    cycles: int
    rejected_messages: Mapping[str, int]
    stale_messages: int
    missed: Mapping[str, int]
    rejected_commands: int
    faults: int
    safe_states: int = 0
    """Realtime device hosts: actuators sent to their safe state by the watchdog."""
    repeated: int = 0
    """Copies of messages already filed (sent again on someone's request), ignored."""
    resent: int = 0
    """Messages this host sent again because another host asked for them."""
    asked: int = 0
    """Requests this host made for messages that had not come."""
    relabeled: int = 0
    """Messages that came on another key of their sender than their kind's (taken)."""
