"""The pytest harness (distarch.testing): step a deployment, change its goals."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from distarch import Snapshot
from distarch.runtime.deployment import load_deployment
from distarch.testing import start_deployment

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
CORRIDOR = DEPLOY / "corridor.yaml"

NEW_GOAL = {
    "name": "visit_far",
    "condition": {"type": "corridor_at", "params": {"x": 6.0}},
    "latch": True,
    "behavior": {"type": "corridor_go_to", "params": {"target": 6.0}},
    "behavior_name": "go_to_far",
}


def reference(path: Path, cycles: int, add_at: int | None = None, host: str = "nav"):
    """The in-process engine, with NEW_GOAL added at ``add_at`` as the clock would."""
    plan = load_deployment(path)
    engine, devices = plan.engine()
    (world,) = devices
    step = plan.layout().cycle.step
    out = []
    for n in range(cycles):
        if n == add_at:
            engine.goals.add_goal(plan.goal_builder(NEW_GOAL), position=1_000_001, join_cycle=n)
        r = engine.step(Snapshot(n, n * step, world.readings()))
        for m in ("motor", "camera"):
            if m in r.applied:
                world.apply(m, r.applied[m].payload)
            else:
                world.idle(m)
        world.step(step)
        out.append(r)
    return out


@pytest.mark.asyncio
async def test_memory_harness_steps_cycle_by_cycle(distarch_deployment) -> None:
    async with distarch_deployment(CORRIDOR, transport="memory") as dep:
        first = await dep.step()
        assert first.cycle == 0
        assert first.auctions["motor"].winner == "go_to_blue"
        last = await dep.step(9)
        assert last.cycle == 9
        assert [r.cycle for r in dep.reports] == list(range(10))


@pytest.mark.asyncio
async def test_a_goal_added_at_a_named_cycle_joins_there_deterministically() -> None:
    ref = reference(CORRIDOR, 60, add_at=15)
    async with start_deployment(CORRIDOR, transport="memory") as dep:
        await dep.step(5)
        reply = await dep.add_goal(NEW_GOAL, host="nav", at_cycle=15)
        assert reply.ok and reply.cycle == 15, reply.detail
        await dep.step(55)
        got = dep.reports
    assert [r.auctions for r in got] == [dict(r.auctions) for r in ref]
    added = [(e.goal, r.cycle) for r in got for e in r.events if e.event == "added"]
    assert ("visit_far", 15) in added


@pytest.mark.asyncio
async def test_goal_changes_are_checked_and_listed() -> None:
    async with start_deployment(CORRIDOR, transport="memory") as dep:
        await dep.step(2)
        bad = await dep.add_goal({"name": "x", "behavior": {"type": "nope"}})
        assert not bad.ok and "unknown behavior type 'nope'" in bad.detail
        late = await dep.add_goal(NEW_GOAL, at_cycle=0)
        assert not late.ok and "already started" in late.detail
        assert not (await dep.remove_goal("no_such_goal")).ok
        listing = await dep.operator.list()
        assert {g.goal for g in listing.goals} >= {"visit_red", "visit_blue", "sweep"}
        ok = await dep.remove_goal("visit_red")
        assert ok.ok
        await dep.step(3)
        assert all(b.behavior != "go_to_red" for b in dep.reports[-1].auctions["motor"].bids)


@pytest.mark.asyncio
async def test_zenoh_harness_with_hosts_as_processes_matches_the_engine() -> None:
    ref = reference(CORRIDOR, 30)
    async with start_deployment(CORRIDOR, transport="zenoh", processes=True) as dep:
        await dep.step(30)
        got = dep.reports
    assert [r.auctions for r in got] == [dict(r.auctions) for r in ref]


@pytest.mark.asyncio
@pytest.mark.parametrize("act", ["after_award", "with_requests"])
async def test_custom_activation_across_hosts_matches_the_engine(tmp_path: Path, act: str) -> None:
    spec = yaml.safe_load(CORRIDOR.read_text())
    spec["cycle"] = dict(spec["cycle"], act=act)
    nav = spec["hosts"][1]
    nav["goals"][0]["behavior"]["type"] = "tests.runtime.behaviors_for_tests:Eager"
    spec["plugins"] = ["tests.runtime.behaviors_for_tests"]
    path = tmp_path / "custom.yaml"
    path.write_text(yaml.safe_dump(spec))
    plan = load_deployment(path)
    ref = reference(path, 40)
    assert any(b.custom for r in ref for b in r.auctions["motor"].bids)
    async with start_deployment(path, transport="memory") as dep:
        await dep.step(40)
        got = dep.reports
    assert [r.auctions for r in got] == [dict(r.auctions) for r in ref]
    assert [{m: c.behavior for m, c in r.applied.items()} for r in got] == [
        {m: c.behavior for m, c in r.applied.items()} for r in ref
    ]
    assert plan.name == "corridor" and plan.layout().cycle.act.value == act
