"""A recorder that never stops, for the crash test: the corridor robot heading for a
target it never reaches, one cycle recorded after another; after each cycle is
written it prints the cycle's number (flushed), so the test knows what is on disk.

Run as ``python _writer_proc.py RECORD.mcap``; it runs until it is killed.
"""

from __future__ import annotations

import sys

from distarch.engine import Engine
from distarch.examples.corridor import Corridor, GoTo1D, SweepCamera, at
from distarch.goals import Goal
from distarch.record.writer import RunRecorder


def main(path: str) -> None:
    goals = [
        Goal("visit_far", GoTo1D("go_to_far", 1e9), at(1e9), latch=True),
        Goal("visit_back", GoTo1D("go_to_back", -1e9), at(-1e9), latch=True),
        Goal("sweep", SweepCamera()),
    ]
    engine = Engine(goals, mutexes=["motor", "camera"])
    world = Corridor()
    rec = RunRecorder(path, deployment="endless", meta={"mutexes": ["motor", "camera"]})
    n = 0
    while True:
        snap = world.snapshot(n)
        result = engine.step(snap)
        rec.record_engine_cycle(result, snap.readings)
        print(n, flush=True)
        world.apply_result(result)
        n += 1


if __name__ == "__main__":
    main(sys.argv[1])
