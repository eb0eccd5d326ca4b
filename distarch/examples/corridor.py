"""A robot in a one-dimensional corridor: the smallest whole example of the core.

Two user goals, "visit blue" (3 m ahead) and "visit red" (5 m behind), compete for
the motor mutex; a third, "sweep camera", runs at the same time on the camera
mutex because it conflicts with neither. The world is a few lines of arithmetic,
so the example needs no simulator: it shows the engine, the award of each cycle
and why.

Run it with ``distarch demo``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from ..activation import CounterSpec
from ..behavior import Behavior, Snapshot
from ..engine import CycleResult, Engine
from ..goals import Goal
from ..runtime.codec import register

__all__ = ["Corridor", "GoTo1D", "SweepCamera", "at", "run_corridor"]


@dataclass(frozen=True)
class Position:
    """Where the robot is along the corridor (metres)."""

    x: float


@dataclass(frozen=True)
class Speed:
    """A motor command: metres per second along the corridor."""

    v: float


@dataclass(frozen=True)
class Pan:
    """A camera command: pan angle, radians."""

    angle: float


# A robot's own value types travel between hosts once registered with the codec: the
# deployment loader imports this module (the device set ``corridor``) in every host.
for _cls in (Position, Speed, Pan):
    register(_cls)


class GoTo1D(Behavior):
    """Drive to ``target`` along the corridor; competes for the motor."""

    mutexes = ("motor",)
    sensors = ("position",)
    denial = CounterSpec()

    def __init__(self, name: str, target: float, speed: float = 0.5) -> None:
        super().__init__(name)
        self.target = target
        self.speed = speed

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        x = snap.reading("position", Position).x
        return {"distance_m": abs(self.target - x)}

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        if "motor" not in owned:
            return {}
        x = snap.reading("position", Position).x
        return {"motor": Speed(self.speed if self.target > x else -self.speed)}


class SweepCamera(Behavior):
    """Sweep the camera back and forth; the only behavior on the camera mutex."""

    mutexes = ("camera",)

    def __init__(self, name: str = "sweep_camera") -> None:
        super().__init__(name)
        self.angle = 0.0
        self.step = 0.2

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        return {"pan_rad": abs(1.0 - self.angle)}

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        if "camera" not in owned:
            return {}
        if abs(self.angle) >= 1.0:
            self.step = -self.step
        self.angle += self.step
        return {"camera": Pan(self.angle)}


class Corridor:
    """The world: a position, integrated from the motor's speed each step.

    It is also a device set for the distributed runtime (readings, apply, idle,
    step), standing in for a robot's devices in tests and benchmarks.
    """

    def __init__(self, x: float = 0.0, dt: float = 0.5) -> None:
        self.x = x
        self.dt = dt
        self.v = 0.0
        self.pan = 0.0

    def readings(self) -> dict[str, object]:
        return {"position": Position(self.x)}

    def apply(self, mutex: str, payload: object) -> None:
        if mutex == "motor" and isinstance(payload, Speed):
            self.v = payload.v
        elif mutex == "camera" and isinstance(payload, Pan):
            self.pan = payload.angle

    def idle(self, mutex: str) -> None:
        if mutex == "motor":
            self.v = 0.0  # no owner, no motion

    def step(self, dt: float) -> None:
        self.x += self.v * dt

    def snapshot(self, cycle: int) -> Snapshot:
        """The snapshot of ``cycle`` (time = cycle x dt)."""
        return Snapshot(cycle, cycle * self.dt, self.readings())

    def apply_result(self, result: CycleResult) -> None:
        """Apply one cycle's applied commands and advance one step."""
        for mutex in ("motor", "camera"):
            cmd = result.applied.get(mutex)
            if cmd is None:
                self.idle(mutex)
            else:
                self.apply(mutex, cmd.payload)
        self.step(self.dt)


def at(x: float, tolerance: float = 0.25) -> Callable[[Snapshot], bool]:
    """A goal condition: the robot is within ``tolerance`` of ``x``."""

    def met(snap: Snapshot) -> bool:
        return abs(snap.reading("position", Position).x - x) < tolerance

    return met


_visited = at


def run_corridor(max_cycles: int = 200) -> Iterator[CycleResult]:
    """Run the corridor until both targets are visited; yield every cycle's result."""
    goals = [
        Goal("visit_red", GoTo1D("go_to_red", -5.0), _visited(-5.0), latch=True),
        Goal("visit_blue", GoTo1D("go_to_blue", 3.0), _visited(3.0), latch=True),
        Goal("sweep", SweepCamera()),
    ]
    engine = Engine(goals, mutexes=["motor", "camera"])
    world = Corridor()
    for cycle in range(max_cycles):
        result = engine.step(world.snapshot(cycle))
        world.apply_result(result)
        yield result
        if engine.goals.is_met("visit_red") and engine.goals.is_met("visit_blue"):
            return


def main() -> int:
    """Print who won each mutex in each cycle, and the order the goals were met in."""
    met: list[str] = []
    try:
        _print_run(met)
    except BrokenPipeError:  # the output was piped into `head`: stop quietly
        return 0
    print("goals met, in order:", ", ".join(met))
    return 0


def _print_run(met: list[str]) -> None:
    for r in run_corridor():
        motor = r.auctions["motor"]
        acts = ", ".join(f"{b.behavior}={b.activation:.3f}" for b in motor.bids)
        print(
            f"cycle {r.cycle:3d}  t={r.t:5.1f}s  motor -> {motor.winner or '-':12s}"
            f" [{acts}]  camera -> {r.winner('camera') or '-'}"
        )
        met += [e.goal for e in r.events if e.event == "met"]
