"""Shared pieces of the record tests: recorded runs, a CLI runner, a record editor."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from distarch.devices import Odometry
from distarch.engine import CycleResult, Engine
from distarch.examples.corridor import Corridor, GoTo1D, SweepCamera, at
from distarch.goals import Goal
from distarch.record.writer import RunRecorder

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "deploy"
WORLDS = DEPLOY / "worlds"


@dataclass(frozen=True)
class CorridorCourse:
    """The corridor run's cycles, worked out from the world, not copied from a run.

    The robot starts at ``Corridor().x`` and moves ``speed * dt`` a cycle (the go-to
    behaviors' speed, the world's step) toward the target its goal's behavior wins.
    The closer target (blue, at 3 m) wins first; a goal is met in the cycle whose
    snapshot has the robot there (the distances are whole steps: it lands exactly);
    then the other goal's behavior drives to red (-5 m). The run ends in the cycle
    the last goal is met.
    """

    blue: int
    red: int
    cycles: int
    step_m: float
    dt: float

    @property
    def path_m(self) -> float:
        return self.step_m * self.red


def corridor_course(blue: float = 3.0, red: float = -5.0) -> CorridorCourse:
    world = Corridor()
    step = GoTo1D("probe", 0.0).speed * world.dt
    first, second = sorted((blue, red), key=lambda x: abs(x - world.x))
    assert first == blue  # what the rest of the derivation assumes
    to_blue = abs(blue - world.x) / step
    to_red = abs(red - blue) / step
    assert to_blue.is_integer() and to_red.is_integer()  # lands exactly on each target
    b = int(to_blue)
    r = b + int(to_red)
    return CorridorCourse(blue=b, red=r, cycles=r + 1, step_m=step, dt=world.dt)


CORRIDOR = corridor_course()


def corridor_goals() -> list[Goal]:
    """The corridor example's goals (as ``distarch demo`` runs them)."""
    return [
        Goal("visit_red", GoTo1D("go_to_red", -5.0), at(-5.0), latch=True),
        Goal("visit_blue", GoTo1D("go_to_blue", 3.0), at(3.0), latch=True),
        Goal("sweep", SweepCamera()),
    ]


def record_corridor(path: Path, max_cycles: int = 200) -> list[CycleResult]:
    """Run the corridor in-process, recording each cycle; the engine's results."""
    engine = Engine(corridor_goals(), mutexes=["motor", "camera"])
    world = Corridor()
    out: list[CycleResult] = []
    with RunRecorder(path, deployment="corridor", meta={"mutexes": ["motor", "camera"]}) as rec:
        for n in range(max_cycles):
            snap = world.snapshot(n)
            result = engine.step(snap)
            rec.record_engine_cycle(result, snap.readings)
            out.append(result)
            world.apply_result(result)
            if engine.goals.is_met("visit_red") and engine.goals.is_met("visit_blue"):
                break
    return out


def record_sim_run(path: Path, run: Any, world_file: Path, deployment: str) -> None:
    """Record an in-process simulator run (:class:`sim.loop.InProcessRun`) after the
    fact: its engine results, and the pose of each cycle from the world's trail."""
    poses = {round(p.t, 6): p for p in run.trail}
    with RunRecorder(path, deployment=deployment, meta={"world": str(world_file)}) as rec:
        for r in run.results:
            p = poses[round(r.t, 6)]
            rec.record_engine_cycle(r, {"position2d": Odometry(p.x, p.y, p.yaw, 0.0, 0.0)})


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``distarch ARGS`` in a subprocess (as a user runs it)."""
    return subprocess.run(
        [sys.executable, "-m", "distarch.cli", *args],
        capture_output=True, text=True, timeout=120, cwd=cwd,
    )


def rewrite(src: Path, dst: Path, edit: Callable[[str, dict[str, Any]], dict[str, Any]]) -> None:
    """Copy the record ``src`` to ``dst`` message by message, passing each message's
    JSON through ``edit(topic, data)`` (an edited copy, as a broken recorder might write)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with src.open("rb") as f_in, dst.open("wb") as f_out:
        reader = make_reader(f_in)
        writer = Writer(f_out)
        writer.start(profile="distarch", library="test")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages():
            assert schema is not None
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
            data = edit(channel.topic, json.loads(message.data))
            writer.add_message(
                channels[channel.id], message.log_time, json.dumps(data).encode(),
                message.publish_time, message.sequence,
            )
        writer.finish()
