"""A first in-process check of the paper's three experiments (section IV), on the world
files of ``deploy/worlds`` with the core engine and the behaviors of distarch.behaviors.

The figures and the distributed runs come later; here only the outcomes: which goal is
met first, and that the run settles (few motor switches).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from distarch.behaviors import ColorSeen, camera_tracking_goal, visit_target_goal
from sim.loop import InProcessRun, run_in_process
from sim.world import World

WORLDS = Path(__file__).resolve().parents[2] / "deploy" / "worlds"
RED = (8.5, 2.0)
BLUE = (5.0, 6.0)
USER = ["visit_red", "visit_blue", "face_green"]


def _run(world: str, red_time: float | None = None, discovery: bool = False) -> InProcessRun:
    red = visit_target_goal("red", *RED) if red_time is None else \
        visit_target_goal("red", *RED, time_to_start=red_time)
    goals = [red, visit_target_goal("blue", *BLUE)]
    rules = []
    if discovery:
        goals.append(camera_tracking_goal("green"))
        rules.append(ColorSeen(color="green", max_range=3.0))
    return run_in_process(World.from_file(WORLDS / world), goals, rules, max_cycles=900,
                          wait_for=["face_green"] if discovery else ())


@pytest.fixture(scope="module")
def run_a() -> InProcessRun:
    return _run("two-targets.yaml")


@pytest.fixture(scope="module")
def run_b() -> InProcessRun:
    return _run("two-targets.yaml", red_time=5.0)


@pytest.fixture(scope="module")
def run_c() -> InProcessRun:
    return _run("goal-discovery.yaml", discovery=True)


def test_a_blue_then_red(run_a: InProcessRun) -> None:
    assert run_a.finished
    assert run_a.order(USER) == ["visit_blue", "visit_red"]
    assert run_a.switches("motor") <= 3  # it settles


def test_b_red_first_because_of_its_time(run_b: InProcessRun) -> None:
    assert run_b.finished
    assert run_b.order(USER) == ["visit_red", "visit_blue"]
    assert run_b.switches("motor") <= 3


def test_c_discovers_green_and_faces_it_first(run_c: InProcessRun) -> None:
    assert run_c.finished
    assert run_c.added == ["face_green"]
    assert run_c.order(USER)[0] == "face_green"
    # The camera behaviors ran all the while, beside the motor's.
    assert all(r.owner("camera") is not None for r in run_c.results)
    assert {"swivel_camera_green", "center_camera_green"} <= set(run_c.owners("camera"))


@pytest.mark.xfail(strict=True, reason=(
    "after facing green the robot points south at the top of W1; turning back toward "
    "blue (east) sweeps its heading across red's bearing, red's yaw term (worth as much "
    "as distance) outbids blue's distance and red is visited first; see the report"))
def test_c_then_blue_then_red(run_c: InProcessRun) -> None:
    assert run_c.order(USER) == ["face_green", "visit_blue", "visit_red"]
