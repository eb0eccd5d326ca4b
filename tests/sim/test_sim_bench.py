"""``python -m sim.bench`` measures the whole in-process run's speed too."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim import bench


def test_whole_run_speed_of_experiment_c() -> None:
    fig = bench.whole_run(bench.DEFAULT_DEPLOYMENT, repeat=1)
    assert fig["finished"] and fig["cycles"] > 100
    assert fig["simulated_s"] == round(fig["cycles"] * fig["step_s"], 2)
    assert fig["sim_to_wall_speed"] > 1.0  # faster than real time, by far


def test_bench_writes_the_whole_run_to_its_json(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bench, "_best_us", lambda fn, number, repeat=5: 1.0)
    monkeypatch.setattr(bench, "whole_run", lambda dep, repeat=3: {"sim_to_wall_speed": 9.9})
    out = tmp_path / "b.json"
    assert bench.main(["--out", str(out)]) == 0
    assert json.loads(out.read_text())["whole_run"] == {"sim_to_wall_speed": 9.9}
