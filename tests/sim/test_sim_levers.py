"""The behaviors' changes of issue 12, one by one: how the go-tos measure their state
distances, how the smart wander gets through gaps and out of traps, and how centre-on-
colour reports an object it lost. Each is shown on a small world whose answer is plain."""

from __future__ import annotations

import math

import pytest

from distarch.behavior import Snapshot
from distarch.behaviors import (
    CenterOnColor,
    ColorSeen,
    GoToTarget,
    SmartWander,
    camera_tracking_goal,
    visit_target_goal,
)
from distarch.devices import Blob, Blobs, LaserScan, Odometry
from sim.loop import run_in_process
from tests.sim.helpers_sim import box_world

# ------------------------------------------------------------------ the go-tos' distances


def test_go_to_leaves_out_yaw_and_counts_denials_at_a_thousandth() -> None:
    go = GoToTarget(target={"name": "t", "x": 3.0, "y": 4.0})
    snap = Snapshot(0, 0.0, {"position2d": Odometry(0.0, 0.0, math.pi, 0.0, 0.0)})
    assert go.distances(snap)["yaw_rad"] == -1.0
    assert go.denial is not None and (go.denial.scalar, go.denial.res) == (1000.0, 1000.0)
    with pytest.raises(Exception, match="yaw must be one of"):
        GoToTarget(target={"name": "t", "x": 3.0, "y": 4.0}, yaw="sideways")


def test_the_closer_target_first_though_the_robot_faces_the_other() -> None:
    """The issue's hard case: the robot faces the farther target exactly (its yaw is 0)
    and must turn 90 degrees to the closer one. With yaw_rad a state distance, the
    aligned go-to's yaw term (1) outweighs the closer one's distance term and the far
    target comes first; measured as the paper's Euclidean distance alone, the closer."""
    def run(yaw: str) -> list[str]:
        world = box_world(width=12.0, height=8.0, robot="{x: 2.0, y: 2.0, yaw_deg: 0}")
        goals = [visit_target_goal("near", 2.0, 5.0, yaw=yaw),
                 visit_target_goal("far", 9.0, 2.0, yaw=yaw)]
        r = run_in_process(world, goals, max_cycles=900)
        assert r.finished
        return r.order(["visit_near", "visit_far"])

    assert run("none")[0] == "visit_near"
    assert run("bearing")[0] == "visit_far"


# ------------------------------------------------------------------ smart wander

GAP_WALL = "walls:\n  - {from: [1.05, 3.0], to: [6.5, 3.0], thickness: 0.1}\n"


def test_go_to_and_wander_squeeze_through_a_one_metre_gap() -> None:
    """A wall ends 1.05 m from the arena's wall (0.6 m more than the robot's width):
    the short way to the target is through that gap (the issue's trap)."""
    world = box_world(GAP_WALL, width=8.0, height=6.0, robot="{x: 2.2, y: 4.5, yaw_deg: -90}")
    run = run_in_process(world, [visit_target_goal("t", 2.2, 1.2)], max_cycles=600)
    assert run.finished
    assert min(p.x for p in run.trail) < 1.05  # through the gap, not round the far end
    assert "smart_wander_t" in run.owners("motor")


def _scan_wall_ahead(distance: float) -> LaserScan:
    """A 180-degree scan of a wall across the way, ``distance`` m ahead, 6 m wide."""
    n = 181
    inc = math.pi / (n - 1)
    ranges = []
    for i in range(n):
        a = -math.pi / 2 + i * inc
        c = math.cos(a)
        r = distance / c if c > 1e-6 else 8.0
        ranges.append(r if r <= 8.0 and abs(r * math.sin(a)) <= 3.0 else 8.0)
    return LaserScan(-math.pi / 2, inc, 8.0, tuple(ranges))


def test_wander_revises_its_side_when_it_makes_no_progress() -> None:
    wander = SmartWander(target={"name": "t", "x": 3.0, "y": 0.0}, stuck_s=8.0, roam=2.0)
    scan = _scan_wall_ahead(0.6)
    pose = Odometry(0.0, 0.0, 0.0, 0.0, 0.0)
    wander.choose(pose, scan, 0.0)
    first = wander.side
    assert first in (1, -1)
    for k in range(1, 80):  # 7.9 s without getting closer: it keeps its side
        wander.choose(pose, scan, k * 0.1)
        assert wander.side == first
    wander.choose(pose, scan, 8.0)
    assert (wander.side, wander.revisions) == (-first, 1)
    # Far from where it chose (another wall, say): the memory is dropped.
    wander.choose(Odometry(0.0, 2.5, 0.0, 0.0, 0.0), scan, 8.1)
    assert wander.revisions == 1 and wander._anchor != (0.0, 0.0)


