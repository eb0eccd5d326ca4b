"""The world file: a YAML description of an arena, validated by pydantic.

A world file looks like this (every key but ``arena`` and ``robot`` is optional)::

    name: two-targets
    seed: 1
    arena: {width: 10, height: 8, wall_thickness: 0.1}
    walls:                      # straight interior walls
      - {from: [3, 2.5], to: [3, 5.8], thickness: 0.1}
    boxes:                      # rectangular blocks
      - {center: [8, 6.5], size: [0.8, 0.8], angle_deg: 0}
    targets:                    # discs on the floor: no collision, not seen by the laser
      - {name: blue, color: blue, x: 5, y: 6, radius: 0.5}
    objects:                    # solid coloured cylinders: block the robot and the laser
      - {name: green, color: green, x: 4, y: 4.5, radius: 0.2}
    pucks:                      # small pushable discs the gripper can hold
      - {name: p1, x: 2, y: 2}
    robot: {x: 1, y: 4, yaw_deg: 0}
    sensors:
      laser: {rays: 181, fov_deg: 180, range_max: 8, noise_std: 0}
      camera: {fov_deg: 60, blob_range: 5, pan_limit_deg: 90, pan_rate_deg: 90}
    physics: {dt: 0.05, substeps: 5}

Angles in the file are in degrees (keys end in ``_deg``); the device values the
world produces are in radians, as Player's.

:func:`load_world_config` reports every problem with the file name and the line of the
offending key, e.g. ``world.yaml:12: walls[3]: wall of zero length``. Type errors and
unknown keys come from pydantic; the checks of the layout (walls of zero length,
targets inside walls, a robot that starts inside a wall, things outside the arena,
duplicate names) come from :func:`check_world` (in :mod:`sim.world_checks`, as do the
two ``MAX_`` bounds named below; all re-exported here).

Every number has a range (``Field(ge=..., le=...)`` below; NaN and infinities are
refused), and the counts of things are bounded, so that a valid world takes bounded
memory and time per step: at most 500 walls, 500 boxes, 200 targets, 200 objects,
100 pucks; a laser of 2-4096 rays whose scan tests at most
:data:`MAX_LASER_TESTS` ray-edge and ray-disc pairs; a physics step ``dt`` of
0.1 ms to 1 s in 1-100 substeps of 1-100 solver iterations; sizes and ranges up to
1000 m. (A deployment also refuses a cycle step of more than
:data:`MAX_STEPS_PER_CYCLE` physics steps: ``sim.plugin``.)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from distarch.yamlfile import (
    ConfigIssue,
    FileConfigError,
    Loc,
    line_of,
    parse_yaml_model,
    read_text_file,
)
from sim.geometry import (
    Polygon,
    box_polygon,
    wall_polygon,
)
from sim.world_checks import (
    MAX_LASER_TESTS,
    MAX_STEPS_PER_CYCLE,
    check_cycle_step,
    check_world,
    laser_tests,
)

__all__ = [
    "MAX_LASER_TESTS",
    "MAX_STEPS_PER_CYCLE",
    "Arena",
    "Box",
    "CameraSettings",
    "ConfigIssue",
    "GripperSettings",
    "LaserSettings",
    "Loc",
    "OdometrySettings",
    "Physics",
    "Puck",
    "Robot",
    "Sensors",
    "SolidObject",
    "Target",
    "Wall",
    "WorldConfig",
    "WorldConfigError",
    "check_cycle_step",
    "check_world",
    "laser_tests",
    "load_world_config",
    "parse_world_config",
]

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Name = Annotated[str, Field(min_length=1, max_length=100)]
Coordinate = Annotated[float, Field(ge=-1e4, le=1e4)]
"""A position (m); :func:`check_world` keeps everything inside the arena."""
Vec = tuple[Coordinate, Coordinate]
Length = Annotated[float, Field(gt=0, le=1000)]
"""A size or range (m)."""
Small = Annotated[float, Field(gt=0, le=10)]
"""A thickness, a radius, a reach (m)."""
Angle = Annotated[float, Field(ge=-3600, le=3600)]
"""An angle (degrees)."""
Rate = Annotated[float, Field(gt=0, le=36000)]
"""An angular rate or acceleration (degrees/s, degrees/s^2)."""
Mass = Annotated[float, Field(gt=0, le=10000)]
"""A mass (kg)."""
Noise = Annotated[float, Field(ge=0, le=100)]
"""A noise's standard deviation (m, or degrees)."""


