"""SimDeviceSet: the world behind the runtime's DeviceSet protocol; and the in-process loop."""

from __future__ import annotations

import math

import pytest

from distarch.devices import (
    GripperCommand,
    GripperState,
    Odometry,
    PanTilt,
    PanTiltCommand,
    VelocityCommand,
)
from distarch.runtime.layout import DeviceSet
from sim.deviceset import SimDeviceSet
from sim.loop import run_in_process
from tests.sim.helpers_sim import box_world


def test_is_a_device_set() -> None:
    devices: DeviceSet = SimDeviceSet(box_world())
    assert set(devices.readings()) == {"position2d", "laser", "camera", "blobfinder", "gripper"}


def test_apply_maps_mutexes_to_actuators() -> None:
    world = box_world()
    devices = SimDeviceSet(world)
    assert devices.mutexes == ("motor", "camera", "gripper")
    devices.apply("motor", VelocityCommand(0.3, 0.0))
    devices.apply("camera", PanTiltCommand(0.5, 0.0))
    devices.step(1.0)
    odo = devices.readings()["position2d"]
    cam = devices.readings()["camera"]
    assert isinstance(odo, Odometry) and odo.x > 2.1
    assert isinstance(cam, PanTilt) and cam.pan == pytest.approx(0.5)


def test_idle_stops_the_motor_and_holds_camera_and_gripper() -> None:
    world = box_world("pucks:\n  - {name: p1, x: 2.4, y: 1.5}\n")
    devices = SimDeviceSet(world)
    devices.apply("motor", VelocityCommand(0.4, 0.0))
    devices.apply("camera", PanTiltCommand(1.0, 0.0))
    devices.apply("gripper", GripperCommand(close=True))
    devices.step(0.5)
    pan = world.read("camera")
    assert isinstance(pan, PanTilt) and 0.2 < pan.pan < 1.0  # still on its way
    for m in devices.mutexes:
        devices.idle(m)
    devices.step(1.0)
    odo = world.read("position2d")
    assert isinstance(odo, Odometry) and abs(odo.v) < 1e-3
    held = world.read("camera")
    assert isinstance(held, PanTilt) and held.pan == pytest.approx(pan.pan)
    grip = world.read("gripper")
    assert isinstance(grip, GripperState) and grip.holding == "p1"


def test_apply_refuses_the_wrong_command_and_unknown_mutexes() -> None:
    devices = SimDeviceSet(box_world())
    with pytest.raises(TypeError, match="motor"):
        devices.apply("motor", PanTiltCommand(0.0, 0.0))
    with pytest.raises(KeyError, match="arm"):
        devices.apply("arm", VelocityCommand(0.0, 0.0))


def test_loop_keeps_time_in_step_with_the_world() -> None:
    from distarch.behaviors import visit_target_goal

    world = box_world(robot="{x: 1.0, y: 1.0, yaw_deg: 0}")
    run = run_in_process(world, [visit_target_goal("t", 3.0, 1.0)], max_cycles=200)
    assert run.finished
    assert world.t == pytest.approx(run.cycles * 0.1)
    assert [r.t for r in run.results[:3]] == pytest.approx([0.0, 0.1, 0.2])
    (met,) = run.first_met(["visit_t"])
    assert met.t == pytest.approx(run.results[-1].t)
    assert math.dist(world.pose[:2], (3.0, 1.0)) <= 0.5
