"""The experiment worlds have the layout the paper's experiments need; rendering works."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from distarch.devices import BLOBFINDER, Blobs
from sim.config import load_world_config
from sim.geometry import Point
from sim.render import render_png
from sim.world import World

WORLDS = Path(__file__).resolve().parents[2] / "deploy" / "worlds"


def _crosses_a_wall(world: World, a: Point, b: Point) -> bool:
    """Whether the straight segment a-b is blocked by a wall (the forward laser ray along it)."""
    forward = world.laser_ranges(a[0], a[1], math.atan2(b[1] - a[1], b[0] - a[0]))[90]
    return forward < math.dist(a, b)


@pytest.mark.parametrize("name", ["two-targets", "goal-discovery", "bench-20-walls"])
def test_world_files_load(name: str) -> None:
    World.from_file(WORLDS / f"{name}.yaml")


def test_two_targets_layout() -> None:
    cfg = load_world_config(WORLDS / "two-targets.yaml")
    assert 9.0 <= cfg.arena.width <= 11.0 and 7.0 <= cfg.arena.height <= 9.0
    start = (cfg.robot.x, cfg.robot.y)
    targets = {t.name: (t.x, t.y) for t in cfg.targets}
    assert set(targets) == {"red", "blue"}
    assert math.dist(start, targets["blue"]) < math.dist(start, targets["red"])
    world = World(cfg)
    for name in ("red", "blue"):
        assert _crosses_a_wall(world, start, targets[name]), name


def test_goal_discovery_is_two_targets_plus_green() -> None:
    a = load_world_config(WORLDS / "two-targets.yaml")
    b = load_world_config(WORLDS / "goal-discovery.yaml")
    (green,) = b.objects
    assert green.color == "green" and 0.15 <= green.radius <= 0.25
    assert b.model_copy(update={"objects": (), "name": a.name}) == a


def test_green_is_hidden_at_the_start_and_seen_on_the_way_to_blue() -> None:
    world = World.from_file(WORLDS / "goal-discovery.yaml")
    targets = {t.name: t for t in world.config.targets}
    blue = targets["blue"]
    green = world.config.objects[0]

    def sees_green(x: float, y: float) -> bool:
        # Face the green object, camera centred: in view unless out of range or hidden.
        world.teleport(x, y, math.atan2(green.y - y, green.x - x))
        blobs = world.read(BLOBFINDER)
        assert isinstance(blobs, Blobs)
        return any(b.color == "green" and b.range < 3.0 for b in blobs.of_color("green"))

    assert not sees_green(world.config.robot.x, world.config.robot.y)
    # Up W1's west side (x = 3, y 2.5 .. 5.8), past its top end, and near blue.
    assert sees_green(2.4, 5.4)
    assert sees_green(3.3, 6.3)
    assert sees_green(blue.x - 0.5, blue.y)


def test_green_lies_on_the_far_side_of_blue_from_red() -> None:
    """The paper's story: after facing green, blue is closer and roughly ahead. From
    anywhere on the way round W1's top, green's bearing is left of blue's and red's is
    right of it, so the turn from green back to blue never sweeps across red's bearing
    (where red's yaw distance would be 0 and its yaw term would outbid blue)."""
    cfg = load_world_config(WORLDS / "goal-discovery.yaml")
    targets = {t.name: (t.x, t.y) for t in cfg.targets}
    green = (cfg.objects[0].x, cfg.objects[0].y)
    for x, y in [(2.4, 5.4), (2.6, 6.0), (3.0, 6.3), (3.5, 6.3)]:
        def bearing(p: Point, x: float = x, y: float = y) -> float:
            return math.atan2(p[1] - y, p[0] - x)
        assert bearing(green) > bearing(targets["blue"]) > bearing(targets["red"])
        assert math.dist((x, y), targets["blue"]) < math.dist((x, y), targets["red"])


def test_bench_world_has_20_wall_segments() -> None:
    cfg = load_world_config(WORLDS / "bench-20-walls.yaml")
    assert len(cfg.walls) + 4 == 20  # 16 interior + the 4 arena walls
    assert not cfg.boxes


def test_render_png(tmp_path: Path) -> None:
    world = World.from_file(WORLDS / "goal-discovery.yaml")
    out = render_png(world, tmp_path / "plain.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    trail = [(0.1 * i, 1.0 + 0.1 * i, 4.0, 0.0, "go-to-blue" if i < 5 else None)
             for i in range(10)]
    out = render_png(world, tmp_path / "owners.png", trail=trail,
                     colors_by_owner={"go-to-blue": "blue"}, title="owners")
    assert out.stat().st_size > 1000
