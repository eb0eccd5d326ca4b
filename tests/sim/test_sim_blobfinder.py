"""Blobfinder: field of view, range, line of sight, bearing relative to the robot."""

from __future__ import annotations

import math

import pytest

from distarch.devices import BLOBFINDER, CAMERA, Blobs, PanTilt, PanTiltCommand
from sim.world import World

from .helpers_sim import box_world

ROBOT = "{x: 1.0, y: 3.0, yaw_deg: 0}"


def _world(objects: str, walls: str = "", sensors: str = "") -> World:
    extra = f"objects:\n{objects}"
    if walls:
        extra += f"walls:\n{walls}"
    return box_world(extra, width=10.0, height=6.0, robot=ROBOT, sensors=sensors)


def _blobs(world: World) -> Blobs:
    blobs = world.read(BLOBFINDER)
    assert isinstance(blobs, Blobs)
    return blobs


GREEN_AHEAD = "  - {name: g, color: green, x: 5.0, y: 3.0, radius: 0.2}\n"


def test_blob_straight_ahead() -> None:
    (blob,) = _blobs(_world(GREEN_AHEAD)).blobs
    assert blob.color == "green"
    assert blob.object_id == "g"
    assert blob.bearing == pytest.approx(0.0, abs=1e-12)
    assert blob.range == pytest.approx(4.0, abs=1e-12)
    assert blob.size == pytest.approx(2 * math.asin(0.2 / 4.0), abs=1e-12)


def test_blob_bearing_off_axis() -> None:
    (blob,) = _blobs(_world("  - {name: g, color: green, x: 4.0, y: 4.0}\n")).blobs
    assert blob.bearing == pytest.approx(math.atan2(1.0, 3.0), abs=1e-12)
    assert blob.range == pytest.approx(math.sqrt(10.0), abs=1e-12)


def test_blob_behind_a_wall_is_not_seen() -> None:
    world = _world(GREEN_AHEAD, walls="  - {from: [3.0, 2.0], to: [3.0, 4.0]}\n")
    assert _blobs(world).blobs == ()


def test_blob_hidden_by_another_object_is_not_seen() -> None:
    objects = GREEN_AHEAD + "  - {name: r, color: red, x: 3.0, y: 3.0, radius: 0.3}\n"
    assert [b.object_id for b in _blobs(_world(objects)).blobs] == ["r"]


def test_blob_beyond_range_is_not_seen() -> None:
    # blob_range defaults to 5 m: 5.9 m away is out of range, 4.9 m is in.
    assert _blobs(_world("  - {name: g, color: green, x: 6.9, y: 3.0}\n")).blobs == ()
    assert len(_blobs(_world("  - {name: g, color: green, x: 5.9, y: 3.0}\n")).blobs) == 1


def test_blob_outside_the_field_of_view_is_not_seen_until_the_camera_pans() -> None:
    # 45 deg to the left; the camera sees 60 deg (+-30) around its pan.
    world = _world("  - {name: g, color: green, x: 3.0, y: 5.0}\n")
    assert _blobs(world).blobs == ()
    world.apply(CAMERA, PanTiltCommand(math.radians(45.0), 0.0))
    world.step(0.25)  # 90 deg/s: the unit has turned 22.5 deg, the blob is 22.5 deg off
    pan = world.read(CAMERA)
    assert isinstance(pan, PanTilt)
    assert pan.pan == pytest.approx(math.radians(22.5), abs=1e-12)
    (blob,) = _blobs(world).blobs
    # The bearing is relative to the robot, not to the camera.
    assert blob.bearing == pytest.approx(math.radians(45.0), abs=1e-12)
    world.step(1.0)
    assert world.read(CAMERA) == PanTilt(math.radians(45.0), 0.0)


def test_pan_is_clipped_to_its_limit() -> None:
    world = _world(GREEN_AHEAD)
    world.apply(CAMERA, PanTiltCommand(3.0, 1.0))
    world.step(3.0)
    assert world.read(CAMERA) == PanTilt(math.radians(90.0), math.radians(30.0))


def test_visible_targets_are_blobs_and_hidden_ones_are_not() -> None:
    extra = ("targets:\n  - {name: t1, color: red, x: 3.0, y: 3.0}\n"
             "  - {name: t2, color: blue, x: 4.0, y: 3.5, visible: false}\n")
    world = box_world(extra, width=10.0, height=6.0, robot=ROBOT)
    assert [b.object_id for b in _blobs(world).blobs] == ["t1"]


def test_blobs_are_sorted_nearest_first() -> None:
    objects = ("  - {name: far, color: green, x: 5.0, y: 3.5}\n"
               "  - {name: near, color: green, x: 3.0, y: 2.5}\n")
    assert [b.object_id for b in _blobs(_world(objects)).blobs] == ["near", "far"]


def test_blob_noise_is_seeded() -> None:
    sensors = "  camera: {bearing_noise_std_deg: 2.0, range_noise_std: 0.1}\n"
    (a,) = _blobs(_world(GREEN_AHEAD, sensors=sensors)).blobs
    (b,) = _blobs(_world(GREEN_AHEAD, sensors=sensors)).blobs
    assert a == b
    assert a.bearing != 0.0
    assert a.range != 4.0
