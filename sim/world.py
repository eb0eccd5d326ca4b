"""The robot's world: a headless, deterministic 2D simulator on pymunk.

A :class:`World` holds a walled arena, targets, solid coloured objects, pucks and one
Pioneer-like differential-drive robot with the devices of :mod:`distarch.devices`.
The loop a controller runs against it is::

    world = World.from_file("deploy/worlds/two-targets.yaml")
    while not done:
        readings = world.snapshot()            # {"position2d": Odometry, "laser": ...}
        commands = engine.step(readings)       # {"position2d": VelocityCommand, ...}
        for device, command in commands.items():
            world.apply(device, command)       # held until replaced, as Player's
        world.step(world.dt)                   # fixed step; a multiple of physics.dt

Determinism: a world is a pure function of its config (seed included) and the
sequence of ``apply``/``step`` calls; readings do not consume randomness in a way
that depends on which devices were read (each noisy reading draws from a generator
seeded by ``(seed, device, tick)``), so two runs give the same poses to the bit.

Physics: the robot is a dynamic disc driven through a kinematic control body by a
pivot joint (linear velocity) and a gear joint (turn rate), as in pymunk's
``examples/tank.py``. The joints' forces are limited (like tyre grip), while wall
contacts are not, so a wall always wins: the robot stops at it and never passes.
The bodies and joints themselves are built in :mod:`sim.bodies`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
import pymunk

from distarch.devices import (
    BLOBFINDER,
    CAMERA,
    COMMAND_TYPES,
    DEVICES,
    GRIPPER,
    LASER,
    POSITION2D,
    ActuatorCommand,
    Blob,
    Blobs,
    GripperCommand,
    GripperState,
    LaserScan,
    Odometry,
    PanTilt,
    PanTiltCommand,
    Reading,
    VelocityCommand,
)
from sim.bodies import SIGHT_FILTER, PuckBody, add_obstacles, add_puck, add_robot, hold, release
from sim.config import (
    WorldConfig,
    WorldConfigError,
    check_world,
    load_world_config,
)
from sim.geometry import wrap_angle
from sim.laser import SpaceLaser, VectorLaser, ray_angles

__all__ = ["Pose", "TrailPoint", "World"]


class Pose(NamedTuple):
    """A planar pose: position (m) and heading (rad, in (-pi, pi])."""

    x: float
    y: float
    yaw: float


class TrailPoint(NamedTuple):
    """One point of the robot's recorded path: time (s) and pose."""

    t: float
    x: float
    y: float
    yaw: float


def _ramp(current: float, target: float, max_delta: float) -> float:
    """``current`` moved toward ``target`` by at most ``max_delta``."""
    if target > current + max_delta:
        return current + max_delta
    if target < current - max_delta:
        return current - max_delta
    return target


