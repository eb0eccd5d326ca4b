"""Driving: limits, walls, the gripper and its puck, fixed steps, determinism."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from distarch.devices import (
    CAMERA,
    GRIPPER,
    LASER,
    POSITION2D,
    GripperCommand,
    GripperState,
    Odometry,
    PanTiltCommand,
    VelocityCommand,
)
from sim.world import World

from .helpers_sim import box_world

WORLDS = Path(__file__).resolve().parents[2] / "deploy" / "worlds"


def _odo(world: World) -> Odometry:
    odo = world.read(POSITION2D)
    assert isinstance(odo, Odometry)
    return odo


def test_top_speed_and_acceleration_limit() -> None:
    world = box_world(width=10.0, robot="{x: 1.0, y: 2.0}")
    world.apply(POSITION2D, VelocityCommand(2.0, 0.0))  # more than the 0.5 m/s top speed
    world.step()
    # 1 m/s^2 for 0.05 s.
    assert _odo(world).v == pytest.approx(0.05, abs=1e-3)
    world.step(2.0)
    assert _odo(world).v == pytest.approx(0.5, abs=1e-3)
    # Ramp 0.5 s (0.125 m), then 0.5 m/s for the remaining 1.55 s.
    assert world.pose.x - 1.0 == pytest.approx(0.125 + 0.5 * 1.55, abs=5e-3)
    assert world.pose.y == pytest.approx(2.0, abs=1e-9)


def test_turn_rate_limit_and_turning_in_place() -> None:
    world = box_world(robot="{x: 3.0, y: 2.0}")
    world.apply(POSITION2D, VelocityCommand(0.0, 10.0))
    world.step(1.0)
    odo = _odo(world)
    assert odo.w == pytest.approx(math.radians(100.0), rel=1e-3)
    assert math.hypot(world.pose.x - 3.0, world.pose.y - 2.0) < 1e-6
    # 300 deg/s^2 ramp (1/3 s to full rate, covering 16.7 deg), then 100 deg/s; the body
    # follows its set point a substep late.
    assert math.degrees(world.pose.yaw) == pytest.approx(16.67 + 100.0 * (2 / 3), abs=1.0)


def test_robot_stops_at_a_wall_and_never_passes_it() -> None:
    # Wall centred on x = 4, 0.1 thick: its face is at 3.95; the robot's radius is 0.225.
    world = box_world("walls:\n  - {from: [4.0, 0.0], to: [4.0, 4.0]}\n",
                      robot="{x: 2.0, y: 2.0}")
    face = 3.95 - 0.225
    world.apply(POSITION2D, VelocityCommand(0.5, 0.0))
    for _ in range(300):  # 15 s at full speed: far more than the 1.7 m to the wall
        world.step()
        assert world.pose.x < face + 0.005
    assert world.pose.x == pytest.approx(face, abs=0.005)
    assert abs(_odo(world).v) < 0.01  # measured speed: stalled
    # Driving at the wall at an angle does not get through either.
    world.apply(POSITION2D, VelocityCommand(0.5, 0.3))
    for _ in range(200):
        world.step()
        assert world.pose.x < face + 0.005


def test_robot_stays_in_the_arena_at_a_corner() -> None:
    world = box_world(robot="{x: 5.0, y: 3.0, yaw_deg: 30}")
    world.apply(POSITION2D, VelocityCommand(0.5, 0.0))
    for _ in range(200):
        world.step()
        x, y, _ = world.pose
        assert x < 6.0 - 0.22 and y < 4.0 - 0.22


PUCK = "pucks:\n  - {name: p1, x: 1.5, y: 2.0}\n"


def _puck_offset(world: World) -> tuple[float, float]:
    """The puck's position in the robot's frame."""
    px, py = world.puck_position("p1")
    x, y, yaw = world.pose
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * (px - x) + s * (py - y), -s * (px - x) + c * (py - y))


def test_puck_is_held_and_carried_and_dropped() -> None:
    world = box_world(PUCK, width=8.0, robot="{x: 1.0, y: 2.0}")
    world.apply(GRIPPER, GripperCommand(close=True))
    world.step()
    assert world.read(GRIPPER) == GripperState(True, "p1")
    held_at = _puck_offset(world)
    assert held_at == pytest.approx((0.5, 0.0), abs=1e-6)

    world.apply(POSITION2D, VelocityCommand(0.4, 0.5))  # an arc of radius 0.8 m
    world.step(3.0)
    assert world.pose.x > 1.6 and world.pose.y > 2.5
    assert _puck_offset(world) == pytest.approx(held_at, abs=2e-3)

    world.apply(POSITION2D, VelocityCommand(0.0, 0.0))
    world.apply(GRIPPER, GripperCommand(close=False))
    world.step(1.0)
    assert world.read(GRIPPER) == GripperState(False, None)
    dropped_at = world.puck_position("p1")
    world.apply(POSITION2D, VelocityCommand(-0.3, 0.0))
    world.step(1.0)
    assert world.puck_position("p1") == pytest.approx(dropped_at, abs=1e-6)


def test_closing_with_no_puck_between_the_paddles_holds_nothing() -> None:
    # 0.6 m ahead: beyond the paddles' reach (0.225 + 0.3).
    world = box_world("pucks:\n  - {name: p1, x: 1.6, y: 2.0}\n", robot="{x: 1.0, y: 2.0}")
    world.apply(GRIPPER, GripperCommand(close=True))
    world.step()
    assert world.read(GRIPPER) == GripperState(True, None)
    # Closed paddles catch nothing that comes between them later.
    world.apply(POSITION2D, VelocityCommand(0.2, 0.0))
    world.step(1.0)
    assert world.read(GRIPPER) == GripperState(True, None)


def test_robot_pushes_a_free_puck() -> None:
    world = box_world("pucks:\n  - {name: p1, x: 1.5, y: 2.0}\n", robot="{x: 1.0, y: 2.0}")
    world.apply(POSITION2D, VelocityCommand(0.3, 0.0))
    world.step(3.0)
    assert world.puck_position("p1")[0] > 1.5 + 0.3


def test_step_must_be_a_multiple_of_the_physics_step() -> None:
    a = box_world()
    b = box_world()
    for w in (a, b):
        w.apply(POSITION2D, VelocityCommand(0.3, 0.2))
    a.step(0.1)
    b.step()
    b.step()
    assert a.pose == b.pose
    assert a.t == b.t == pytest.approx(0.1)
    assert a.tick == 2
    with pytest.raises(ValueError, match="multiple"):
        a.step(0.07)
    with pytest.raises(ValueError, match="multiple"):
        a.step(0.0)


def test_apply_checks_device_and_command() -> None:
    world = box_world()
    with pytest.raises(KeyError):
        world.apply(LASER, VelocityCommand(0.0, 0.0))
    with pytest.raises(TypeError):
        world.apply(POSITION2D, PanTiltCommand(0.0, 0.0))
    with pytest.raises(ValueError):
        world.apply(POSITION2D, VelocityCommand(math.nan, 0.0))
    with pytest.raises(KeyError):
        world.read("sonar")


def test_snapshot_trail_and_visits() -> None:
    world = box_world("targets:\n  - {name: t, color: red, x: 3.0, y: 1.5, radius: 0.5}\n")
    snap = world.snapshot()
    assert list(snap) == ["position2d", "laser", "camera", "blobfinder", "gripper"]
    assert world.read(LASER) is snap["laser"]  # the same value until the next step
    world.apply(POSITION2D, VelocityCommand(0.5, 0.0))
    world.step(2.0)
    trail = world.trail
    assert len(trail) == 41
    assert trail[0] == (0.0, 2.0, 1.5, 0.0)
    assert trail[-1].t == pytest.approx(2.0)
    assert (trail[-1].x, trail[-1].y, trail[-1].yaw) == world.pose
    assert "t" in world.visits and 0.0 < world.visits["t"] < 2.0


def _drive(world: World, steps: int) -> list[tuple[object, ...]]:
    """A fixed, busy command schedule; returns the pose and snapshot at every step."""
    out: list[tuple[object, ...]] = []
    for i in range(steps):
        phase = i // 40
        world.apply(POSITION2D, VelocityCommand(0.5 if phase % 2 == 0 else 0.2,
                                                0.8 * math.sin(i / 15.0)))
        world.apply(CAMERA, PanTiltCommand(math.sin(i / 10.0), 0.0))
        world.apply(GRIPPER, GripperCommand(close=phase % 3 == 1))
        world.step()
        out.append((world.pose, world.snapshot()))
    return out


@pytest.mark.parametrize("noise", [False, True], ids=["clean", "noisy"])
def test_same_world_and_seed_give_the_same_run_to_the_bit(noise: bool, tmp_path: Path) -> None:
    data = yaml.safe_load((WORLDS / "goal-discovery.yaml").read_text())
    if noise:
        data["sensors"] = {
            "laser": {"noise_std": 0.02},
            "camera": {"bearing_noise_std_deg": 1.0, "range_noise_std": 0.05},
            "odometry": {"xy_noise_std": 0.01, "yaw_noise_std_deg": 0.5},
        }
    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump(data))
    a = _drive(World.from_file(path), 400)
    b = _drive(World.from_file(path), 400)
    assert a == b  # exact: floats compared with ==
    # The robot went somewhere and hit things on the way, so the test is not vacuous.
    assert len({pose for pose, _ in a}) > 300


def test_noise_does_not_depend_on_which_devices_were_read() -> None:
    sensors = "  odometry: {xy_noise_std: 0.01}\n  laser: {noise_std: 0.02}\n"
    a, b = box_world(sensors=sensors, seed=5), box_world(sensors=sensors, seed=5)
    for w in (a, b):
        w.apply(POSITION2D, VelocityCommand(0.3, 0.1))
    for _ in range(20):
        a.step()
        b.step()
        a.read(LASER)
        assert a.read(POSITION2D) == b.read(POSITION2D)
    assert a.read(LASER) == b.read(LASER)


def test_teleport() -> None:
    world = box_world(PUCK, robot="{x: 1.0, y: 2.0}")
    world.apply(GRIPPER, GripperCommand(close=True))
    world.step()
    world.teleport(4.0, 2.0, math.pi / 2)
    assert world.pose == (4.0, 2.0, math.pi / 2)
    assert world.puck_position("p1") == pytest.approx((4.0, 2.5), abs=1e-9)
