"""``python -m sim.bench`` measures the whole in-process run's speed too."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from sim import bench
from sim.world import World


def test_whole_run_figures_agree_with_the_world_and_a_stopwatch(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The figures, checked against what the bench does not compute itself: the worlds'
    # own clocks and step counts (seen from outside, by wrapping World.step) and a
    # stopwatch around the call.
    worlds: list[World] = []
    steps: list[float] = []
    original = World.step

    def counting(self: World, dt: float | None = None) -> None:
        if not worlds or worlds[-1] is not self:
            worlds.append(self)
        steps.append(self.dt if dt is None else dt)
        original(self, dt)

    monkeypatch.setattr(World, "step", counting)
    t0 = time.perf_counter()
    fig = bench.whole_run(bench.DEFAULT_DEPLOYMENT, repeat=1)
    elapsed = time.perf_counter() - t0
    (world,) = worlds  # one run, one world
    assert fig["finished"]
    assert fig["cycles"] == len(steps) > 100  # one world step per cycle
    assert set(steps) == {fig["step_s"]}
    assert fig["simulated_s"] == pytest.approx(world.t, abs=0.01)
    assert 0 < fig["wall_s"] <= elapsed
    assert fig["sim_to_wall_speed"] >= world.t / elapsed * 0.99
    assert fig["sim_to_wall_speed"] > 1.0  # faster than real time, by far


def test_bench_writes_the_whole_run_to_its_json(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bench, "_best_us", lambda fn, number, repeat=5: 1.0)
    monkeypatch.setattr(bench, "whole_run", lambda dep, repeat=3: {"sim_to_wall_speed": 9.9})
    out = tmp_path / "b.json"
    assert bench.main(["--out", str(out)]) == 0
    assert json.loads(out.read_text())["whole_run"] == {"sim_to_wall_speed": 9.9}
