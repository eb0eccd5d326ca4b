"""Drive the in-process core engine against a simulated world, cycle by cycle.

This is the lockstep loop without any runtime: every cycle ``n`` takes the world's
snapshot as ``Snapshot(n, n * step, readings)``, runs :meth:`distarch.Engine.step`,
applies the applied command of each mutex (and idles the others), and advances the
world by ``step``. Tests and quick experiments use it; the distributed runtime must
give the same awards.

:func:`run_in_process` takes goals built in Python; a deployment file's plan runs by
:func:`distarch.inprocess.run_plan`, which lives above both the runtime and the
simulator: this package imports nothing of the runtime.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from distarch.behavior import Snapshot
from distarch.engine import CycleResult, Engine
from distarch.goals import DiscoveryRule, Goal, GoalEventKind
from sim.deviceset import SimDeviceSet
from sim.world import TrailPoint, World

__all__ = ["InProcessRun", "MetGoal", "drive", "run_in_process"]


@dataclass(frozen=True)
class MetGoal:
    """A goal met during a run: its name, the cycle and the simulated time (s)."""

    goal: str
    cycle: int
    t: float


@dataclass
class InProcessRun:
    """What :func:`run_in_process` did."""

    engine: Engine
    results: list[CycleResult] = field(default_factory=list)
    trail: list[TrailPoint] = field(default_factory=list)
    met: list[MetGoal] = field(default_factory=list)
    """Every goal (user goals and sub-goals) each time it became met, in order."""
    added: list[str] = field(default_factory=list)
    """Goals added during the run (by discovery), in order."""
    finished: bool = False
    """Whether every user goal with a condition was met before ``max_cycles``."""
    step: float = 0.1
    """Simulated seconds per cycle."""
    wall_s: float = 0.0
    """Wall-clock seconds the cycles took (engine, commands and world together)."""

    @property
    def sim_s(self) -> float:
        """Simulated seconds run (cycles x step)."""
        return self.cycles * self.step

    @property
    def speed(self) -> float:
        """Simulated seconds per wall-clock second (``inf`` for an instant run)."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def cycles(self) -> int:
        """The number of cycles run."""
        return len(self.results)

    def first_met(self, goals: Iterable[str] | None = None) -> list[MetGoal]:
        """The first time each goal was met, in order (only ``goals`` if given)."""
        want = None if goals is None else set(goals)
        seen: set[str] = set()
        out: list[MetGoal] = []
        for m in self.met:
            if m.goal in seen or (want is not None and m.goal not in want):
                continue
            seen.add(m.goal)
            out.append(m)
        return out

    def order(self, goals: Iterable[str] | None = None) -> list[str]:
        """Names of :meth:`first_met`."""
        return [m.goal for m in self.first_met(goals)]

    def owners(self, mutex: str) -> list[str | None]:
        """The behavior whose command the actuator behind ``mutex`` applied, per cycle."""
        return [r.owner(mutex) for r in self.results]

    def winners(self, mutex: str) -> list[str | None]:
        """The award winner of ``mutex``, per cycle."""
        return [r.winner(mutex) if mutex in r.auctions else None for r in self.results]

    def switches(self, mutex: str = "motor") -> int:
        """How often the award of ``mutex`` changed hands between two winners (the
        paper's oscillation; cycles with no winner are skipped)."""
        last: str | None = None
        n = 0
        for w in self.winners(mutex):
            if w is None:
                continue
            if last is not None and w != last:
                n += 1
            last = w
        return n


def run_in_process(world: World, goals: Sequence[Goal], discovery: Sequence[DiscoveryRule] = (),
                   *, step: float = 0.1, max_cycles: int = 1500,
                   until_all_met: bool = True, wait_for: Iterable[str] = ()) -> InProcessRun:
    """Run ``goals`` (and ``discovery`` rules) on ``world`` with the in-process engine.

    The engine's mutexes are those of :class:`~sim.deviceset.SimDeviceSet` (motor,
    camera, gripper). With ``until_all_met``, the run stops after the cycle in which
    every user goal that has a condition -- those given and those discovered -- is
    met (standing goals, with no condition, never are); otherwise after
    ``max_cycles`` cycles. ``wait_for`` names more goals to wait for (goals a
    discovery rule is expected to add, or sub-goals).
    """
    devices = SimDeviceSet(world)
    engine = Engine(goals, mutexes=devices.mutexes, discovery=discovery)
    waiting = {g.name for g in goals if g.condition is not None} | set(wait_for)
    given = {g.name for g in goals}

    def done(run: InProcessRun) -> bool:
        return until_all_met and all(engine.goals.is_met(g) for g in waiting | set(run.added))

    return drive(engine, devices, given, step=step, max_cycles=max_cycles, done=done)


def drive(engine: Engine, devices: SimDeviceSet, given: set[str], *, step: float,
           max_cycles: int, done: Callable[[InProcessRun], bool]) -> InProcessRun:
    """The lockstep loop: snapshot, engine step, commands (or idle), world step, until
    ``done`` or ``max_cycles``. ``given``: the user goals given (not discovered)."""
    run = InProcessRun(engine, step=step)
    t0 = time.perf_counter()
    for n in range(max_cycles):
        result = engine.step(Snapshot(n, n * step, devices.readings()))
        run.results.append(result)
        for e in result.events:
            if e.event is GoalEventKind.MET:
                run.met.append(MetGoal(e.goal, e.cycle, e.t))
            elif e.event is GoalEventKind.ADDED and e.goal not in given:
                run.added.append(e.goal)
        for mutex in devices.mutexes:
            cmd = result.applied.get(mutex)
            if cmd is None:
                devices.idle(mutex)
            else:
                devices.apply(mutex, cmd.payload)
        devices.step(step)
        if done(run):
            run.finished = True
            break
    run.wall_s = time.perf_counter() - t0
    run.trail = devices.world.trail
    return run
