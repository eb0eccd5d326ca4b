"""Each behavior of distarch.behaviors, driven in-process by the core engine against the
simulator, reaches its own goal."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from distarch.behaviors import (
    BEHAVIORS,
    CONDITIONS,
    DISCOVERY,
    ColorSeen,
    GoToTarget,
    SmartWander,
    camera_tracking_goal,
    grasp_goal,
    visit_target_goal,
)
from distarch.devices import GripperState, PanTilt
from distarch.goals import Goal
from sim.loop import run_in_process
from sim.world import World
from tests.sim.helpers_sim import box_world

WORLDS = Path(__file__).resolve().parents[2] / "deploy" / "worlds"
TWO_TARGETS = WORLDS / "two-targets.yaml"


def _world_at(path: Path, x: float, y: float, yaw: float) -> World:
    world = World.from_file(path)
    world.teleport(x, y, yaw)
    return world


# ------------------------------------------------------------------ go to + smart wander

@pytest.mark.parametrize("start", [(1.0, 4.0, 0.0), (1.0, 3.0, 1.0), (1.0, 5.0, -1.0),
                                   (2.5, 4.0, math.pi), (1.5, 3.0, -2.0)])
@pytest.mark.parametrize(("target", "tx", "ty"), [("blue", 5.0, 6.0), ("red", 8.5, 2.0)])
def test_go_to_gets_round_w1(start: tuple[float, float, float], target: str, tx: float,
                             ty: float) -> None:
    """Every start is on the far side of W1 from the target: only smart wander gets there."""
    world = _world_at(TWO_TARGETS, *start)
    run = run_in_process(world, [visit_target_goal(target, tx, ty)], max_cycles=600)
    assert run.finished, (target, start, world.pose)
    assert math.dist(world.pose[:2], (tx, ty)) <= 0.5
    owners = set(run.owners("motor"))
    assert f"smart_wander_{target}" in owners  # the wall was in the way
    assert f"go_to_{target}" in owners
    # Delegation: the wander never won the motor itself.
    assert set(run.winners("motor")) <= {f"go_to_{target}", None}


def test_go_to_from_beyond_w1_back_to_the_start_side() -> None:
    world = _world_at(TWO_TARGETS, 4.5, 4.0, 0.0)
    run = run_in_process(world, [visit_target_goal("home", 1.0, 4.0)], max_cycles=600)
    assert run.finished
    assert "smart_wander_home" in run.owners("motor")


def test_go_to_in_the_open_needs_no_wander() -> None:
    world = box_world(robot="{x: 1.0, y: 1.0, yaw_deg: 90}")
    run = run_in_process(world, [visit_target_goal("t", 4.5, 3.0)], max_cycles=300)
    assert run.finished
    assert set(run.owners("motor")) <= {"go_to_t", None}


def test_go_to_without_wander_reaches_an_open_target() -> None:
    world = box_world(robot="{x: 5.0, y: 3.0, yaw_deg: 180}")
    run = run_in_process(world, [visit_target_goal("t", 1.0, 1.0, with_wander=False)],
                         max_cycles=300)
    assert run.finished
    assert run.order() == ["visit_t"]


def test_smart_wander_keeps_its_side_while_following_the_wall() -> None:
    """The side chosen at the wall is kept until the way is clear (memory across cycles)."""
    world = _world_at(TWO_TARGETS, 1.0, 4.0, 0.0)
    goal = visit_target_goal("blue", 5.0, 6.0)
    run = run_in_process(world, [goal], max_cycles=600)
    wander = run.engine.goals.behavior("smart_wander_blue")
    assert isinstance(wander, SmartWander)
    wander_cycles = [r.cycle for r in run.results if r.owner("motor") == "smart_wander_blue"]
    assert wander_cycles
    # It went round W1's upper end (y 5.8), the side nearer blue's bearing, never below it.
    ys = [p.y for p in run.trail]
    assert max(ys) > 5.8 + 0.225 and min(ys) > 2.5


def test_go_to_reports_the_paper_variables() -> None:
    from distarch.behavior import Snapshot
    from distarch.devices import Odometry

    go = GoToTarget(target={"name": "blue", "x": 3.0, "y": 4.0}, time_to_start=10.0)
    assert go.name == "go_to_blue"
    snap = Snapshot(0, 4.0, {"position2d": Odometry(0.0, 0.0, 0.0, 0.0, 0.0)})
    d = go.distances(snap)
    assert d["distance_m"] == pytest.approx(5.0)
    assert d["yaw_rad"] == -1.0  # a position goal: the heading there is free (cannot estimate)
    assert d["time_to_start_s"] == pytest.approx(6.0)
    bearing = GoToTarget(target={"name": "blue", "x": 3.0, "y": 4.0}, yaw="bearing")
    assert bearing.distances(snap)["yaw_rad"] == pytest.approx(math.atan2(4.0, 3.0))
    assert go.distances(Snapshot(1, 20.0, snap.readings))["time_to_start_s"] == 0.0
    assert go.act(snap, frozenset()) == {}


# ------------------------------------------------------------------ centre on colour

GREEN_BOX = "objects:\n  - {name: g1, color: green, x: 5.0, y: 3.0, radius: 0.2}\n"


@pytest.mark.parametrize("yaw_deg", [100.0, 90.0, -60.0])
def test_center_on_color_faces_green_once_discovered(yaw_deg: float) -> None:
    world = box_world(GREEN_BOX, robot=f"{{x: 2.0, y: 1.5, yaw_deg: {yaw_deg}}}")
    rule = ColorSeen(color="green", max_range=5.0)
    run = run_in_process(world, [camera_tracking_goal("green")], [rule], max_cycles=300,
                         wait_for=["face_g1"])
    assert run.finished
    assert run.added == ["face_g1"]
    assert run.order(["face_g1"]) == ["face_g1"]
    x, y, yaw = world.pose
    bearing = math.remainder(math.atan2(3.0 - y, 5.0 - x) - yaw, math.tau)
    assert abs(bearing) < math.radians(10)
    assert "center_on_g1" in run.owners("motor")


def test_discovered_goal_is_added_once_and_stays_met() -> None:
    world = box_world(GREEN_BOX, robot="{x: 2.0, y: 1.5, yaw_deg: 0}")
    goals = [camera_tracking_goal("green")]
    run = run_in_process(world, goals, [ColorSeen(color="green", max_range=5.0)],
                         max_cycles=120, until_all_met=False)
    assert run.added == ["face_g1"]
    met = [m for m in run.met if m.goal == "face_g1"]
    assert len(met) == 1
    assert run.engine.goals.is_met("face_g1")


# ------------------------------------------------------------------ camera

def test_camera_mutex_is_owned_in_the_same_cycles_as_the_motor() -> None:
    world = box_world(GREEN_BOX, robot="{x: 1.0, y: 3.0, yaw_deg: -90}")
    goals = [visit_target_goal("t", 5.0, 1.0), camera_tracking_goal("green")]
    run = run_in_process(world, goals, max_cycles=300)
    assert run.finished
    motor = run.owners("motor")
    camera = run.owners("camera")
    assert all(c is not None for m, c in zip(motor, camera, strict=True) if m is not None)
    assert {"swivel_camera_green", "center_camera_green"} <= set(camera)


def test_swivel_sweeps_and_centre_keeps_the_blob_in_the_middle() -> None:
    world = box_world(GREEN_BOX, robot="{x: 2.0, y: 1.5, yaw_deg: 90}")
    run = run_in_process(world, [camera_tracking_goal("green")], max_cycles=100,
                         until_all_met=False)
    pans = [r.applied["camera"].payload.pan for r in run.results]  # type: ignore[attr-defined]
    assert max(pans) > math.radians(60) or min(pans) < -math.radians(60)
    last = run.results[-1]
    assert last.owner("camera") == "center_camera_green"
    cam = world.read("camera")
    assert isinstance(cam, PanTilt)
    x, y, yaw = world.pose
    blob_bearing = math.remainder(math.atan2(3.0 - y, 5.0 - x) - yaw, math.tau)
    assert abs(blob_bearing - cam.pan) < math.radians(5)


# ------------------------------------------------------------------ grasp

@pytest.mark.parametrize("start", ["{x: 1, y: 1, yaw_deg: 0}", "{x: 1, y: 3, yaw_deg: -90}",
                                   "{x: 4, y: 2, yaw_deg: 178}", "{x: 3, y: 1, yaw_deg: 85}"])
def test_grasp_holds_the_puck(start: str) -> None:
    world = box_world("pucks:\n  - {name: p1, x: 3.0, y: 2.0}\n", robot=start)
    run = run_in_process(world, [grasp_goal("p1")], max_cycles=400)
    assert run.finished
    state = world.read("gripper")
    assert isinstance(state, GripperState) and state.holding == "p1"
    assert {"motor", "gripper"} <= {m for r in run.results for m in r.applied}


def test_grasp_counts_failed_attempts() -> None:
    # A gripper-only grasp told the puck is in reach when it is not closes on nothing,
    # opens, and tries again: each miss is one more attempt in its counter.
    world = box_world("pucks:\n  - {name: p1, x: 3.5, y: 1.5}\n",
                      robot="{x: 2.0, y: 1.5, yaw_deg: 0}")
    goal = grasp_goal("p1", approach=False, close_at=2.0, aim=1.0)
    run = run_in_process(world, [goal], max_cycles=30, until_all_met=False)
    grasp = run.engine.goals.behavior("grasp_p1")
    assert getattr(grasp, "attempts", 0) >= 2
    (bid,) = run.results[-1].auctions["gripper"].bids
    # The request is made before the act phase that counts this cycle's miss.
    assert bid.counters["attempts"].count in {grasp.attempts, grasp.attempts - 1}  # type: ignore[attr-defined]
    assert "motor" not in {m for r in run.results for m in r.applied}


# ------------------------------------------------------------------ registry and purity

def test_registry_builds_from_keyword_arguments() -> None:
    go = BEHAVIORS["go_to_target"](target="blue", x=5.0, y=6.0, time_to_start=30.0)
    cond = CONDITIONS["target_visited"](x=5.0, y=6.0, radius=0.5)
    rule = DISCOVERY["color_seen"](color="green", max_range=3.0)
    Goal("visit_blue", go, cond, latch=True)
    assert rule.name == "green_seen"
    assert set(BEHAVIORS) == {"go_to_target", "smart_wander", "center_on_color",
                              "swivel_camera", "center_camera_on_target", "grasp"}


def test_behaviors_import_without_the_simulator() -> None:
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('pymunk', 'numpy', 'sim', 'zenoh'):\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "import distarch.behaviors\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
