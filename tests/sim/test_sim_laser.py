"""Laser ranges against geometry computed by hand; vectorised == per-ray queries."""

from __future__ import annotations

import math
import random
from pathlib import Path

import pytest

from distarch.devices import LASER, LaserScan
from sim.geometry import dist_point_polygon
from sim.world import World

from .helpers_sim import box_world

WORLDS = Path(__file__).resolve().parents[2] / "deploy" / "worlds"
FWD, LEFT, RIGHT = 90, 180, 0  # ray indices of a 181-ray, 180 deg scan


def _scan(world: World) -> LaserScan:
    scan = world.read(LASER)
    assert isinstance(scan, LaserScan)
    return scan


def test_scan_layout() -> None:
    scan = _scan(box_world())
    assert len(scan.ranges) == 181
    assert scan.angle_min == -math.pi / 2
    assert scan.angle_increment == pytest.approx(math.pi / 180)
    assert scan.angle(180) == pytest.approx(math.pi / 2)
    assert scan.range_max == 8.0


def test_ranges_to_the_walls_of_a_box() -> None:
    # Robot at (2, 1.5) facing +x in a 6 x 4 box: the inner faces are at x = 0, 6, y = 0, 4.
    r = _scan(box_world()).ranges
    assert r[FWD] == pytest.approx(4.0, abs=1e-12)
    assert r[LEFT] == pytest.approx(2.5, abs=1e-12)
    assert r[RIGHT] == pytest.approx(1.5, abs=1e-12)
    # +45 deg: the top face (2.5 / sin 45) is nearer than the right one (4 / cos 45).
    assert r[135] == pytest.approx(2.5 * math.sqrt(2), abs=1e-12)
    # -30 deg: the bottom face at 1.5 / sin 30 = 3 (the right face is at 4 / cos 30 = 4.6).
    assert r[60] == pytest.approx(3.0, abs=1e-12)


def test_rays_turn_with_the_robot() -> None:
    r = _scan(box_world(robot="{x: 2.0, y: 1.5, yaw_deg: 90}")).ranges
    assert r[FWD] == pytest.approx(2.5, abs=1e-12)
    assert r[LEFT] == pytest.approx(2.0, abs=1e-12)
    assert r[RIGHT] == pytest.approx(4.0, abs=1e-12)


def test_range_max_when_nothing_is_hit() -> None:
    r = _scan(box_world(width=20.0)).ranges
    assert r[FWD] == 8.0
    assert r[LEFT] == pytest.approx(2.5, abs=1e-12)


def test_interior_wall_and_solid_object_block_targets_and_pucks_do_not() -> None:
    # A 0.2 m thick wall centred on x = 4: its face is at 3.9.
    world = box_world("walls:\n  - {from: [4.0, 0.0], to: [4.0, 4.0], thickness: 0.2}\n")
    assert _scan(world).ranges[FWD] == pytest.approx(1.9, abs=1e-12)
    world = box_world("objects:\n  - {name: g, color: green, x: 3.0, y: 1.5, radius: 0.2}\n")
    assert _scan(world).ranges[FWD] == pytest.approx(0.8, abs=1e-12)
    world = box_world("targets:\n  - {name: t, color: red, x: 3.0, y: 1.5}\n"
                      "pucks:\n  - {name: p, x: 3.5, y: 1.5}\n")
    assert _scan(world).ranges[FWD] == pytest.approx(4.0, abs=1e-12)


def test_noise_is_seeded_and_clipped() -> None:
    sensors = "  laser: {noise_std: 0.05}\n"
    a = _scan(box_world(sensors=sensors, seed=3)).ranges
    b = _scan(box_world(sensors=sensors, seed=3)).ranges
    c = _scan(box_world(sensors=sensors, seed=4)).ranges
    clean = _scan(box_world()).ranges
    assert a == b
    assert a != c
    assert a != clean
    assert max(abs(x - y) for x, y in zip(a, clean, strict=True)) < 0.05 * 6
    assert all(0.0 <= x <= 8.0 for x in a)
    # Rays with no return report range_max exactly, noise or not.
    wide = _scan(box_world(sensors=sensors, width=20.0)).ranges
    assert wide[FWD] == 8.0


def _free_poses(world: World, n: int, seed: int) -> list[tuple[float, float, float]]:
    cfg = world.config
    polys = [p for _, p in cfg.obstacle_polygons()]
    rng = random.Random(seed)
    poses: list[tuple[float, float, float]] = []
    while len(poses) < n:
        x = rng.uniform(0.0, cfg.arena.width)
        y = rng.uniform(0.0, cfg.arena.height)
        if any(dist_point_polygon((x, y), p) == 0.0 for p in polys):
            continue
        if any(math.hypot(x - o.x, y - o.y) <= o.radius for o in cfg.objects):
            continue
        poses.append((x, y, rng.uniform(-math.pi, math.pi)))
    return poses


@pytest.mark.parametrize("name", ["bench-20-walls", "goal-discovery"])
def test_vectorised_laser_equals_per_ray_queries(name: str) -> None:
    world = World.from_file(WORLDS / f"{name}.yaml")
    for x, y, yaw in _free_poses(world, 300, seed=11):
        vec = world.laser_ranges(x, y, yaw, "vector")
        per_ray = world.laser_ranges(x, y, yaw, "space")
        worst = max(abs(a - b) for a, b in zip(vec, per_ray, strict=True))
        assert worst <= 1e-9, (x, y, yaw, worst)