class _Model(BaseModel):
    # Unknown keys are errors (a typo must not silently fall back to a default), and
    # a config is a value: frozen, so a World can keep it without copying.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Arena(_Model):
    """The rectangle ``[0, width] x [0, height]`` (m), closed by four walls outside it."""

    width: Length
    height: Length
    wall_thickness: Small = 0.1


class Wall(_Model):
    """A straight interior wall from ``from`` to ``to`` (m), ``thickness`` wide (m), centred
    on the line."""

    model_config = ConfigDict(
        extra="forbid",
        frozen=True,
        validate_by_name=True,
        validate_by_alias=True,
        allow_inf_nan=False,
    )

    start: Vec = Field(alias="from")
    end: Vec = Field(alias="to")
    thickness: Small = 0.1

    def polygon(self) -> Polygon:
        """The wall's rectangle (see :func:`sim.geometry.wall_polygon`)."""
        return wall_polygon(self.start, self.end, self.thickness)


class Box(_Model):
    """A rectangular block: ``size = [width, height]`` (m) around ``center``, turned by
    ``angle_deg``."""

    center: Vec
    size: tuple[Length, Length]
    angle_deg: Angle = 0.0

    def polygon(self) -> Polygon:
        """The box's rectangle."""
        return box_polygon(self.center, self.size, math.radians(self.angle_deg))


class Target(_Model):
    """A coloured disc on the floor. The robot drives over it; it is *visited* when the
    robot's centre comes within ``radius`` of its centre.

    ``visible``: whether the blobfinder reports it (as a blob of its colour).
    """

    name: Name
    color: Name
    x: Coordinate
    y: Coordinate
    radius: Small = 0.5
    visible: bool = True


class SolidObject(_Model):
    """A solid coloured cylinder: the robot collides with it, it blocks the laser and the
    camera's line of sight, and the blobfinder reports it."""

    name: Name
    color: Name
    x: Coordinate
    y: Coordinate
    radius: Small = 0.2


class Puck(_Model):
    """A small disc on the floor that the robot can push and the gripper can hold.

    Pucks are below the laser's plane (the laser does not see them); the blobfinder does.
    """

    name: Name
    x: Coordinate
    y: Coordinate
    radius: Small = 0.05
    mass: Mass = 0.2
    color: Name = "yellow"


class GripperSettings(_Model):
    """Where a puck must be for the closing paddles to catch it, in the robot's frame:
    its centre ahead of the robot's centre, at most ``reach`` (m) beyond the robot's
    front, and at most ``half_width`` (m) to either side."""

    reach: Small = 0.3
    half_width: Small = 0.12


class Robot(_Model):
    """A Pioneer-like differential-drive base: its start pose and its limits."""

    x: Coordinate
    y: Coordinate
    yaw_deg: Angle = 0.0
    radius: Small = 0.225
    mass: Mass = 20.0
    max_speed: Annotated[float, Field(gt=0, le=100)] = 0.5
    max_turn_rate_deg: Rate = 100.0
    max_accel: Annotated[float, Field(gt=0, le=1000)] = 1.0
    max_turn_accel_deg: Rate = 300.0
    gripper: GripperSettings = GripperSettings()


class LaserSettings(_Model):
    """A planar scanner at the robot's centre: ``rays`` rays over ``fov_deg``, centred ahead."""

    rays: Annotated[int, Field(ge=2, le=4096)] = 181
    fov_deg: Annotated[float, Field(gt=0, le=360)] = 180.0
    range_max: Length = 8.0
    noise_std: Noise = 0.0


class CameraSettings(_Model):
    """A colour camera on a pan/tilt unit at the robot's centre, and its blobfinder."""

    fov_deg: Annotated[float, Field(gt=0, lt=180)] = 60.0
    blob_range: Length = 5.0
    pan_limit_deg: Annotated[float, Field(ge=0, le=180)] = 90.0
    tilt_limit_deg: Annotated[float, Field(ge=0, le=90)] = 30.0
    pan_rate_deg: Rate = 90.0
    tilt_rate_deg: Rate = 60.0
    bearing_noise_std_deg: Noise = 0.0
    range_noise_std: Noise = 0.0


class OdometrySettings(_Model):
    """Noise on each odometry reading (white, not accumulated: the pose is ground truth + noise)."""

    xy_noise_std: Noise = 0.0
    yaw_noise_std_deg: Noise = 0.0


