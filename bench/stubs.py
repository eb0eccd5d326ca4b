"""Stub devices and behaviors for the runtime benchmarks: no physics, just numbers.

Every actuator ``a`` (one per mutex) has a device ``dev_<a>`` whose reading is a
:class:`StubReading` (a position), and takes :class:`StubCommand` s (a speed):
the position integrates the owner's speed each step. Every :class:`StubSeek`
behavior wants the position of its mutex's device at its own target, so the
behaviors of one mutex keep competing and the award moves between them.

Deployments name these as ``bench.stubs:StubDevices`` and ``bench.stubs:StubSeek``;
the host imports this module when it builds its goals or devices, which registers
the wire types below (readings and commands must be registered to travel).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from distarch.activation import CounterSpec
from distarch.behavior import Behavior, Snapshot
from distarch.runtime.codec import register

__all__ = [
    "STAMP",
    "Stamp",
    "StampedCommand",
    "StampedSeek",
    "StubCommand",
    "StubDevices",
    "StubReading",
    "StubSeek",
    "TimedStubDevices",
    "device_of",
]


@dataclass(frozen=True)
class StubReading:
    """A stub device's reading: where its actuator is (one number)."""

    x: float


@dataclass(frozen=True)
class StubCommand:
    """A stub actuator's command: a speed."""

    v: float


register(StubReading, "bench.StubReading")
register(StubCommand, "bench.StubCommand")


@dataclass(frozen=True)
class Stamp:
    """When the snapshot was taken: ``time.monotonic()`` on the device host."""

    t: float


@dataclass(frozen=True)
class StampedCommand:
    """A speed, with the stamp of the snapshot it was computed from."""

    v: float
    t_snap: float


register(Stamp, "bench.Stamp")
register(StampedCommand, "bench.StampedCommand")

#: The device whose reading is the snapshot's stamp (:class:`TimedStubDevices`).
STAMP = "stamp"


def device_of(mutex: str) -> str:
    """The device that reports the position of ``mutex``'s actuator."""
    return f"dev_{mutex}"


class StubDevices:
    """A :class:`~distarch.runtime.layout.DeviceSet` of one stub actuator per mutex."""

    def __init__(self, mutexes: Sequence[str], extra_sensors: int = 0) -> None:
        self.x = {m: 0.0 for m in mutexes}
        self.v = {m: 0.0 for m in mutexes}
        self.extra = [f"sensor_{i}" for i in range(extra_sensors)]
        self.applied = 0

    def readings(self) -> dict[str, object]:
        out: dict[str, object] = {device_of(m): StubReading(x) for m, x in self.x.items()}
        for i, s in enumerate(self.extra):
            out[s] = StubReading(float(i))
        return out

    def apply(self, mutex: str, payload: object) -> None:
        if mutex in self.v and isinstance(payload, StubCommand):
            self.v[mutex] = payload.v
            self.applied += 1

    def idle(self, mutex: str) -> None:
        if mutex in self.v:
            self.v[mutex] = 0.0

    def step(self, dt: float) -> None:
        for m, v in self.v.items():
            self.x[m] += v * dt


class StubSeek(Behavior):
    """Drive the actuator of ``mutex`` towards ``target``; report the distance left."""

    denial = CounterSpec()

    def __init__(self, name: str, mutex: str, target: float, speed: float = 1.0) -> None:
        super().__init__(name)
        self.mutexes = (mutex,)
        self.sensors = (device_of(mutex),)
        self.mutex = mutex
        self.target = target
        self.speed = speed

    def _x(self, snap: Snapshot) -> float:
        return snap.reading(device_of(self.mutex), StubReading).x

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        return {"distance_m": abs(self.target - self._x(snap))}

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        if self.mutex not in owned:
            return {}
        x = self._x(snap)
        return {self.mutex: StubCommand(self.speed if self.target > x else -self.speed)}


class TimedStubDevices(StubDevices):
    """Stub devices that stamp each snapshot and time each command's application.

    :meth:`readings` adds ``stamp``: ``time.monotonic()`` when the cycle's readings
    are taken (on the clock host, just before its tick); :meth:`apply` of a
    :class:`StampedCommand` notes ``time.monotonic()`` minus the stamp the command
    carries: sensing-to-actuation latency, in one clock (CLOCK_MONOTONIC is the
    machine's, so it holds across processes too). Writes them to ``out`` (JSON) when
    the process exits.
    """

    def __init__(self, mutexes: Sequence[str], out: str, extra_sensors: int = 0) -> None:
        super().__init__(mutexes, extra_sensors)
        self.out = out
        self.latencies: list[float] = []
        self.snapshots = 0
        import atexit

        atexit.register(self._write)

    def readings(self) -> dict[str, object]:
        out = super().readings()
        out[STAMP] = Stamp(time.monotonic())
        self.snapshots += 1
        return out

    def apply(self, mutex: str, payload: object) -> None:
        if isinstance(payload, StampedCommand) and mutex in self.v:
            self.latencies.append(time.monotonic() - payload.t_snap)
            self.v[mutex] = payload.v
            self.applied += 1
            return
        super().apply(mutex, payload)

    def _write(self) -> None:
        doc = {"snapshots": self.snapshots, "latencies_s": self.latencies}
        with open(self.out, "w") as f:
            json.dump(doc, f)


class StampedSeek(StubSeek):
    """:class:`StubSeek` whose commands carry the snapshot's stamp."""

    def __init__(self, name: str, mutex: str, target: float, speed: float = 1.0) -> None:
        super().__init__(name, mutex, target, speed)
        self.sensors = (device_of(mutex), STAMP)

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        if self.mutex not in owned:
            return {}
        x = self._x(snap)
        t = snap.reading(STAMP, Stamp).t
        return {self.mutex: StampedCommand(self.speed if self.target > x else -self.speed, t)}
