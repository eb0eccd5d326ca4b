"""Device values: wire round trips, type checks, safe states."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import msgpack
import pytest

from distarch import devices as d


def _samples() -> list[object]:
    return [
        d.Odometry(1.0, 2.0, -0.5, 0.25, 0.1),
        d.LaserScan(-math.pi / 2, math.pi / 180, 8.0, (1.0, 2.5, 8.0)),
        d.PanTilt(0.3, -0.1),
        d.Blobs((d.Blob("green", 0.1, 2.0, 0.2, "g1"), d.Blob("red", -0.4, 3.0, 0.1, "r"))),
        d.Blobs(()),
        d.GripperState(True, "p1"),
        d.GripperState(False, None),
        d.VelocityCommand(0.5, -1.0),
        d.PanTiltCommand(1.0, 0.0),
        d.GripperCommand(close=True),
    ]


@pytest.mark.parametrize("value", _samples(), ids=lambda v: type(v).__name__)
def test_wire_round_trip_through_msgpack_and_json(value: object) -> None:
    wire = d.to_wire(value)
    assert wire["type"] == type(value).__name__
    assert d.from_wire(msgpack.unpackb(msgpack.packb(wire))) == value
    assert d.from_wire(json.loads(json.dumps(wire))) == value


def test_nested_values_are_plain_lists_and_dicts() -> None:
    wire = d.to_wire(d.Blobs((d.Blob("green", 0.1, 2.0, 0.2, "g1"),)))
    assert wire == {"type": "Blobs", "blobs": [
        {"type": "Blob", "color": "green", "bearing": 0.1, "range": 2.0, "size": 0.2,
         "object_id": "g1"}]}


def test_int_where_float_is_declared_becomes_float() -> None:
    value = d.from_wire({"type": "VelocityCommand", "v": 1, "w": 0})
    assert value == d.VelocityCommand(1.0, 0.0)
    assert isinstance(value.v, float)


@pytest.mark.parametrize("wire", [
    {"v": 1.0, "w": 0.0},
    {"type": "Nope"},
    {"type": "VelocityCommand", "v": 1.0},
    {"type": "VelocityCommand", "v": 1.0, "w": 0.0, "extra": 1},
    {"type": "VelocityCommand", "v": "fast", "w": 0.0},
    {"type": "VelocityCommand", "v": True, "w": 0.0},
    {"type": "GripperCommand", "close": 1},
    {"type": "LaserScan", "angle_min": 0.0, "angle_increment": 0.1, "range_max": 8.0,
     "ranges": 3.0},
    {"type": "Blobs", "blobs": [{"type": "PanTilt", "pan": 0.0, "tilt": 0.0}]},
])
def test_from_wire_refuses_bad_values(wire: dict[str, object]) -> None:
    with pytest.raises(d.WireError):
        d.from_wire(wire)


def test_to_wire_refuses_foreign_objects() -> None:
    with pytest.raises(TypeError):
        d.to_wire((1.0, 2.0))


def test_device_types_name_every_value_class() -> None:
    assert set(d.DEVICE_TYPES) == {
        "Odometry", "LaserScan", "PanTilt", "Blob", "Blobs", "GripperState",
        "VelocityCommand", "PanTiltCommand", "GripperCommand"}
    assert all(cls.__name__ == name for name, cls in d.DEVICE_TYPES.items())


def test_values_are_frozen() -> None:
    cmd = d.VelocityCommand(0.1, 0.2)
    with pytest.raises(AttributeError):
        cmd.v = 1.0  # type: ignore[misc]


def test_safe_commands() -> None:
    assert d.safe_command(d.POSITION2D) == d.VelocityCommand(0.0, 0.0)
    assert d.safe_command(d.CAMERA, d.PanTilt(0.4, -0.2)) == d.PanTiltCommand(0.4, -0.2)
    assert d.safe_command(d.CAMERA) == d.PanTiltCommand(0.0, 0.0)
    # The gripper holds: a held puck is not dropped.
    assert d.safe_command(d.GRIPPER, d.GripperState(True, "p")) == d.GripperCommand(True)
    assert d.safe_command(d.GRIPPER, d.GripperState(False, None)) == d.GripperCommand(False)
    with pytest.raises(KeyError):
        d.safe_command(d.LASER)
    with pytest.raises(TypeError):
        d.safe_command(d.CAMERA, d.GripperState(True, None))


def test_laser_scan_angle_and_blob_filter() -> None:
    scan = d.LaserScan(-math.pi / 2, math.pi / 180, 8.0, (0.0,) * 181)
    assert scan.angle(90) == pytest.approx(0.0, abs=1e-15)
    assert scan.angle(180) == pytest.approx(math.pi / 2)
    blobs = d.Blobs((d.Blob("green", 0, 1, 0.1, "a"), d.Blob("red", 0, 2, 0.1, "b")))
    assert [b.object_id for b in blobs.of_color("red")] == ["b"]


def test_wrap_angle() -> None:
    assert d.wrap_angle(math.pi) == math.pi
    assert d.wrap_angle(-math.pi) == math.pi
    assert d.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


def test_devices_module_is_pure() -> None:
    # In a fresh interpreter: importing the device types pulls in no simulator, numpy or I/O.
    code = ("import sys, distarch.devices; "
            "print(sorted(m for m in ('numpy', 'pymunk', 'yaml', 'pydantic', 'zenoh', "
            "'msgpack', 'socket', 'asyncio') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[2])
    assert out.stdout.strip() == "[]"


def test_actuators_and_their_mutexes() -> None:
    assert set(d.ACTUATOR_MUTEX) == set(d.ACTUATORS) == set(d.COMMAND_TYPES)
    assert d.ACTUATOR_MUTEX[d.POSITION2D] == "motor"
