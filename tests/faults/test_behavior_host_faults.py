"""A behavior host killed or frozen for real: its requests are withdrawn, the rivals
win, the run goes on, and a restarted host rejoins at a cycle boundary."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from distarch.testing import start_deployment

CORRIDOR = Path(__file__).resolve().parents[2] / "deploy" / "corridor.yaml"


@pytest.mark.asyncio
async def test_killed_behavior_host_is_withdrawn_and_rejoins_when_restarted() -> None:
    async with start_deployment(CORRIDOR, transport="zenoh", processes=True) as dep:
        r = await dep.step(5)
        assert r.auctions["motor"].winner == "go_to_blue"  # nav2's behavior
        dep.signal("nav2", signal.SIGKILL)
        gone = await dep.wait_for(lambda r: "nav2" in r.gone, within=200)
        after = await dep.step()
        assert "nav2" not in after.members
        assert after.auctions["motor"].winner == "go_to_red"
        assert all(b.behavior != "go_to_blue" for b in after.auctions["motor"].bids)
        await dep.start_host("nav2")
        await dep.wait_alive("nav2")
        back = await dep.wait_for(lambda r: "nav2" in r.joined, within=5000)
        assert back.cycle > gone.cycle
        again = await dep.step()
        assert "nav2" in again.members
        assert any(b.behavior == "go_to_blue" for b in again.auctions["motor"].bids)
        assert [r.cycle for r in dep.reports] == list(range(len(dep.reports)))


@pytest.mark.asyncio
async def test_frozen_behavior_host_is_left_out_then_rejoins_as_a_new_epoch() -> None:
    async with start_deployment(CORRIDOR, transport="zenoh", processes=True) as dep:
        await dep.step(5)
        dep.signal("nav2", signal.SIGSTOP)
        gone = await dep.wait_for(lambda r: "nav2" in r.gone, within=200)
        await dep.step(3)
        dep.signal("nav2", signal.SIGCONT)
        await dep.wait_alive("nav2")
        back = await dep.wait_for(lambda r: "nav2" in r.joined, within=5000)
        assert back.cycle > gone.cycle
        # Nothing the frozen process sent for its old cycles was applied.
        assert all(
            r.owners.get("motor") != "go_to_blue" for r in dep.reports[gone.cycle : back.cycle]
        )


@pytest.mark.asyncio
async def test_a_restarted_behavior_host_learns_its_goals_state_from_the_clock() -> None:
    """nav2's visit_blue is met (latched) and a person gave nav2 another goal; nav2 is
    killed and restarted as a new process, which knows only the file: the clock tells
    it what was met and what it was given, so blue is not visited twice and the added
    goal is still there."""
    far = {
        "name": "visit_far",
        "condition": {"type": "corridor_at", "params": {"x": 900.0}},
        "latch": True,
        "behavior": {"type": "corridor_go_to", "params": {"target": 900.0}},
        "behavior_name": "go_to_far",
    }
    async with start_deployment(CORRIDOR, transport="zenoh", processes=True) as dep:
        met = await dep.wait_for(
            lambda r: any(e.goal == "visit_blue" and e.event == "met" for e in r.events),
            within=100,
        )
        reply = await dep.add_goal(far, host="nav2")
        assert reply.ok, reply.detail
        added = await dep.wait_for(
            lambda r: any(b.behavior == "go_to_far" for b in r.auctions["motor"].bids), within=5
        )
        assert added.cycle > met.cycle
        dep.signal("nav2", signal.SIGKILL)
        await dep.wait_for(lambda r: "nav2" in r.gone, within=200)
        await dep.start_host("nav2")
        await dep.wait_alive("nav2")
        back = await dep.wait_for(lambda r: "nav2" in r.joined, within=5000)
        after = [await dep.step() for _ in range(5)]
        states = {g.goal: g.state for g in (await dep.operator.list()).goals}
    # Not met a second time, and its go-to never bid again; the added goal bids again.
    again = [e for r in dep.reports[back.cycle :] for e in r.events if e.goal == "visit_blue"]
    assert not [e for e in again if e.event == "met"], again
    for r in after:
        bidders = {b.behavior for b in r.auctions["motor"].bids}
        assert "go_to_blue" not in bidders
        assert "go_to_far" in bidders
    assert states["visit_blue"] == "met" and states["visit_far"] == "active", states
