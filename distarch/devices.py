"""Typed device readings and actuator commands, named as Player names its interfaces.

These are the values that flow between a robot (the simulator in ``sim/`` or a real
robot's driver) and the behaviors. They are frozen dataclasses whose fields are only
``float``, ``int``, ``bool``, ``str``, ``None`` and tuples of those or of other such
dataclasses, so that any driver can produce them and any transport can carry them
(:func:`to_wire` / :func:`from_wire` turn them into plain dicts for msgpack or JSON).

This module is pure: no I/O, no numpy, no simulator.

Conventions (as Player's):

* lengths in metres, angles in radians, counter-clockwise positive, time in seconds;
* bearings are relative to the *robot's* heading (``0`` = straight ahead, ``+`` = left);
* a device is addressed by its Player interface name: ``position2d``, ``laser``,
  ``camera`` (the pan/tilt unit), ``blobfinder``, ``gripper``.

Devices and what they carry:

============  ==================  =====================
device        reading             command
============  ==================  =====================
position2d    :class:`Odometry`   :class:`VelocityCommand`
laser         :class:`LaserScan`  (sensor only)
camera        :class:`PanTilt`    :class:`PanTiltCommand`
blobfinder    :class:`Blobs`      (sensor only)
gripper       :class:`GripperState`  :class:`GripperCommand`
============  ==================  =====================
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final, Literal, TypeAlias, Union

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = [
    "ACTUATORS",
    "ACTUATOR_MUTEX",
    "BLOBFINDER",
    "CAMERA",
    "COMMAND_TYPES",
    "DEVICES",
    "DEVICE_TYPES",
    "GRIPPER",
    "LASER",
    "POSITION2D",
    "READING_TYPES",
    "SENSORS",
    "ActuatorCommand",
    "Blob",
    "Blobs",
    "DeviceName",
    "GripperCommand",
    "GripperState",
    "LaserScan",
    "Odometry",
    "PanTilt",
    "PanTiltCommand",
    "Reading",
    "VelocityCommand",
    "WireError",
    "from_wire",
    "safe_command",
    "to_wire",
    "wrap_angle",
]

# --------------------------------------------------------------------------- names

POSITION2D: Final = "position2d"
LASER: Final = "laser"
CAMERA: Final = "camera"
BLOBFINDER: Final = "blobfinder"
GRIPPER: Final = "gripper"

DeviceName: TypeAlias = Literal["position2d", "laser", "camera", "blobfinder", "gripper"]
"""The Player interface name of a device."""

DEVICES: Final[tuple[str, ...]] = (POSITION2D, LASER, CAMERA, BLOBFINDER, GRIPPER)
"""Every device a robot has, in a fixed order (the order of a snapshot)."""

ACTUATORS: Final[tuple[str, ...]] = (POSITION2D, CAMERA, GRIPPER)
"""The devices that take commands; each is guarded by one mutex (motor, camera, gripper)."""

ACTUATOR_MUTEX: Final[dict[str, str]] = {POSITION2D: "motor", CAMERA: "camera", GRIPPER: "gripper"}
"""Actuator -> the name of the mutex that guards it (the paper's motor, camera and gripper)."""


# ------------------------------------------------------------------------ readings


@dataclass(frozen=True, slots=True)
class Odometry:
    """``position2d`` reading: the robot's pose and velocity in the odometry frame.

    Attributes:
        x: position, m.
        y: position, m.
        yaw: heading, rad, in (-pi, pi].
        v: forward speed, m/s (measured, so 0 when the robot is pushing a wall).
        w: turn rate, rad/s, counter-clockwise positive.
    """

    x: float
    y: float
    yaw: float
    v: float
    w: float


@dataclass(frozen=True, slots=True)
class LaserScan:
    """``laser`` reading: one planar range scan.

    Ray ``i`` points at ``angle_min + i * angle_increment`` relative to the robot's
    heading. A ray that hits nothing within ``range_max`` reports ``range_max``.

    Attributes:
        angle_min: angle of the first ray, rad (``-pi/2`` for a 180 deg scan).
        angle_increment: angle between neighbouring rays, rad.
        range_max: the sensor's maximum range, m.
        ranges: one range per ray, m, in ``[0, range_max]``.
    """

    angle_min: float
    angle_increment: float
    range_max: float
    ranges: tuple[float, ...]

    def angle(self, i: int) -> float:
        """The bearing (rad, relative to the robot's heading) of ray ``i``."""
        return self.angle_min + i * self.angle_increment


@dataclass(frozen=True, slots=True)
class PanTilt:
    """``camera`` reading: where the pan/tilt unit points now.

    Attributes:
        pan: rad, relative to the robot's heading, counter-clockwise positive.
        tilt: rad, up positive.
    """

    pan: float
    tilt: float


@dataclass(frozen=True, slots=True)
class Blob:
    """One coloured blob the camera sees.

    Attributes:
        color: the object's colour name, e.g. ``"green"``.
        bearing: rad, relative to the ROBOT's heading (the camera's pan already added).
        range: distance from the robot's centre to the object's centre, m.
        size: apparent angular width, rad.
        object_id: a stable identifier of the object (in the simulator, its name).
    """

    color: str
    bearing: float
    range: float
    size: float
    object_id: str


@dataclass(frozen=True, slots=True)
class Blobs:
    """``blobfinder`` reading: every blob in view, nearest first."""

    blobs: tuple[Blob, ...]

    def of_color(self, color: str) -> tuple[Blob, ...]:
        """The blobs of one colour, nearest first."""
        return tuple(b for b in self.blobs if b.color == color)


@dataclass(frozen=True, slots=True)
class GripperState:
    """``gripper`` reading.

    Attributes:
        closed: whether the paddles are closed.
        holding: the id of the puck held between the paddles, or ``None``.
    """

    closed: bool
    holding: str | None


# ------------------------------------------------------------------------ commands


@dataclass(frozen=True, slots=True)
class VelocityCommand:
    """``position2d`` command: drive at forward speed ``v`` (m/s) and turn rate ``w`` (rad/s).

    The robot clips both to its limits and ramps to them at its acceleration limits.
    A command holds until the next one.
    """

    v: float
    w: float


@dataclass(frozen=True, slots=True)
class PanTiltCommand:
    """``camera`` command: target angles (rad); the unit moves toward them at its max rate."""

    pan: float
    tilt: float


@dataclass(frozen=True, slots=True)
class GripperCommand:
    """``gripper`` command: close (grip whatever puck is between the paddles) or open (drop it)."""

    close: bool


Reading: TypeAlias = Union[Odometry, LaserScan, PanTilt, Blobs, GripperState]  # noqa: UP007
"""Any device reading."""

ActuatorCommand: TypeAlias = Union[  # noqa: UP007
    VelocityCommand, PanTiltCommand, GripperCommand
]
"""Any actuator command (the payload of a :class:`distarch.commands.Command`)."""

READING_TYPES: Final[dict[str, type]] = {
    POSITION2D: Odometry,
    LASER: LaserScan,
    CAMERA: PanTilt,
    BLOBFINDER: Blobs,
    GRIPPER: GripperState,
}
"""Device name -> the type of its reading."""

COMMAND_TYPES: Final[dict[str, type]] = {
    POSITION2D: VelocityCommand,
    CAMERA: PanTiltCommand,
    GRIPPER: GripperCommand,
}
"""Actuator name -> the type of its command."""

SENSORS: Final[tuple[str, ...]] = tuple(READING_TYPES)
"""Every device that gives a reading (all of them: actuators report their state too)."""

DEVICE_TYPES: Final[dict[str, type]] = {
    cls.__name__: cls
    for cls in (
        Odometry,
        LaserScan,
        PanTilt,
        Blob,
        Blobs,
        GripperState,
        VelocityCommand,
        PanTiltCommand,
        GripperCommand,
    )
}
"""Class name -> class, for every value type of this module (the wire's ``"type"`` key)."""


# -------------------------------------------------------------------- safe states


def safe_command(device: str, reading: Reading | None = None) -> ActuatorCommand:
    """The command that puts actuator ``device`` in its safe state.

    The runtime sends it when an actuator has no owner (or its owner died):

    * ``position2d``: zero velocity;
    * ``camera``: hold the current angles (from ``reading``, a :class:`PanTilt`;
      centred if no reading is known);
    * ``gripper``: hold the current state (from ``reading``, a :class:`GripperState`),
      so that a held puck is not dropped; open if no reading is known.

    Raises:
        KeyError: ``device`` is not an actuator.
        TypeError: ``reading`` is not the reading of ``device``.
    """
    if device not in COMMAND_TYPES:
        raise KeyError(f"{device!r} is not an actuator (actuators: {', '.join(ACTUATORS)})")
    if reading is not None and not isinstance(reading, READING_TYPES[device]):
        raise TypeError(
            f"{device} safe state needs a {READING_TYPES[device].__name__}, "
            f"got {type(reading).__name__}"
        )
    if device == POSITION2D:
        return VelocityCommand(0.0, 0.0)
    if device == CAMERA:
        if isinstance(reading, PanTilt):
            return PanTiltCommand(reading.pan, reading.tilt)
        return PanTiltCommand(0.0, 0.0)
    # gripper
    if isinstance(reading, GripperState):
        return GripperCommand(close=reading.closed)
    return GripperCommand(close=False)


# --------------------------------------------------------------------------- wire


class WireError(ValueError):
    """A dict that :func:`from_wire` cannot turn into a device value."""


def to_wire(obj: Any) -> dict[str, Any]:
    """Turn a device value into a plain dict: ``{"type": <class name>, <field>: ...}``.

    Tuples become lists and nested dataclasses nested dicts, so the result is what
    msgpack and JSON carry as is.

    Raises:
        TypeError: ``obj`` is not one of :data:`DEVICE_TYPES`.
    """
    name = type(obj).__name__
    if DEVICE_TYPES.get(name) is not type(obj):
        raise TypeError(f"not a device value: {name}")
    out: dict[str, Any] = {"type": name}
    for f in dataclasses.fields(typing.cast("DataclassInstance", obj)):
        out[f.name] = _value_to_wire(getattr(obj, f.name))
    return out


def _value_to_wire(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_value_to_wire(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_wire(value)
    return value


def from_wire(d: dict[str, Any]) -> Any:
    """Rebuild the device value that :func:`to_wire` made ``d`` from.

    Lists become tuples and nested ``{"type": ...}`` dicts dataclasses. An ``int``
    where a ``float`` is declared is accepted (JSON writes ``1.0`` as ``1`` in some
    encoders) and turned into a float; anything else of the wrong type is refused.

    Raises:
        WireError: unknown ``type``, a missing or unknown field, or a value of the wrong type.
    """
    if not isinstance(d, dict) or "type" not in d:
        raise WireError(f"not a device value (a dict with a 'type' key): {d!r}")
    name = d["type"]
    cls = DEVICE_TYPES.get(name) if isinstance(name, str) else None
    if cls is None:
        raise WireError(f"unknown device value type {name!r}")
    hints = _hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    given = set(d) - {"type"}
    if given != fields:
        missing, extra = sorted(fields - given), sorted(given - fields)
        raise WireError(f"{name}: missing fields {missing}, unknown fields {extra}")
    kwargs = {k: _value_from_wire(d[k], hints[k], f"{name}.{k}") for k in fields}
    return cls(**kwargs)


def _hints(cls: type) -> dict[str, Any]:
    # Resolved once per class would be nicer, but a module-level cache is state;
    # get_type_hints is cheap enough for the message rates of a robot.
    return typing.get_type_hints(cls)


def _value_from_wire(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise WireError(f"{where}: expected a list, got {type(value).__name__}")
        # Only the homogeneous ``tuple[X, ...]`` form is used in this module.
        return tuple(_value_from_wire(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
    if origin in (Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        (inner,) = (a for a in args if a is not type(None))
        return _value_from_wire(value, inner, where)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise WireError(f"{where}: expected a number, got {type(value).__name__}")
        return float(value)
    if hint is int or hint is str or hint is bool:
        # bool is a subclass of int: refuse True where an int is declared and vice versa.
        if type(value) is not hint:
            raise WireError(f"{where}: expected {hint.__name__}, got {type(value).__name__}")
        return value
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if not isinstance(value, dict) or value.get("type") != hint.__name__:
            raise WireError(f"{where}: expected a {hint.__name__}")
        return from_wire(value)
    raise WireError(f"{where}: unsupported field type {hint!r}")  # pragma: no cover


def wrap_angle(a: float) -> float:
    """``a`` (rad) wrapped into (-pi, pi]."""
    w = math.remainder(a, math.tau)
    return math.pi if w == -math.pi else w
