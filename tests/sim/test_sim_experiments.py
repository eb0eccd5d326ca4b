"""The paper's three experiments (section IV) in process, on the simulator.

The runs are those of the deployment files ``deploy/visit-two-targets.yaml`` (A),
``deploy/time-critical.yaml`` (B) and ``deploy/goal-discovery.yaml`` (C), all hosts'
goals in one engine (:func:`distarch.inprocess.run_plan`); the same files run as processes over
Zenoh in ``tests/runtime/test_experiments_processes.py``. Then variants, built here,
with the targets and the start moved (and the world mirrored): the closer target is
visited first unless the other's time to start is much smaller, and the robot gets
round the wall that stands across the straight way to both targets.
"""

from __future__ import annotations

import math
import random
from pathlib import Path

import pytest

from distarch.behaviors import ColorSeen, camera_tracking_goal, visit_target_goal
from distarch.inprocess import run_plan
from distarch.runtime.deployment import load_deployment
from distarch.runtime.reference import run_reference
from sim.config import WorldConfig, load_world_config
from sim.loop import InProcessRun, run_in_process
from sim.world import World

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
WORLDS = DEPLOY / "worlds"
USER = ["visit_red", "visit_blue", "face_green"]
MOTOR_BEHAVIORS = {"go_to_red", "go_to_blue", "center_on_green",
                   "smart_wander_red", "smart_wander_blue"}


def _run(deployment: str) -> InProcessRun:
    return run_plan(load_deployment(DEPLOY / deployment))


@pytest.fixture(scope="module")
def run_a() -> InProcessRun:
    return _run("visit-two-targets.yaml")


@pytest.fixture(scope="module")
def run_b() -> InProcessRun:
    return _run("time-critical.yaml")


@pytest.fixture(scope="module")
def run_c() -> InProcessRun:
    return _run("goal-discovery.yaml")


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


def test_c_then_blue_then_red(run_c: InProcessRun) -> None:
    assert run_c.order(USER) == ["face_green", "visit_blue", "visit_red"]
    assert run_c.switches("motor") <= 5


def test_c_camera_owned_whenever_the_motor_is(run_c: InProcessRun) -> None:
    motor = run_c.owners("motor")
    camera = run_c.owners("camera")
    assert set(motor) - {None} <= MOTOR_BEHAVIORS
    assert all(c is not None for m, c in zip(motor, camera, strict=True) if m is not None)


@pytest.mark.parametrize("deployment", ["visit-two-targets.yaml", "goal-discovery.yaml"])
def test_run_plan_awards_what_the_reference_awards(deployment: str) -> None:
    plan = load_deployment(DEPLOY / deployment)
    assert [r.auctions for r in run_plan(plan).results] == \
        [r.auctions for r in run_reference(load_deployment(DEPLOY / deployment))]


# -- variants -----------------------------------------------------------------------------


def _bisector_deg(start: tuple[float, float], a: tuple[float, float],
                  b: tuple[float, float]) -> float:
    """The heading halfway between the bearings of ``a`` and ``b`` from ``start``.

    The variants start the robot facing there, so that the two go-tos' yaw distances
    are equal in cycle 0 (ratio 1, a yaw term of 0 for both) and the distance decides
    the first award. (From a heading much nearer the farther target's bearing, that
    target's yaw term wins the first cycle, the robot turns toward it and keeps it:
    the equation weighs a turn as much as a distance.)
    """
    ba = math.atan2(a[1] - start[1], a[0] - start[0])
    bb = math.atan2(b[1] - start[1], b[0] - start[0])
    return math.degrees(ba + ((bb - ba + math.pi) % math.tau - math.pi) / 2)


