"""Walls that meet the arena's wall (a spur into the room, a long partition with one
gap): the go-to and the smart wander get round them from every start heading.

The generated families (docs/worlds.md) keep every wall a metre from the arena's
walls, so these worlds are written here. Before, a go-to facing away from such a wall
turned in place for ever (both of the laser's "ends" ran along the arena's wall, out of
view), and a wander along a partition longer than its ``roam`` went up and down it.
"""

from __future__ import annotations

import itertools
import math

import pytest

from distarch.behavior import Snapshot
from distarch.behaviors import GoToTarget, visit_target_goal
from distarch.behaviors._geometry import End, way_round
from distarch.devices import LaserScan, Odometry
from sim.config import parse_world_config
from sim.loop import run_in_process
from sim.world import World


def _spur(top: float, yaw: float) -> str:
    return f"""
arena: {{width: 12.0, height: 9.0}}
walls:
  - {{from: [4.0, 0.0], to: [4.0, {top}]}}
targets:
  - {{name: t, color: red, x: 6.0, y: 2.0}}
robot: {{x: 1.0, y: 1.0, yaw_deg: {yaw}}}
"""


def _reach(text: str, tx: float, ty: float, cycles: int) -> tuple[bool, float]:
    run = run_in_process(
        World(parse_world_config(text)), [visit_target_goal("t", tx, ty)], max_cycles=cycles
    )
    tr = run.trail
    path = sum(math.hypot(a.x - b.x, a.y - b.y) for a, b in itertools.pairwise(tr))
    return bool(run.first_met(["visit_t"])), path


@pytest.mark.parametrize(
    ("top", "yaw"), [(5.5, 45), (5.5, 180), (6.5, 0), (6.5, 90), (6.5, -45), (3.5, 135)]
)
def test_a_go_to_gets_round_a_spur_from_the_arenas_wall(top: float, yaw: float) -> None:
    met, path = _reach(_spur(top, yaw), 6.0, 2.0, 900)
    assert met, f"not met; path {path:.2f} m"
    assert path < 25.0  # round the spur's end, not along every wall of the room


def test_a_wander_follows_a_partition_longer_than_its_roam_to_its_end() -> None:
    # The robot starts in the 0.95 m between the arena's top-left region and a partition
    # hanging from the top wall to y = 3.02; the target is behind it. The way is down
    # the partition (7 m, beyond the wander's 2 m roam) and round its lower end.
    text = """
arena: {width: 15.15, height: 10.78}
walls:
  - {from: [9.42, 10.78], to: [9.42, 3.02]}
targets:
  - {name: t, color: red, x: 10.89, y: 7.72}
robot: {x: 8.47, y: 9.63, yaw_deg: 77.5}
"""
    met, path = _reach(text, 10.89, 7.72, 1500)
    assert met, f"not met; path {path:.2f} m"


def test_an_end_seen_beats_one_that_runs_out_of_view_whatever_their_costs() -> None:
    seen, unseen = End(2.0, 3.0, 9.0, True), End(1.0, -1.0, 4.0, False)
    assert way_round({1: seen, -1: unseen}) == 1
    assert way_round({1: unseen, -1: seen}) == -1
    # Two alike: the cheaper, the left on a tie.
    assert way_round({1: End(0, 0, 5.0, True), -1: End(0, 0, 4.0, True)}) == -1
    assert way_round({1: End(0, 0, 4.0, False), -1: End(0, 0, 4.0, False)}) == 1


def _scan_with_an_obstacle_ahead(at: float) -> LaserScan:
    n = 181
    inc = math.pi / (n - 1)
    ranges = tuple(at if abs(-math.pi / 2 + i * inc) < 0.3 else 8.0 for i in range(n))
    return LaserScan(angle_min=-math.pi / 2, angle_increment=inc, range_max=8.0, ranges=ranges)


def test_a_remembered_end_is_never_driven_at_with_something_in_the_way() -> None:
    # The go-to remembered a wall's end, then the robot was taken elsewhere (another
    # goal drove it): the target is behind, the end ahead, and an obstacle 0.4 m ahead.
    # It must not drive at the end blind: it turns toward its target, in place.
    g = GoToTarget(target="t", x=5.0, y=0.0)
    g._end = (-3.0, 0.0)
    pose = Odometry(x=0.0, y=0.0, yaw=math.pi, v=0.0, w=0.0)
    snap = Snapshot(7, 0.7, {"position2d": pose, "laser": _scan_with_an_obstacle_ahead(0.4)})
    cmd = g.act(snap, frozenset({"motor"}))["motor"]
    assert cmd.v == 0.0 and abs(cmd.w) > 0.0
    assert g._end is None
    # With the way to it clear, it does head for the end (the spur worlds' fix).
    g._end = (-3.0, 0.0)
    clear = Snapshot(8, 0.8, {"position2d": pose, "laser": _scan_with_an_obstacle_ahead(8.0)})
    assert g.act(clear, frozenset({"motor"}))["motor"].v > 0.0