class World:
    """A simulated world built from a :class:`~sim.config.WorldConfig`.

    Attributes:
        config: the world's (frozen) configuration.
        dt: the fixed time step of :meth:`step`, s (``config.physics.dt``).
    """

    def __init__(self, config: WorldConfig) -> None:
        """Build the world.

        Raises:
            WorldConfigError: ``config`` fails :func:`sim.config.check_world`.
        """
        issues = check_world(config)
        if issues:
            raise WorldConfigError(issues, config.name or "<world>")
        self.config = config
        self.dt: float = config.physics.dt
        self._h = config.physics.dt / config.physics.substeps  # pymunk's step
        self._tick = 0

        space = pymunk.Space()
        space.gravity = (0.0, 0.0)  # seen from above
        space.iterations = config.physics.iterations
        # Pymunk's defaults suit pixels; in metres its 0.1 slop would let the robot
        # sink 10 cm into a wall.
        space.collision_slop = 0.001
        self._space = space

        polys, self._object_shapes, circles = add_obstacles(space, config)
        r = config.robot
        self._robot_cfg = r
        self._body, self._control = add_robot(space, r)
        self._max_v = r.max_speed
        self._max_w = math.radians(r.max_turn_rate_deg)
        self._acc_v = r.max_accel
        self._acc_w = math.radians(r.max_turn_accel_deg)
        self._cmd = VelocityCommand(0.0, 0.0)
        self._v = 0.0  # the motor controller's ramped set point
        self._w = 0.0
        self._pucks: dict[str, PuckBody] = {p.name: add_puck(space, p) for p in config.pucks}

        cam = config.sensors.camera
        self._pan_limit = math.radians(cam.pan_limit_deg)
        self._tilt_limit = math.radians(cam.tilt_limit_deg)
        self._pan_rate = math.radians(cam.pan_rate_deg)
        self._tilt_rate = math.radians(cam.tilt_rate_deg)
        self._half_fov = math.radians(cam.fov_deg) / 2
        self._pan = 0.0
        self._tilt = 0.0
        self._pan_cmd = PanTiltCommand(0.0, 0.0)

        self._closed = False
        self._held: str | None = None
        self._hold_joints: tuple[pymunk.Constraint, ...] = ()
        self._grip_cmd = GripperCommand(close=False)

        las = config.sensors.laser
        self._angles = ray_angles(las.rays, math.radians(las.fov_deg))
        self._laser_inc = math.radians(las.fov_deg) / (las.rays - 1)
        self._space_laser = SpaceLaser(space, SIGHT_FILTER)
        self._vector_laser = VectorLaser(polys, circles)

        self._cache: dict[str, Reading] = {}
        self._trail: list[TrailPoint] = [TrailPoint(0.0, *self.pose)]
        self._visits: dict[str, float] = {}
        self._note_visits()

    @classmethod
    def from_file(cls, path: str | Path) -> World:
        """Load, validate and build the world described by the YAML file at ``path``.

        Raises:
            WorldConfigError: the file is not a valid world (each problem with its line).
        """
        return cls(load_world_config(path))

    # ------------------------------------------------------------------ state

    @property
    def t(self) -> float:
        """Simulated time, s (``tick * dt``, so it does not drift with additions)."""
        return self._tick * self.dt

    @property
    def tick(self) -> int:
        """The number of physics steps of ``dt`` taken so far."""
        return self._tick

    @property
    def pose(self) -> Pose:
        """The robot's true pose."""
        p = self._body.position
        return Pose(p.x, p.y, wrap_angle(self._body.angle))

    @property
    def trail(self) -> list[TrailPoint]:
        """The robot's path so far: one point at t = 0 and one after every ``dt`` (a copy)."""
        return list(self._trail)

    @property
    def visits(self) -> dict[str, float]:
        """Target name -> the time it was first visited (robot centre within its radius)."""
        return dict(self._visits)

    def puck_position(self, name: str) -> tuple[float, float]:
        """Where puck ``name`` is now."""
        p = self._pucks[name].body.position
        return (p.x, p.y)

    def teleport(self, x: float, y: float, yaw: float) -> None:
        """Put the robot at a pose, at rest (for tests and benchmarks; a held puck goes along)."""
        held = None
        if self._held is not None:
            pb = self._pucks[self._held].body
            held = (pb, self._body.world_to_local(pb.position), pb.angle - self._body.angle)
        for body in (self._body, self._control):
            body.position = (x, y)
            body.angle = yaw
            body.velocity = (0.0, 0.0)
            body.angular_velocity = 0.0
        if held is not None:
            pb, local, dangle = held
            pb.position = self._body.local_to_world(local)
            pb.angle = yaw + dangle
            pb.velocity = (0.0, 0.0)
            pb.angular_velocity = 0.0
        self._v = self._w = 0.0
        self._cache.clear()

    # ------------------------------------------------------------------ commands

    def apply(self, device: str, command: ActuatorCommand) -> None:
        """Send ``command`` to actuator ``device``; it acts from the next :meth:`step` on
        and holds until replaced.

        Raises:
            KeyError: ``device`` is not an actuator.
            TypeError: ``command`` is not a command for ``device``.
        """
        if device not in COMMAND_TYPES:
            raise KeyError(f"{device!r} is not an actuator")
        if not isinstance(command, COMMAND_TYPES[device]):
            raise TypeError(
                f"{device} takes a {COMMAND_TYPES[device].__name__}, not a {type(command).__name__}"
            )
        if isinstance(command, VelocityCommand):
            if not (math.isfinite(command.v) and math.isfinite(command.w)):
                raise ValueError(f"velocity command not finite: {command}")
            self._cmd = command
        elif isinstance(command, PanTiltCommand):
            if not (math.isfinite(command.pan) and math.isfinite(command.tilt)):
                raise ValueError(f"pan/tilt command not finite: {command}")
            self._pan_cmd = command
        elif isinstance(command, GripperCommand):
            self._grip_cmd = command

    # ------------------------------------------------------------------ stepping

    def step(self, dt: float | None = None) -> None:
        """Advance the world by ``dt`` seconds (default :attr:`dt`).

        ``dt`` must be a whole multiple of ``config.physics.dt``: the world only ever
        takes fixed steps, so that the trajectory does not depend on how a controller
        slices time.

        Raises:
            ValueError: ``dt`` is not a positive multiple of the physics step.
        """
        n = 1 if dt is None else round(dt / self.dt)
        if n < 1 or (dt is not None and abs(n * self.dt - dt) > 1e-9 * max(1.0, dt)):
            raise ValueError(
                f"step {dt} s is not a positive multiple of the physics step {self.dt} s"
            )
        for _ in range(n):
            self._step_once()

    def _step_once(self) -> None:
        self._update_gripper()
        tv = max(-self._max_v, min(self._max_v, self._cmd.v))
        tw = max(-self._max_w, min(self._max_w, self._cmd.w))
        tp = max(-self._pan_limit, min(self._pan_limit, self._pan_cmd.pan))
        tt = max(-self._tilt_limit, min(self._tilt_limit, self._pan_cmd.tilt))
        h = self._h
        for _ in range(self.config.physics.substeps):
            self._v = _ramp(self._v, tv, self._acc_v * h)
            self._w = _ramp(self._w, tw, self._acc_w * h)
            heading = self._body.angle
            # The control body sits on the robot (so numbers stay small) and moves as
            # the wheels want the robot to; the joints drag the robot after it.
            self._control.position = self._body.position
            self._control.angle = heading
            self._control.velocity = (self._v * math.cos(heading), self._v * math.sin(heading))
            self._control.angular_velocity = self._w
            self._pan = _ramp(self._pan, tp, self._pan_rate * h)
            self._tilt = _ramp(self._tilt, tt, self._tilt_rate * h)
            self._space.step(h)
        self._tick += 1
        self._cache.clear()
        self._trail.append(TrailPoint(self.t, *self.pose))
        self._note_visits()

    def _note_visits(self) -> None:
        p = self._body.position
        for target in self.config.targets:
            if (
                target.name not in self._visits
                and math.hypot(p.x - target.x, p.y - target.y) <= target.radius
            ):
                self._visits[target.name] = self.t

    def _update_gripper(self) -> None:
        want = self._grip_cmd.close
        if want and not self._closed:
            self._closed = True
            name = self._puck_between_paddles()
            if name is not None:
                self._hold(name)
        elif not want and self._closed:
            self._closed = False
            self._release()

    def _puck_between_paddles(self) -> str | None:
        g = self._robot_cfg.gripper
        x, y, yaw = self.pose
        c, s = math.cos(yaw), math.sin(yaw)
        best: tuple[float, str] | None = None
        for name, pb in self._pucks.items():
            dx, dy = pb.body.position.x - x, pb.body.position.y - y
            fwd, side = c * dx + s * dy, -s * dx + c * dy
            if (
                0.0 < fwd <= self._robot_cfg.radius + g.reach
                and abs(side) <= g.half_width
                and (best is None or fwd < best[0])
            ):
                best = (fwd, name)
        return None if best is None else best[1]

    def _hold(self, name: str) -> None:
        self._hold_joints = hold(self._space, self._body, self._pucks[name])
        self._held = name

    def _release(self) -> None:
        if self._held is None:
            return
        release(self._space, self._hold_joints, self._pucks[self._held])
        self._hold_joints = ()
        self._held = None

    # ------------------------------------------------------------------ readings

    def read(self, device: str) -> Reading:
        """The current reading of ``device`` (the same value until the next :meth:`step`).

        Raises:
            KeyError: unknown device.
        """
        cached = self._cache.get(device)
        if cached is not None:
            return cached
        if device == POSITION2D:
            reading: Reading = self._read_odometry()
        elif device == LASER:
            reading = self._read_laser()
        elif device == CAMERA:
            reading = PanTilt(self._pan, self._tilt)
        elif device == BLOBFINDER:
            reading = self._read_blobs()
        elif device == GRIPPER:
            reading = GripperState(self._closed, self._held)
        else:
            raise KeyError(f"unknown device {device!r} (devices: {', '.join(DEVICES)})")
        self._cache[device] = reading
        return reading

    def snapshot(self) -> dict[str, Reading]:
        """Every device's current reading, keyed by device name (in :data:`DEVICES` order)."""
        return {d: self.read(d) for d in DEVICES}

    def _rng(self, device: str) -> np.random.Generator:
        # Seeded by (seed, device, tick): a reading's noise does not depend on which
        # other devices were read, nor in which order.
        return np.random.default_rng([self.config.seed, DEVICES.index(device), self._tick])

    def _read_odometry(self) -> Odometry:
        x, y, yaw = self.pose
        heading = self._body.angle
        vel = self._body.velocity
        v = vel.x * math.cos(heading) + vel.y * math.sin(heading)
        w = self._body.angular_velocity
        odo = self.config.sensors.odometry
        if odo.xy_noise_std > 0 or odo.yaw_noise_std_deg > 0:
            nx, ny, nyaw = self._rng(POSITION2D).standard_normal(3).tolist()
            x += odo.xy_noise_std * nx
            y += odo.xy_noise_std * ny
            yaw = wrap_angle(yaw + math.radians(odo.yaw_noise_std_deg) * nyaw)
        return Odometry(x, y, yaw, v, w)

    def laser_ranges(
        self, x: float, y: float, yaw: float, method: Literal["vector", "space"] = "vector"
    ) -> list[float]:
        """Noise-free laser ranges from an arbitrary pose, by either implementation
        (:mod:`sim.laser`); for tests and benchmarks."""
        rmax = self.config.sensors.laser.range_max
        impl = self._vector_laser if method == "vector" else self._space_laser
        return impl.scan(x, y, yaw, self._angles, rmax).tolist()  # type: ignore[no-any-return]

    def _read_laser(self) -> LaserScan:
        las = self.config.sensors.laser
        x, y, yaw = self.pose
        ranges = self._vector_laser.scan(x, y, yaw, self._angles, las.range_max)
        if las.noise_std > 0:
            noisy = ranges + las.noise_std * self._rng(LASER).standard_normal(len(ranges))
            # A ray with no return stays at range_max, as a real scanner reports it.
            ranges = np.where(
                ranges < las.range_max, np.clip(noisy, 0.0, las.range_max), las.range_max
            )
        return LaserScan(
            float(self._angles[0]), self._laser_inc, las.range_max, tuple(ranges.tolist())
        )

    def _blob_candidates(self) -> Sequence[tuple[str, str, float, float, float]]:
        out = [(o.name, o.color, o.x, o.y, o.radius) for o in self.config.objects]
        out.extend((t.name, t.color, t.x, t.y, t.radius) for t in self.config.targets if t.visible)
        for name, pb in self._pucks.items():
            if name == self._held:
                continue  # the gripper reports it; the paddles hide it from the camera
            p = pb.body.position
            out.append((name, pb.color, p.x, p.y, pb.radius))
        return out

    def _read_blobs(self) -> Blobs:
        cam = self.config.sensors.camera
        x, y, yaw = self.pose
        heading = yaw + self._pan
        found: list[Blob] = []
        for name, color, ox, oy, radius in self._blob_candidates():
            dist = math.hypot(ox - x, oy - y)
            if dist > cam.blob_range or dist == 0.0:
                continue
            world_bearing = math.atan2(oy - y, ox - x)
            if abs(wrap_angle(world_bearing - heading)) > self._half_fov:
                continue
            # Line of sight to the object's centre: anything solid on the way hides it,
            # except the object itself (a solid object is first hit on its own surface).
            hit = self._space.segment_query_first((x, y), (ox, oy), 0.0, SIGHT_FILTER)
            if hit is not None and hit.shape is not self._object_shapes.get(name):
                continue
            found.append(
                Blob(
                    color,
                    wrap_angle(world_bearing - yaw),
                    dist,
                    2.0 * math.asin(min(1.0, radius / dist)),
                    name,
                )
            )
        if found and (cam.bearing_noise_std_deg > 0 or cam.range_noise_std > 0):
            noise = self._rng(BLOBFINDER).standard_normal((len(found), 2)).tolist()
            sb = math.radians(cam.bearing_noise_std_deg)
            found = [
                Blob(
                    b.color,
                    wrap_angle(b.bearing + sb * nb),
                    max(0.0, b.range + cam.range_noise_std * nr),
                    b.size,
                    b.object_id,
                )
                for b, (nb, nr) in zip(found, noise, strict=True)
            ]
        found.sort(key=lambda b: (b.range, b.object_id))
        return Blobs(tuple(found))