class Sensors(_Model):
    """Sensor settings."""

    laser: LaserSettings = LaserSettings()
    camera: CameraSettings = CameraSettings()
    odometry: OdometrySettings = OdometrySettings()


class Physics(_Model):
    """The fixed time step ``dt`` (s) of :meth:`sim.world.World.step`, cut into
    ``substeps`` pymunk steps (fixed, so that a run is reproducible to the bit)."""

    dt: Annotated[float, Field(ge=1e-4, le=1.0)] = 0.05
    substeps: Annotated[int, Field(ge=1, le=100)] = 5
    iterations: Annotated[int, Field(ge=1, le=100)] = 10


class WorldConfig(_Model):
    """A whole world file."""

    name: Annotated[str, Field(max_length=100)] = ""
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0
    arena: Arena
    walls: Annotated[tuple[Wall, ...], Field(max_length=500)] = ()
    boxes: Annotated[tuple[Box, ...], Field(max_length=500)] = ()
    targets: Annotated[tuple[Target, ...], Field(max_length=200)] = ()
    objects: Annotated[tuple[SolidObject, ...], Field(max_length=200)] = ()
    pucks: Annotated[tuple[Puck, ...], Field(max_length=100)] = ()
    robot: Robot
    sensors: Sensors = Sensors()
    physics: Physics = Physics()

    def arena_walls(self) -> tuple[Polygon, ...]:
        """The four rectangles that close the arena, just outside ``[0, w] x [0, h]``.

        They overlap at the corners so the arena is sealed; the inside is exactly
        ``width`` by ``height``.
        """
        w, h, t = self.arena.width, self.arena.height, self.arena.wall_thickness
        return (
            box_polygon((w / 2, -t / 2), (w + 2 * t, t)),
            box_polygon((w / 2, h + t / 2), (w + 2 * t, t)),
            box_polygon((-t / 2, h / 2), (t, h + 2 * t)),
            box_polygon((w + t / 2, h / 2), (t, h + 2 * t)),
        )

    def obstacle_polygons(self) -> tuple[tuple[str, Polygon], ...]:
        """Every wall and box as ``(label, polygon)``, e.g. ``("walls[2]", ...)``; arena walls last.

        Walls of zero length are left out (:func:`check_world` reports them).
        """
        out: list[tuple[str, Polygon]] = []
        for i, wall in enumerate(self.walls):
            if wall.start != wall.end:
                out.append((f"walls[{i}]", wall.polygon()))
        out.extend((f"boxes[{i}]", box.polygon()) for i, box in enumerate(self.boxes))
        out.extend(("arena wall", poly) for poly in self.arena_walls())
        return tuple(out)


# --------------------------------------------------------------------------- errors


class WorldConfigError(FileConfigError):
    """A world file (or a :class:`WorldConfig`) that is not a valid world.

    ``str()`` gives one line per problem: ``<file>:<line>: <key path>: <message>``.
    """

    def __init__(self, issues: list[ConfigIssue], source: str = "<world>") -> None:
        super().__init__(issues, source)


# --------------------------------------------------------------------------- loading


def load_world_config(path: str | Path, *, cycle_step: float | None = None) -> WorldConfig:
    """Read, validate and check the world file at ``path``.

    ``cycle_step``: the step (s) a deployment advances the world by each cycle; it
    must be a whole multiple of ``physics.dt``, of at most :data:`MAX_STEPS_PER_CYCLE`
    physics steps.

    Raises:
        WorldConfigError: the file is not valid YAML, does not match the schema, or
            fails :func:`check_world`, or cannot be read, is not a regular file,
            is larger than 1 MiB or is not UTF-8 (``distarch.yamlfile``); every
            problem is named with its line.
    """
    p = Path(path)
    text = read_text_file(p, error=WorldConfigError, what="world file")
    return parse_world_config(text, str(p), cycle_step=cycle_step)


def parse_world_config(
    text: str, source: str = "<world>", *, cycle_step: float | None = None
) -> WorldConfig:
    """Validate and check the YAML ``text`` of a world file (``source`` names it in errors).

    Raises:
        WorldConfigError: as :func:`load_world_config`.
    """
    cfg, lines = parse_yaml_model(
        text, WorldConfig, source, error=WorldConfigError, what="world file"
    )
    found = check_world(cfg)
    if cycle_step is not None:
        found += check_cycle_step(cfg, cycle_step)
    issues = [ConfigIssue(i.loc, i.message, line_of(i.loc, lines)) for i in found]
    if issues:
        raise WorldConfigError(issues, source)
    return cfg
