"""The world generator (sim.generate): valid by construction, deterministic, and the
files it writes are the worlds and deployments the runtime runs."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from distarch.inprocess import run_plan
from distarch.runtime.deployment import load_deployment
from sim.config import Target, Wall, parse_world_config
from sim.generate import (
    DISCOVERY_RANGE,
    FAMILIES,
    GAP,
    Case,
    case_goals,
    check_case,
    deployment_yaml,
    generate,
    main,
    world_yaml,
)
from sim.geometry import dist_point_segment
from sim.loop import run_in_process
from sim.oracle import Oracle
from sim.world import World


@settings(max_examples=60, deadline=None)
@given(family=st.sampled_from(FAMILIES), seed=st.integers(0, 10_000),
       index=st.integers(0, 10_000))
def test_every_generated_case_keeps_the_rules(family: str, seed: int, index: int) -> None:
    case = generate(family, seed, index)
    assert check_case(case) == []
    cfg = case.world
    w, h = cfg.arena.width, cfg.arena.height
    # Checked here again, independently of check_case: 0-2 walls, each end at least GAP
    # from the arena's walls, walls GAP apart, nothing inside a wall.
    assert 0 <= len(cfg.walls) <= 2
    for wall in cfg.walls:
        for x, y in (wall.start, wall.end):
            assert min(x, y, w - x, h - y) >= GAP
    if len(cfg.walls) == 2:
        a, b = cfg.walls
        assert min(dist_point_segment(p, b.start, b.end) for p in (a.start, a.end)) >= GAP
    World(cfg)  # the simulator's own checks: nothing inside a wall, all in the arena
    oracle = Oracle(cfg)
    for p in case.targets.values():
        assert oracle.path(case.start, p) is not None  # reachable
    near, far = sorted(case.targets.values(), key=lambda p: math.dist(case.start, p))
    ratio = math.dist(case.start, near) / math.dist(case.start, far)
    if family == "B":
        assert case.critical is not None and case.time_to_start is not None
        crit = case.targets[case.critical]
        assert crit == far and 1.2 <= 1 / ratio <= 2.0 + 1e-9
        assert 3.0 <= case.time_to_start <= 8.0
    if family == "C":
        assert case.clear and ratio < 0.6
        assert case.green is not None
        assert math.dist(case.green, case.start) > DISCOVERY_RANGE


def test_same_seed_same_case_other_seed_other_case() -> None:
    assert generate("A", 1, 3) == generate("A", 1, 3)
    assert generate("A", 1, 3).world != generate("A", 2, 3).world
    assert generate("A", 1, 3).world != generate("A", 1, 4).world


def test_families_mix_walls_across_the_way_and_clear_cases() -> None:
    cases = [generate("A", 1, i) for i in range(60)]
    walls = {len(c.world.walls) for c in cases}
    assert walls == {0, 1, 2}
    assert sum(bool(c.blocked) for c in cases) >= 20  # some walls across the straight way
    clear = sum(c.clear for c in cases)
    assert 30 <= clear <= 55  # three in four are clear cases, the rest are not


def _with(case: Case, **update: object) -> Case:
    return Case(case.family, case.seed, case.index, case.world.model_copy(update=update),
                case.goals, case.discovery, case.critical, case.time_to_start, case.clear,
                case.blocked)


def test_check_case_names_what_is_wrong() -> None:
    case = generate("A", 1, 1)
    cfg = case.world
    w, h = cfg.arena.width, cfg.arena.height
    x, y = case.targets["red"]
    # A wall over a target, and one whose end leaves a gap narrower than GAP.
    over = Wall(start=(x - 1.0, y), end=(x + 1.0, y))
    assert any("too close to target red" in p for p in check_case(_with(case, walls=(over,))))
    narrow = Wall(start=(0.5, h / 2), end=(2.5, h / 2))
    assert any("less than" in p for p in check_case(_with(case, walls=(narrow,))))
    boxed = tuple(Target(name=t.name, color=t.color, x=w - 0.1, y=t.y) for t in cfg.targets)
    assert any("not free" in p for p in check_case(_with(case, targets=boxed)))


def test_b_rejects_a_critical_target_that_is_not_1_2_to_2_times_farther() -> None:
    case = generate("B", 1, 0)
    assert check_case(case) == []
    swapped = Case("B", 1, 0, case.world, case.goals, critical=next(
        n for n in case.targets if n != case.critical), time_to_start=5.0)
    assert any("farther, not 1.2-2x" in p for p in check_case(swapped))


def test_written_files_load_and_run_as_the_evaluator_runs_them(tmp_path: Path) -> None:
    """The world and deployment files are those of the case: the runtime's loader
    accepts them and its in-process run awards what the evaluator's run awards."""
    assert main(["--family", "C", "--seed", "1", "--index", "4", "--out", str(tmp_path)]) == 0
    case = generate("C", 1, 4)
    world = tmp_path / f"{case.name}-world.yaml"
    assert parse_world_config(world.read_text(), str(world)) == case.world
    assert world_yaml(case) == world.read_text()
    dep = tmp_path / f"{case.name}.yaml"
    assert deployment_yaml(case, world.name) == dep.read_text()
    by_plan = run_plan(load_deployment(dep), max_cycles=150)
    goals, rules = case_goals(case)
    direct = run_in_process(World(case.world), goals, rules, max_cycles=150)
    assert [r.auctions for r in by_plan.results] == [r.auctions for r in direct.results]


@pytest.mark.parametrize("family", FAMILIES)
def test_deployment_goals_are_the_paper_experiments_goals(family: str) -> None:
    case = generate(family, 1, 2)
    goals, rules = case_goals(case)
    names = [g.name for g in goals]
    assert names[:2] == ["visit_blue", "visit_red"]
    assert len(rules) == (1 if family == "C" else 0)
    tts = {g.name: g.behavior.time_to_start for g in goals[:2]}  # type: ignore[attr-defined]
    if family == "B":
        assert tts[f"visit_{case.critical}"] == case.time_to_start
        assert sorted(tts.values())[1] == 60.0
    else:
        assert set(tts.values()) == {60.0}


@pytest.mark.parametrize(("family", "index"), [("A", 5), ("C", 3)])
def test_generated_worlds_award_the_same_in_both_act_modes(family: str, index: int,
                                                           tmp_path: Path) -> None:
    """The new go-to, smart wander and centre-on-colour remember only what the snapshots
    show (never whether they won), so offering commands with the requests changes no
    award and no applied command (A 5 goes round a wall through a narrow gap)."""
    import yaml

    from distarch import ActMode
    from distarch.runtime.deployment import parse_deployment
    from distarch.runtime.reference import run_reference

    case = generate(family, 1, index)
    (tmp_path / "world.yaml").write_text(world_yaml(case))
    spec = yaml.safe_load(deployment_yaml(case, "world.yaml"))
    out = []
    for act in (ActMode.AFTER_AWARD, ActMode.WITH_REQUESTS):
        spec["cycle"] = dict(spec["cycle"], act=act.value, max_cycles=250)
        plan = parse_deployment(yaml.safe_dump(spec), str(tmp_path / "d.yaml"), tmp_path)
        out.append([(dict(r.awards), {m: (c.behavior, c.via) for m, c in r.applied.items()})
                    for r in run_reference(plan)])
    assert len(out[0]) > 100
    assert out[1] == out[0]
