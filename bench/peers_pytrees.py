"""The in-process reference engine beside py_trees, the in-process peer users know.

distarch: :class:`~distarch.engine.Engine` with ``--behaviors`` (20) standing goals, each
a :class:`bench.stubs.StubSeek` on one of ``--mutexes`` (3) stub actuators
(:class:`bench.stubs.StubDevices`), behavior ``j`` on mutex ``m<j % mutexes>``, as
bench/deployments.py spreads them. One cycle = ``Engine.step(snapshot)``: every goal
evaluated, every behavior's request, the maxima, one auction per mutex, ``act`` for the
winners and the gate.

py_trees: a tree of as many leaves, each a seek behaviour with the same arithmetic
(read its actuator's position, distance to its target, command a speed), in
``BehaviourTree.tick()``. Two trees, both reported:

- ``selector``: a ``Parallel`` root over one ``Selector`` per actuator (arbitration by
  priority, py_trees' idiom); a leaf at its target fails and lets the next one run, so
  a tick usually runs one leaf per actuator. Leaves read and write the blackboard
  (``selector-blackboard``, idiomatic) or plain Python objects (``selector``, the
  cheapest a py_trees tree can be).
- ``parallel``: a ``Parallel`` root over all the leaves, every leaf ticked every tick
  (the work distarch does: every behavior evaluated every cycle), no arbitration.

Both sides drive the same stub world between cycles, outside the timed call. Timed:
``engine.step`` vs ``tree.tick`` alone, per cycle (``perf_counter_ns``); cycles/s =
1 / mean. Variants alternate over ``--rounds`` rounds; the summary takes medians over
rounds (the machine is shared).

    python -m bench.peers_pytrees --quick --out pytrees.json
"""

from __future__ import annotations

import argparse
import gc
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from bench.stubs import StubCommand, StubDevices, StubSeek, device_of  # noqa: E402
from distarch.behavior import Snapshot  # noqa: E402
from distarch.engine import Engine  # noqa: E402
from distarch.goals import Goal  # noqa: E402

TREES = ("selector", "selector-blackboard", "parallel")


def _targets(behaviors: int, mutexes: int) -> list[tuple[str, float]]:
    """(mutex, target) of behavior j, exactly as bench/deployments.py spreads them."""
    out = []
    for j in range(behaviors):
        target = (1 + j // mutexes) * (1.0 if j % 2 == 0 else -1.0)
        out.append((f"m{j % mutexes}", target))
    return out


def _stats(ns: list[int]) -> dict[str, float]:
    s = sorted(ns)
    mean = statistics.fmean(s) / 1e3
    return {
        "cycles": len(s),
        "cycles_per_s": 1e6 / mean if mean > 0 else 0.0,
        "mean_us": mean,
        "median_us": statistics.median(s) / 1e3,
        "p99_us": s[min(len(s) - 1, int(len(s) * 0.99))] / 1e3,
    }


def run_engine(behaviors: int, mutexes: int, cycles: int, warmup: int) -> dict[str, Any]:
    """``Engine.step`` per cycle, on the stub world."""
    ms = [f"m{i}" for i in range(mutexes)]
    goals = [
        Goal(f"g{j}", StubSeek(f"seek{j}", m, target, speed=0.5))
        for j, (m, target) in enumerate(_targets(behaviors, mutexes))
    ]
    engine = Engine(goals, mutexes=ms)
    world = StubDevices(ms)
    times: list[int] = []
    changes = 0
    last: dict[str, str | None] = {}
    clock = time.perf_counter_ns
    for n in range(warmup + cycles):
        snap = Snapshot(n, n * 0.1, world.readings())
        t0 = clock()
        res = engine.step(snap)
        t1 = clock()
        for m, c in res.applied.items():
            world.apply(m, c.payload)
        world.step(0.1)
        if n >= warmup:
            times.append(t1 - t0)
            aw = res.awards
            changes += aw != last
            last = aw
    out = _stats(times)
    out["award_changes"] = changes
    return out


def _pytrees_tree(kind: str, behaviors: int, mutexes: int, world: StubDevices) -> tuple[Any, Any]:
    """(tree, per-tick hook that publishes the snapshot) for one tree kind."""
    import py_trees
    from py_trees.common import Status

    bb = kind.endswith("blackboard")
    writer = None
    if bb:
        py_trees.blackboard.Blackboard.enable_activity_stream(False)
        writer = py_trees.blackboard.Client(name="world")
        for m in world.x:
            writer.register_key(key=device_of(m), access=py_trees.common.Access.WRITE)
            writer.register_key(key=f"cmd_{m}", access=py_trees.common.Access.WRITE)

    commands: dict[str, StubCommand] = {}

    class Seek(py_trees.behaviour.Behaviour):  # type: ignore[misc]
        def __init__(self, name: str, mutex: str, target: float) -> None:
            super().__init__(name)
            self.mutex, self.target, self.speed = mutex, target, 0.5
            self.dev = device_of(mutex)
            if bb:
                self.bb = self.attach_blackboard_client(name=name)
                self.bb.register_key(key=self.dev, access=py_trees.common.Access.READ)
                self.bb.register_key(key=f"cmd_{mutex}", access=py_trees.common.Access.WRITE)

        def update(self) -> Status:
            x = self.bb.get(self.dev) if bb else world.x[self.mutex]
            if abs(self.target - x) < 0.05:
                return Status.FAILURE  # at the target: let the next one have it
            cmd = StubCommand(self.speed if self.target > x else -self.speed)
            if bb:
                self.bb.set(f"cmd_{self.mutex}", cmd)
            else:
                commands[self.mutex] = cmd
            return Status.RUNNING

    leaves = [Seek(f"seek{j}", m, t) for j, (m, t) in enumerate(_targets(behaviors, mutexes))]
    policy = py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=False)
    if kind == "parallel":
        root = py_trees.composites.Parallel("root", policy, children=leaves)
    else:
        sels = []
        for i in range(mutexes):
            mine = [leaf for leaf in leaves if leaf.mutex == f"m{i}"]
            sels.append(py_trees.composites.Selector(f"m{i}", memory=False, children=mine))
        root = py_trees.composites.Parallel("root", policy, children=sels)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup()

    def publish() -> None:
        commands.clear()
        if writer is not None:
            for m, x in world.x.items():
                writer.set(device_of(m), x)
                writer.set(f"cmd_{m}", None)

    def collect() -> dict[str, StubCommand]:
        if writer is None:
            return commands
        out = {}
        for m in world.x:
            c = writer.get(f"cmd_{m}")
            if c is not None:
                out[m] = c
        return out

    return tree, (publish, collect)