def variant(base: WorldConfig, seed: int) -> WorldConfig:
    """``base`` with the start and both targets moved at random (within a few tenths of
    a metre: W1 stays across the straight way to both), a start heading between the
    targets, mirrored top to bottom on odd seeds, and on seeds 2 mod 3 with the
    targets' colours swapped (red the closer one). A green object keeps its place
    relative to the nearer target."""
    rng = random.Random(seed)
    h = base.arena.height
    mirror = seed % 2 == 1
    swap = seed % 3 == 2

    def my(y: float) -> float:
        return h - y if mirror else y

    start = (1.0 + rng.uniform(-0.4, 0.6), 4.0 + rng.uniform(-0.8, 0.8))
    near = (5.0 + rng.uniform(-0.6, 0.6), 6.0 + rng.uniform(-0.4, 0.8))
    far = (8.5 + rng.uniform(-0.8, 0.6), 2.0 + rng.uniform(-0.6, 0.8))
    spot = {"blue": far if swap else near, "red": near if swap else far}
    yaw = _bisector_deg(start, near, far)
    return base.model_copy(update={
        "robot": base.robot.model_copy(
            update={"x": start[0], "y": my(start[1]), "yaw_deg": -yaw if mirror else yaw}),
        "targets": tuple(t.model_copy(update={"x": spot[t.name][0], "y": my(spot[t.name][1])})
                         for t in base.targets),
        "objects": tuple(o.model_copy(update={"x": o.x + near[0] - 5.0,
                                              "y": my(o.y + near[1] - 6.0)})
                         for o in base.objects),
        "walls": tuple(w.model_copy(update={"start": (w.start[0], my(w.start[1])),
                                            "end": (w.end[0], my(w.end[1]))})
                       for w in base.walls),
        "boxes": tuple(b.model_copy(update={"center": (b.center[0], my(b.center[1]))})
                       for b in base.boxes),
    })


def _targets(cfg: WorldConfig) -> dict[str, tuple[float, float]]:
    return {t.name: (t.x, t.y) for t in cfg.targets}


def _blocked(world: World, a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether a wall stands across the straight segment a-b (the forward laser ray)."""
    forward = world.laser_ranges(a[0], a[1], math.atan2(b[1] - a[1], b[0] - a[0]))[90]
    return forward < math.dist(a, b)


def _run_variant(cfg: WorldConfig, *, quick: str | None = None,
                 discovery: bool = False) -> tuple[InProcessRun, list[str]]:
    """Run the experiment on ``cfg``; ``quick`` names the target with time to start 5 s.
    Returns the run and the expected order of the visits by distance (closer first)."""
    pos = _targets(cfg)
    start = (cfg.robot.x, cfg.robot.y)
    world = World(cfg)
    for name in pos:  # the robot must get round W1 to reach either target
        assert _blocked(world, start, pos[name]), name
    goals = [visit_target_goal(name, x, y, **({"time_to_start": 5.0} if name == quick else {}))
             for name, (x, y) in sorted(pos.items())]
    rules = []
    if discovery:
        goals.append(camera_tracking_goal("green"))
        rules.append(ColorSeen(color="green", max_range=3.0))
    by_distance = sorted(pos, key=lambda n: math.dist(start, pos[n]))
    run = run_in_process(World(cfg), goals, rules, max_cycles=1200,
                         wait_for=["face_green"] if discovery else ())
    return run, [f"visit_{n}" for n in by_distance]


SEEDS = (0, 1, 2, 5)
"""As they are: 0; mirrored: 1; colours swapped: 2; both: 5 (all pass on 0..9)."""


@pytest.mark.parametrize("seed", SEEDS)
def test_a_variants_closer_target_first(seed: int) -> None:
    cfg = variant(load_world_config(WORLDS / "two-targets.yaml"), seed)
    run, closer_first = _run_variant(cfg)
    assert run.finished
    assert run.order(USER) == closer_first
    assert run.switches("motor") <= 3


@pytest.mark.parametrize("seed", SEEDS)
def test_b_variants_the_quick_target_first_though_farther(seed: int) -> None:
    cfg = variant(load_world_config(WORLDS / "two-targets.yaml"), seed)
    start = (cfg.robot.x, cfg.robot.y)
    pos = _targets(cfg)
    farther = max(pos, key=lambda n: math.dist(start, pos[n]))
    run, closer_first = _run_variant(cfg, quick=farther)
    assert run.finished
    assert run.order(USER) == closer_first[::-1]
    assert run.switches("motor") <= 3


@pytest.mark.parametrize("seed", SEEDS)
def test_c_variants_green_then_closer_then_farther(seed: int) -> None:
    cfg = variant(load_world_config(WORLDS / "goal-discovery.yaml"), seed)
    run, closer_first = _run_variant(cfg, discovery=True)
    assert run.finished
    assert run.added == ["face_green"]
    assert run.order(USER) == ["face_green", *closer_first]
    assert all(r.owner("camera") is not None for r in run.results)