def test_wander_keeps_its_side_while_it_gets_closer() -> None:
    wander = SmartWander(target={"name": "t", "x": 3.0, "y": 0.0}, stuck_s=8.0, progress=0.3)
    scan = _scan_wall_ahead(0.6)
    wander.choose(Odometry(0.0, 0.0, 0.0, 0.0, 0.0), scan, 0.0)
    side = wander.side
    for k in range(1, 200):  # 20 s, but closer by 0.4 m every 5 s
        x = 0.4 * (k // 50)
        wander.choose(Odometry(x, 0.0, 0.0, 0.0, 0.0), scan, k * 0.1)
    assert (wander.side, wander.revisions) == (side, 0)


def test_go_to_heads_for_the_nearer_end_of_a_wall_across_its_way() -> None:
    # A wall 2 m ahead from y = -0.5 to y = 2.5 (robot frame): the end at y = -0.5 is nearer.
    n = 181
    inc = math.pi / (n - 1)
    ranges = []
    for i in range(n):
        a = -math.pi / 2 + i * inc
        c = math.cos(a)
        r = 2.0 / c if c > 1e-6 else 8.0
        ranges.append(r if r <= 8.0 and -0.5 <= r * math.sin(a) <= 2.5 else 8.0)
    scan = LaserScan(-math.pi / 2, inc, 8.0, tuple(ranges))
    go = GoToTarget(target={"name": "t", "x": 5.0, "y": 0.0})
    snap = Snapshot(0, 0.0, {"position2d": Odometry(0.0, 0.0, 0.0, 0.0, 0.0), "laser": scan})
    heading = go.heading(snap)
    assert heading < -math.atan2(0.5, 2.0)  # right of the wall's right end
    clear = Snapshot(1, 0.1, {"position2d": Odometry(0.0, 0.0, 0.0, 0.0, 0.0),
                              "laser": LaserScan(-math.pi / 2, inc, 8.0, (8.0,) * n)})
    assert go.heading(clear) == 0.0
    assert GoToTarget(target={"name": "t", "x": 5.0, "y": 0.0}, detour=False).heading(snap) == 0.0


# ------------------------------------------------------------------ centre on colour


def test_center_on_color_cannot_estimate_an_object_lost_for_two_seconds() -> None:
    c = CenterOnColor(color="green", object_id="g1")
    pose = Odometry(0.0, 0.0, 0.0, 0.0, 0.0)
    seen = Blobs((Blob("green", 0.5, 2.0, 0.1, "g1"),))
    d = c.distances(Snapshot(0, 1.0, {"position2d": pose, "blobfinder": seen}))
    assert d == {"distance_m": pytest.approx(2.0), "yaw_rad": pytest.approx(0.5),
                 "time_to_start_s": 0.0}
    empty = {"position2d": pose, "blobfinder": Blobs(())}
    # Out of view for a moment: the remembered position still gives the distances.
    assert c.distances(Snapshot(5, 2.5, empty))["distance_m"] == pytest.approx(2.0)
    lost = c.distances(Snapshot(20, 3.5, empty))
    assert lost == {"distance_m": -1.0, "yaw_rad": -1.0, "time_to_start_s": -1.0}


def test_discovered_goal_holds_the_motor_from_its_first_award_until_it_is_met() -> None:
    """Green 2.5 m to the left of a go-to's straight way: once centre-on-green wins, it
    keeps the motor every cycle until the robot faces green (no one-cycle blips)."""
    world = box_world("objects:\n  - {name: g1, color: green, x: 5.0, y: 4.0, radius: 0.2}\n",
                      width=10.0, height=6.0, robot="{x: 1.0, y: 1.5, yaw_deg: 0}")
    goals = [visit_target_goal("t", 9.0, 1.5), camera_tracking_goal("green")]
    run = run_in_process(world, goals, [ColorSeen(color="green", max_range=3.0)],
                         max_cycles=600, wait_for=["face_g1"])
    assert run.finished
    assert run.order(["face_g1", "visit_t"]) == ["face_g1", "visit_t"]
    winners = run.winners("motor")
    first = winners.index("center_on_g1")
    met = next(m.cycle for m in run.met if m.goal == "face_g1")
    assert set(winners[first:met]) == {"center_on_g1"}
