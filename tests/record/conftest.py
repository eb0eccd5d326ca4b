"""Recorded runs shared by the record tests (each made once per session)."""

from __future__ import annotations

from pathlib import Path

import pytest

from distarch.behaviors import visit_target_goal
from sim.loop import InProcessRun, run_in_process
from sim.world import World

from .helpers import DEPLOY, WORLDS, cli, record_sim_run


@pytest.fixture(scope="session")
def corridor_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``distarch run deploy/corridor.yaml --out DIR``: the record's directory and the
    launcher's output (every host an OS process over Zenoh)."""
    out = tmp_path_factory.mktemp("corridor")
    proc = cli("run", str(DEPLOY / "corridor.yaml"), "--out", str(out))
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, proc.stdout


@pytest.fixture(scope="session")
def sim_a(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, InProcessRun]:
    """Experiment A (visit red and blue) in-process on the simulator, recorded."""
    world = WORLDS / "two-targets.yaml"
    goals = [visit_target_goal("red", 8.5, 2.0), visit_target_goal("blue", 5.0, 6.0)]
    run = run_in_process(World.from_file(world), goals, max_cycles=900)
    path = tmp_path_factory.mktemp("sim-a") / "run.mcap"
    record_sim_run(path, run, world, "experiment-a")
    return path, run