def run_pytrees(
    kind: str, behaviors: int, mutexes: int, cycles: int, warmup: int
) -> dict[str, Any]:
    """``BehaviourTree.tick`` per tick, on the stub world."""
    ms = [f"m{i}" for i in range(mutexes)]
    world = StubDevices(ms)
    tree, (publish, collect) = _pytrees_tree(kind, behaviors, mutexes, world)
    times: list[int] = []
    clock = time.perf_counter_ns
    for n in range(warmup + cycles):
        publish()
        t0 = clock()
        tree.tick()
        t1 = clock()
        for m, c in collect().items():
            world.apply(m, c)
        world.step(0.1)
        if n >= warmup:
            times.append(t1 - t0)
    out = _stats(times)
    out["leaves"] = behaviors
    return out


def run(
    behaviors: int = 20, mutexes: int = 3, cycles: int = 5000, warmup: int = 200, rounds: int = 3
) -> dict[str, Any]:
    """Every variant, alternating, ``rounds`` times; the document (JSON-ready)."""
    try:
        from importlib import metadata

        pv = metadata.version("py-trees")
    except Exception:
        pv = None
    res: dict[str, list[dict[str, Any]]] = {"distarch-engine": []}
    if pv is not None:
        res.update({f"py_trees-{k}": [] for k in TREES})
    for _ in range(rounds):
        gc.collect()
        res["distarch-engine"].append(run_engine(behaviors, mutexes, cycles, warmup))
        if pv is not None:
            for k in TREES:
                gc.collect()
                res[f"py_trees-{k}"].append(run_pytrees(k, behaviors, mutexes, cycles, warmup))
    summary: dict[str, Any] = {}
    for name, rs in res.items():
        summary[name] = {
            k: statistics.median(r[k] for r in rs)
            for k in ("cycles_per_s", "mean_us", "median_us", "p99_us")
        }
    eng = summary["distarch-engine"]["cycles_per_s"]
    for k in TREES:
        s = summary.get(f"py_trees-{k}")
        if s:
            summary[f"engine_over_py_trees_{k}"] = eng / s["cycles_per_s"]
    doc = {
        "bench": "peers_pytrees",
        "config": {
            "behaviors": behaviors,
            "mutexes": mutexes,
            "cycles": cycles,
            "warmup": warmup,
            "rounds": rounds,
            "py_trees": pv,
        },
        "summary": summary,
        "rounds": res,
        "target": "engine at 20 behaviors at least as fast as py_trees ticks (ratio >= 1)",
        "meets_target": {
            k: summary[f"engine_over_py_trees_{k}"] >= 1.0
            for k in TREES
            if f"engine_over_py_trees_{k}" in summary
        },
        "error": None if pv is not None else "py-trees not installed: pip install -e .[bench]",
    }
    return doc


def print_table(doc: dict[str, Any]) -> None:
    s = doc["summary"]
    print(
        f"{'in-process, per cycle':28} {'cycles/s':>9} {'mean us':>8} {'median us':>9} {'p99':>7}"
    )
    for name, r in s.items():
        if isinstance(r, dict):
            print(
                f"{name:28} {r['cycles_per_s']:9.0f} {r['mean_us']:8.1f} {r['median_us']:9.1f}"
                f" {r['p99_us']:7.1f}"
            )
    for k in TREES:
        if f"engine_over_py_trees_{k}" in s:
            print(f"engine / py_trees {k:20} {s[f'engine_over_py_trees_{k}']:6.2f}x")
    if doc["error"]:
        print(doc["error"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--behaviors", type=int, default=20)
    p.add_argument("--mutexes", type=int, default=3)
    p.add_argument("--cycles", type=int, default=None)
    p.add_argument("--warmup", type=int, default=200)
    p.add_argument("--rounds", type=int, default=None)
    p.add_argument("--quick", action="store_true", help="2000 cycles, 2 rounds")
    p.add_argument("--out", type=Path)
    a = p.parse_args(argv)
    cycles = a.cycles or (2000 if a.quick else 10000)
    rounds = a.rounds or (2 if a.quick else 5)
    doc = run(a.behaviors, a.mutexes, cycles, min(a.warmup, cycles), rounds)
    print_table(doc)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
