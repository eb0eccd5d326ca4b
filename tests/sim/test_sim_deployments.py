"""The experiment deployments check, describe their plan, and agree with their worlds;
goal factories in deployment files are checked like every other part."""

from __future__ import annotations

from pathlib import Path

import pytest

from distarch.behaviors import visit_target_goal
from distarch.runtime.deployment import DeploymentError, load_deployment, parse_deployment
from sim.config import load_world_config

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
EXPERIMENTS = ["visit-two-targets.yaml", "time-critical.yaml", "goal-discovery.yaml"]


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_plan_spreads_the_parts_as_the_paper_intends(name: str) -> None:
    plan = load_deployment(DEPLOY / name)
    lay = plan.layout()
    assert lay.hosts == ("sim", "nav", "vision")
    assert lay.clock == "sim"
    assert lay.mutex_hosts == {"sim": ("motor", "camera", "gripper")}
    nav, vision = plan.goal_set("nav"), plan.goal_set("vision")
    assert nav is not None and vision is not None
    assert set(nav.user_goals) == {"visit_blue", "visit_red"}
    assert len(vision.user_goals) == 1
    text = plan.describe()
    for line in ("host sim: clock; simulator", "goal visit_blue -> go_to_blue (GoToTarget",
                 "goal clear_blue -> smart_wander_blue (SmartWander",
                 "goal clear_red -> smart_wander_red"):
        assert line in text, text
    if name == "goal-discovery.yaml":
        assert "discovery green_seen (color_seen" in text


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_targets_are_where_the_world_has_them(name: str) -> None:
    plan = load_deployment(DEPLOY / name)
    assert plan.spec.world is not None
    world = load_world_config(DEPLOY / plan.spec.world)
    where = {t.name: (t.x, t.y) for t in world.targets}
    for g in plan.host("nav").goals:
        assert g.factory is not None
        p = g.factory.params
        assert (p["x"], p["y"]) == where[p["target"]], g.name


def test_a_factory_goal_is_the_tree_the_factory_builds() -> None:
    plan = load_deployment(DEPLOY / "time-critical.yaml")
    spec = next(g for g in plan.host("nav").goals if g.name == "visit_red")
    built = plan.build_goal(spec)
    want = visit_target_goal("red", 8.5, 2.0, time_to_start=5.0)
    assert [g.name for g in built.walk()] == [g.name for g in want.walk()]
    assert [g.behavior.name for g in built.walk()] == [g.behavior.name for g in want.walk()]
    assert vars(built.behavior).keys() == vars(want.behavior).keys()
    assert built.behavior.time_to_start == 5.0  # type: ignore[attr-defined]


BASE = """\
name: t
world: {world}
hosts:
  - name: sim
    simulator: true
    mutexes: [{mutexes}]
  - name: nav
    goals:
      - name: visit_blue
{goal}
"""


def _parse(goal: str, mutexes: str = "motor, camera, gripper") -> None:
    text = BASE.format(world=DEPLOY / "worlds" / "two-targets.yaml", mutexes=mutexes, goal=goal)
    parse_deployment(text, "dep.yaml")


@pytest.mark.parametrize(("goal", "message"), [
    ("        factory: {type: visit_nowhere}", ":10: hosts[1].goals[0].factory: unknown goal type"),
    ("        factory: {type: visit_target, params: {target: blue}}",
     ":10: hosts[1].goals[0].factory.params: bad params"),
    ("        factory: {type: visit_target, params: {target: blue, x: 5, y: 6}}\n"
     "        latch: true", "goals[0].latch: goal 'visit_blue' has a factory"),
])
def test_bad_factory_goals_name_the_line_and_key(goal: str, message: str) -> None:
    with pytest.raises(DeploymentError, match=message.replace("[", r"\[").replace("]", r"\]")):
        _parse(goal)


def test_a_factory_goal_needs_its_mutexes() -> None:
    with pytest.raises(DeploymentError, match="needs mutex 'motor', which no host runs"):
        _parse("        factory: {type: visit_target, params: {target: blue, x: 5, y: 6}}",
               mutexes="camera")
