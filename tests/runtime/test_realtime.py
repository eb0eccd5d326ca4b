"""Realtime mode: a slow behavior misses its deadline and is left out; the period holds."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from distarch.testing import start_deployment

PERIOD = 0.1


def deployment(tmp_path: Path, act: str = "after_award", receive: str | None = None) -> Path:
    spec: dict[str, object] = {
        "name": "realtime",
        "plugins": ["tests.runtime.behaviors_for_tests"],
        "cycle": {"mode": "realtime", "period": PERIOD, "deadline": 0.5, "act": act},
        "hosts": [
            {"name": "robot", "devices": {"type": "corridor"}, "mutexes": ["motor"]},
            {
                # Red is closer (2 m) and would win, but its behavior is slow (0.3 s,
                # three periods) in cycles 2 to 6.
                "name": "slow",
                "goals": [
                    {
                        "name": "visit_red",
                        "behavior_name": "go_to_red",
                        "condition": {"type": "corridor_at", "params": {"x": -2.0}},
                        "latch": True,
                        "behavior": {
                            "type": "tests.runtime.behaviors_for_tests:SlowGoTo",
                            "params": {"target": -2.0, "delay": 0.3, "slow_from": 2, "slow_to": 6},
                        },
                    }
                ],
            },
            {
                "name": "fast",
                "goals": [
                    {
                        "name": "visit_blue",
                        "behavior_name": "go_to_blue",
                        "condition": {"type": "corridor_at", "params": {"x": 3.0}},
                        "latch": True,
                        "behavior": {"type": "corridor_go_to", "params": {"target": 3.0}},
                    }
                ],
            },
        ],
    }
    if receive is not None:
        spec["zenoh"] = {"receive": receive}
    path = tmp_path / "realtime.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("act", "receive"),
    [("after_award", None), ("with_requests", None), ("after_award", "channels")],
)
async def test_a_slow_behavior_is_left_out_and_the_period_holds(
    tmp_path: Path, act: str, receive: str | None
) -> None:
    # receive: channels: each host's thread blocks on the channel of the phase it
    # waits for, and the waker must end that block at the phase's deadline.
    path = deployment(tmp_path, act, receive)
    async with start_deployment(path, transport="zenoh", processes=True) as dep:
        await dep.step(40)
        reports = list(dep.reports)
        stats = dep.clock.statistics()
    # The slow host missed the requests deadline, and the rival won those cycles.
    missed = [r for r in reports if "slow" in r.missed.get("requests", ())]
    assert missed, "the slow host never missed a deadline"
    for r in missed:
        if "fast" in r.missed.get("requests", ()):
            continue  # both late (a busy machine, say at start-up): nobody to win
        assert r.auctions["motor"].winner == "go_to_blue"
        assert all(b.behavior != "go_to_red" for b in r.auctions["motor"].bids)
    assert stats.missed.get("requests:slow", 0) == len(missed)
    # Once the robot has left the slow zone, red (closer) bids again and wins.
    assert any(r.auctions["motor"].winner == "go_to_red" for r in reports[len(missed) :])
    # The period held: no tick left more than one period behind its schedule.
    t0 = reports[0].tick_wall
    lateness = [r.tick_wall - t0 - r.cycle * PERIOD for r in reports]
    assert max(lateness) < PERIOD
    assert [r.cycle for r in reports] == list(range(40))
