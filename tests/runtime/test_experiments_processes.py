"""The paper's three experiments as deployments, every host an OS process over real Zenoh.

For each of ``deploy/visit-two-targets.yaml`` (A), ``deploy/time-critical.yaml`` (B)
and ``deploy/goal-discovery.yaml`` (C) -- hosts ``sim`` (simulator, mutexes, clock),
``nav`` (the go-tos and their smart wanders) and ``vision`` (the camera, and in C the
discovery rule and the goal it adds) -- ``distarch run FILE --record X`` must award,
cycle by cycle for the whole run (a few hundred cycles, step 0.1 s, lockstep), exactly
what :func:`~distarch.runtime.reference.run_reference` awards in one process, and the
experiment's outcome must hold on the record.

The record is an MCAP run record (:mod:`distarch.record`) when the runtime writes one,
else the older JSON lines; the test reads whichever the runtime of the day writes.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from distarch.auction import AuctionResult
from distarch.engine import CycleResult
from distarch.runtime.deployment import load_deployment
from distarch.runtime.messages import AuctionMsg, auction_from_msg
from distarch.runtime.reference import run_reference

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
USER = ("visit_red", "visit_blue", "face_green")
MOTOR_BEHAVIORS = {
    "go_to_red",
    "go_to_blue",
    "center_on_green",
    "smart_wander_red",
    "smart_wander_blue",
}


def _writes_mcap() -> bool:
    """Whether ``--record`` writes an MCAP run record (``distarch.record``)."""
    if importlib.util.find_spec("distarch.record") is None:
        return False
    import distarch.hosts.process as process

    return hasattr(process, "check_record_path")


@dataclass(frozen=True)
class Cycle:
    """What the test compares of one recorded cycle."""

    cycle: int
    auctions: dict[str, AuctionResult]
    applied: dict[str, str]
    """Mutex -> the behavior whose command its actuator applied."""
    met: tuple[str, ...]


def _read(path: Path) -> list[Cycle]:
    if path.suffix == ".mcap":
        from distarch.record.reader import read_record

        rec = read_record(path)
        return [
            Cycle(
                c.cycle,
                dict(c.auctions),
                {m: cmd.behavior for m, cmd in c.applied.items()},
                tuple(e.goal for e in c.events if e.event == "met"),
            )
            for c in rec.cycles
        ]
    out = []
    for line in path.read_text().splitlines():
        d = json.loads(line)
        out.append(
            Cycle(
                d["cycle"],
                {a["mutex"]: auction_from_msg(AuctionMsg.model_validate(a)) for a in d["auctions"]},
                dict(d["applied"]),
                tuple(e["goal"] for e in d["events"] if e["event"] == "met"),
            )
        )
    return out


@dataclass(frozen=True)
class Run:
    """A distributed run and its reference."""

    got: list[Cycle]
    want: list[CycleResult]

    def order(self) -> list[str]:
        """The user goals in the order they were first met."""
        seen: list[str] = []
        for c in self.got:
            seen.extend(g for g in c.met if g in USER and g not in seen)
        return seen


def _run(tmp: Path, deployment: str) -> Run:
    path = DEPLOY / deployment
    record = tmp / ("run.mcap" if _writes_mcap() else "run.jsonl")
    proc = subprocess.run(
        [sys.executable, "-m", "distarch.cli", "run", str(path), "--record", str(record)],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return Run(_read(record), run_reference(load_deployment(path)))


DEPLOYMENTS = {"A": "visit-two-targets.yaml", "B": "time-critical.yaml", "C": "goal-discovery.yaml"}


class Runs:
    """The three experiments, each run once, when a test first asks for it (so each
    test's time limit covers one run, not three: CI's two cores may be busy)."""

    def __init__(self, factory: pytest.TempPathFactory) -> None:
        self._factory = factory
        self._done: dict[str, Run] = {}

    def __getitem__(self, key: str) -> Run:
        if key not in self._done:
            self._done[key] = _run(self._factory.mktemp(key), DEPLOYMENTS[key])
        return self._done[key]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Runs:
    return Runs(tmp_path_factory)


pytestmark = pytest.mark.timeout(300)  # one whole experiment over processes per test


@pytest.mark.parametrize("key", ["A", "B", "C"])
def test_processes_award_what_the_reference_awards(runs: Runs, key: str) -> None:
    run = runs[key]
    assert 200 <= len(run.got) == len(run.want) <= 900
    for got, want in zip(run.got, run.want, strict=True):
        assert got.cycle == want.cycle
        assert got.auctions == dict(want.auctions), f"cycle {want.cycle}"
        assert got.applied == {m: c.behavior for m, c in want.applied.items()}, want.cycle


def test_a_blue_then_red(runs: Runs) -> None:
    assert runs["A"].order() == ["visit_blue", "visit_red"]


def test_b_red_then_blue(runs: Runs) -> None:
    assert runs["B"].order() == ["visit_red", "visit_blue"]


def test_c_green_then_blue_then_red_with_the_camera_beside_the_motor(
    runs: Runs,
) -> None:
    run = runs["C"]
    assert run.order() == ["face_green", "visit_blue", "visit_red"]
    added = [e.goal for r in run.want for e in r.events if e.event == "added" and r.cycle > 0]
    assert added == ["face_green"]
    camera = [c.applied.get("camera") for c in run.got]
    motor = [c.applied.get("motor") for c in run.got]
    assert {"swivel_camera_green", "center_camera_green"} <= set(camera)
    assert set(motor) - {None} <= MOTOR_BEHAVIORS
    assert "center_on_green" in motor
    # The camera behaviors own the camera in every cycle the motor behaviors own the motor.
    assert all(c is not None for m, c in zip(motor, camera, strict=True) if m is not None)
