"""A toy robot: a unicycle in an empty plane, as a device set of distarch.

A device set is any object with ``readings()``, ``apply(mutex, payload)``,
``idle(mutex)`` and ``step(dt)`` (``distarch.runtime.layout.DeviceSet``); its factory is
registered under ``[project.entry-points."distarch.devices"]`` and called with the
deployment's ``params``. It may also have ``check(**params)`` (``distarch check`` calls
it instead of building the robot), and the device set may have ``wait_ready()``
(async), ``report(cycle_report)`` and ``close()``, which ``distarch host`` calls before
the run, each cycle on the clock, and on every way out.

Readings and commands are distarch's own value types (``distarch.devices``): they
travel between hosts as they are. A robot with value types of its own registers them
with ``distarch.runtime.codec.register`` when its module is imported.
"""

from __future__ import annotations

import math

from distarch.devices import LaserScan, Odometry, VelocityCommand
from distarch.errors import ConfigError

__all__ = ["TOY", "ToyDevices", "ToyRobot"]


class ToyDevices:
    """The robot: a pose integrated from the motor's velocity command."""

    def __init__(self, x: float, y: float, yaw: float) -> None:
        self.x, self.y, self.yaw = x, y, yaw
        self.v = self.w = 0.0

    def readings(self) -> dict[str, object]:
        # Nothing around: a laser that sees no wall (behaviors that look for walls
        # find none).
        empty = LaserScan(-math.pi / 2, math.pi / 180, 8.0, (8.0,) * 181)
        return {"position2d": Odometry(self.x, self.y, self.yaw, self.v, self.w), "laser": empty}

    def apply(self, mutex: str, payload: object) -> None:
        if mutex != "motor" or not isinstance(payload, VelocityCommand):
            raise TypeError(f"the toy robot has a motor only, not {mutex!r}: {payload!r}")
        self.v, self.w = payload.v, payload.w

    def idle(self, mutex: str) -> None:
        self.v = self.w = 0.0  # no owner: stop

    def step(self, dt: float) -> None:
        self.yaw = math.remainder(self.yaw + self.w * dt, math.tau)
        self.x += self.v * math.cos(self.yaw) * dt
        self.y += self.v * math.sin(self.yaw) * dt


class ToyRobot:
    """The factory: ``devices: {type: toy, params: {x, y, yaw}}``."""

    def __call__(self, *, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> ToyDevices:
        self.check(x=x, y=y, yaw=yaw)
        return ToyDevices(float(x), float(y), float(yaw))

    def check(self, *, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> None:
        for name, value in (("x", x), ("y", y), ("yaw", yaw)):
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value):
                raise ConfigError(f"toy robot: {name} must be a finite number, got {value!r}")


TOY = ToyRobot()
"""The registered factory: an instance, so that ``check`` is called on it (stateless)."""
