"""Realtime: an actuator whose commands stop arriving goes to its safe state in time."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from distarch.testing import start_deployment

CORRIDOR = Path(__file__).resolve().parents[2] / "deploy" / "corridor.yaml"
PERIOD = 0.05


@pytest.mark.asyncio
async def test_stalled_cycles_send_the_motor_to_its_safe_state(tmp_path: Path) -> None:
    spec = yaml.safe_load(CORRIDOR.read_text())
    spec["cycle"] = {"mode": "realtime", "period": PERIOD}
    spec["plugins"] = ["tests.runtime.behaviors_for_tests"]
    spec["hosts"][0]["devices"] = {"type": "tests.runtime.behaviors_for_tests:WatchedCorridor"}
    path = tmp_path / "rt.yaml"
    path.write_text(yaml.safe_dump(spec))
    async with start_deployment(path, transport="memory") as dep:
        await dep.step(10)
        world: Any = dep.clock.parts.devices  # behaviors_for_tests.WatchedCorridor
        assert type(world).__name__ == "WatchedCorridor"
        assert world.v != 0.0  # the winner drives
        last_command = world.applied_at["motor"]
        before = len(world.safe)
        world.motor_safe.clear()
        # The cycles stop (the test does not step): no command comes any more. The
        # watchdog must stop the motor within its max age (two periods) and a check.
        await asyncio.wait_for(world.motor_safe.wait(), 5)
        t_safe = next(t for m, t in world.safe[before:] if m == "motor")
        assert world.v == 0.0
        assert t_safe - last_command < 2 * PERIOD + PERIOD  # max age + one watchdog check
        assert dep.clock.statistics().safe_states >= 1
        assert time.monotonic() - last_command < 5
