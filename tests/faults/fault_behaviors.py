"""Behaviors and devices that fault tests name in deployment files (``module:attr``).

* ``GatedGoTo`` / ``GatedSweep``: at cycle ``at_cycle`` in hook ``hook`` (``distances``:
  the requests phase; ``act``: the act phase) they touch ``<gate>/<name>.<hook>.<n>``
  and hold there until ``<gate>/release`` exists. A test waits for the marker, then
  kills (or freezes) some host while this one is known to be in that phase. With
  ``at_cycle=-1`` the cycle is read from ``<gate>/arm`` (written by the test when
  it is ready).
* ``PacedCorridor``: the corridor stub whose ``step`` takes ``pace`` seconds (a
  robot's device I/O), so a free-running lockstep clock does not spin; with
  ``fail_at`` its ``step`` raises at that step, with ``fail_when`` once that file
  exists (an uncaught exception in a host).
* ``BrokenGoTo``: a behavior whose constructor fails (the goal builder fails at
  start, in the host process only: ``distarch check`` does not build behaviors).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from distarch.behavior import Snapshot
from distarch.devices import LaserScan
from distarch.examples.corridor import Corridor, GoTo1D, SweepCamera

__all__ = ["BrokenGoTo", "BulkyCorridor", "GatedGoTo", "GatedSweep", "PacedCorridor"]

#: A gate never holds longer than this (a test that forgot to release it).
MAX_HOLD = 60.0


def _hold(gate: str, name: str, hook: str, at_cycle: int, want: str, cycle: int) -> None:
    if not gate or hook != want:
        return
    d = Path(gate)
    if at_cycle < 0:  # armed by the test: the cycle is in <gate>/arm
        try:
            at_cycle = int((d / "arm").read_text())
        except (OSError, ValueError):
            return
    if cycle != at_cycle:
        return
    (d / f"{name}.{hook}.{cycle}").touch()
    release = d / "release"
    end = time.monotonic() + MAX_HOLD
    while not release.exists() and time.monotonic() < end:
        time.sleep(0.005)  # the fault itself: this behavior is stuck in its hook


class GatedGoTo(GoTo1D):
    """A corridor go-to that holds in ``hook`` at cycle ``at_cycle`` (see module)."""

    def __init__(
        self,
        name: str,
        target: float,
        gate: str = "",
        hook: str = "distances",
        at_cycle: int = -1,
        speed: float = 0.5,
    ) -> None:
        super().__init__(name, target, speed)
        self.gate, self.hook, self.at_cycle = gate, hook, at_cycle

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        _hold(self.gate, self.name, self.hook, self.at_cycle, "distances", snap.cycle)
        return super().distances(snap)

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        _hold(self.gate, self.name, self.hook, self.at_cycle, "act", snap.cycle)
        return super().act(snap, owned)


class GatedSweep(SweepCamera):
    """The camera sweep, holding in ``hook`` at cycle ``at_cycle`` (see module)."""

    def __init__(
        self,
        name: str = "sweep_camera",
        gate: str = "",
        hook: str = "distances",
        at_cycle: int = -1,
    ) -> None:
        super().__init__(name)
        self.gate, self.hook, self.at_cycle = gate, hook, at_cycle

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        _hold(self.gate, self.name, self.hook, self.at_cycle, "distances", snap.cycle)
        return super().distances(snap)

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        _hold(self.gate, self.name, self.hook, self.at_cycle, "act", snap.cycle)
        return super().act(snap, owned)


class PacedCorridor(Corridor):
    """The corridor stub; ``step`` takes ``pace`` s and raises at step ``fail_at``."""

    def __init__(self, pace: float = 0.0, fail_at: int = -1, fail_when: str = "") -> None:
        super().__init__()
        self.pace = pace
        self.fail_at = fail_at
        self.fail_when = fail_when
        self.steps = 0

    def step(self, dt: float) -> None:
        if self.steps == self.fail_at or (self.fail_when and Path(self.fail_when).exists()):
            raise RuntimeError(f"motor driver fault at step {self.steps}")
        self.steps += 1
        if self.pace:
            time.sleep(self.pace)  # the device's own I/O time
        super().step(dt)


class BulkyCorridor(Corridor):
    """The corridor stub with a large sensor: a ``laser`` of ``rays`` ranges in every
    reading (``rays=12000``: about 110 kB a tick), as a real robot's scans or images."""

    def __init__(self, rays: int = 12000) -> None:
        super().__init__()
        self.scan = LaserScan(0.0, 1e-4, 8.0, tuple(1.0 + (i % 97) / 97 for i in range(rays)))

    def readings(self) -> dict[str, object]:
        out = super().readings()
        out["laser"] = self.scan
        return out


class BrokenGoTo(GoTo1D):
    """A go-to whose construction fails: its host cannot build its goals."""

    def __init__(self, name: str, target: float) -> None:
        raise ValueError(f"{name}: calibration file missing")
