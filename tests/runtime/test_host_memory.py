"""The distributed cycle over the in-memory transport matches the in-process engine."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import pytest

from distarch import ActMode, Engine, Goal, GoalSet, MaximaMode
from distarch.examples.corridor import Corridor, GoTo1D, SweepCamera, _visited
from distarch.runtime.host import Host, HostParts
from distarch.runtime.layout import CycleSettings, Layout
from distarch.runtime.memory import MemoryBus

GoalFactory = Callable[[], list[tuple[int, str, Goal]]]


def corridor_goals() -> list[tuple[int, str, Goal]]:
    """(position, host, goal) of the corridor robot, fresh objects each call."""
    return [
        (0, "nav", Goal("visit_red", GoTo1D("go_to_red", -5.0), _visited(-5.0), latch=True)),
        (1, "nav2", Goal("visit_blue", GoTo1D("go_to_blue", 3.0), _visited(3.0), latch=True)),
        (2, "vision", Goal("sweep", SweepCamera())),
    ]


def reference(
    factory: GoalFactory,
    cycles: int,
    maxima: MaximaMode,
    step: float,
    act: ActMode = ActMode.AFTER_AWARD,
):
    engine = Engine(mutexes=["motor", "camera"], maxima=maxima, act=act)
    for pos, _, g in factory():
        engine.goals.add_goal(g, position=pos)
    world = Corridor()
    out = []
    from distarch import Snapshot

    for n in range(cycles):
        r = engine.step(Snapshot(n, n * step, world.readings()))
        for m in ("motor", "camera"):
            if m in r.applied:
                world.apply(m, r.applied[m].payload)
            else:
                world.idle(m)
        world.step(step)
        out.append(r)
    return out


async def distributed(
    factory: GoalFactory,
    cycles: int,
    maxima: MaximaMode,
    step: float,
    mutex_split: bool,
    act: ActMode = ActMode.AFTER_AWARD,
):
    goals = factory()
    behavior_hosts = tuple(sorted({h for _, h, _ in goals}))
    mutex_hosts = (
        {"sim": ("motor",), "cam": ("camera",)} if mutex_split else {"sim": ("motor", "camera")}
    )
    layout = Layout(
        deployment="corridor",
        hosts=("sim", *(("cam",) if mutex_split else ()), *behavior_hosts),
        behavior_hosts=behavior_hosts,
        mutex_hosts=mutex_hosts,
        device_hosts={"sim": ("motor", "camera")},
        clock="sim",
        maxima=maxima,
        cycle=CycleSettings(
            step=step, max_cycles=cycles, until_goals_met=False, phase_timeout=10.0, act=act
        ),
    )
    sets: dict[str, GoalSet] = {h: GoalSet(mutexes=["motor", "camera"]) for h in behavior_hosts}
    for pos, h, g in goals:
        sets[h].add_goal(g, position=pos)
    bus = MemoryBus()
    hosts = [
        Host(
            layout,
            HostParts("sim", auctions=mutex_hosts["sim"], devices=Corridor()),
            bus.transport("sim"),
        )
    ]
    if mutex_split:
        hosts.append(Host(layout, HostParts("cam", auctions=("camera",)), bus.transport("cam")))
    for h in behavior_hosts:
        hosts.append(Host(layout, HostParts(h, goals=sets[h]), bus.transport(h)))
    for h in hosts:
        await h.transport.start()
    async with asyncio.timeout(60):
        async with asyncio.TaskGroup() as tg:
            for h in hosts:
                tg.create_task(h.run())
    return hosts[0].reports


@pytest.mark.asyncio
@pytest.mark.parametrize("mutex_split", [False, True])
@pytest.mark.parametrize("maxima", [MaximaMode.GLOBAL, MaximaMode.PER_MUTEX])
@pytest.mark.parametrize("act", list(ActMode))
async def test_memory_run_matches_the_engine(
    mutex_split: bool, maxima: MaximaMode, act: ActMode
) -> None:
    ref = reference(corridor_goals, 60, maxima, 0.5, act)
    got = await distributed(corridor_goals, 60, maxima, 0.5, mutex_split, act)
    assert len(got) == 60
    for r, d in zip(ref, got, strict=True):
        assert d.auctions == r.auctions, f"cycle {r.cycle}"
        assert {m: c.behavior for m, c in d.applied.items()} == {
            m: c.behavior for m, c in r.applied.items()
        }
    # The run itself is the paper's: blue (closer) first, then red.
    met = [e.goal for d in got for e in d.events if e.event == "met"]
    assert met == ["visit_blue", "visit_red"]


@pytest.mark.asyncio
async def test_the_clock_keeps_only_its_last_reports_but_every_goal_met() -> None:
    goals = corridor_goals()
    layout = Layout(
        deployment="corridor",
        hosts=("sim", "nav"),
        behavior_hosts=("nav",),
        mutex_hosts={"sim": ("motor", "camera")},
        device_hosts={"sim": ("motor", "camera")},
        clock="sim",
        cycle=CycleSettings(step=0.5, max_cycles=60, until_goals_met=False),
    )
    gs = GoalSet(mutexes=["motor", "camera"])
    for pos, _, g in goals:
        gs.add_goal(g, position=pos)
    bus = MemoryBus()
    clock = Host(
        layout,
        HostParts("sim", auctions=("motor", "camera"), devices=Corridor()),
        bus.transport("sim"),
        keep_reports=5,
    )
    nav = Host(layout, HostParts("nav", goals=gs), bus.transport("nav"))
    for h in (clock, nav):
        await h.transport.start()
    async with asyncio.timeout(60), asyncio.TaskGroup() as tg:
        for h in (clock, nav):
            tg.create_task(h.run())
    # A long run does not grow without bound; what the summary needs is kept apart.
    assert [r.cycle for r in clock.reports] == [55, 56, 57, 58, 59]
    assert [e.goal for e in clock.goals_met] == ["visit_blue", "visit_red"]


class ClumsySweep(SweepCamera):
    """A camera sweep whose act fails every third cycle (a behavior's fault in phase 5)."""

    def act(self, snap, owned):  # type: ignore[no-untyped-def]
        if snap.cycle % 3 == 1:
            raise RuntimeError(f"clumsy at cycle {snap.cycle}")
        return super().act(snap, owned)


class TwitchyGoTo(GoTo1D):
    """A go-to whose distances fail at cycle 4 (a fault in phase 1)."""

    def distances(self, snap):  # type: ignore[no-untyped-def]
        if snap.cycle == 4:
            raise ValueError("no distance at cycle 4")
        return super().distances(snap)


def faulty_goals() -> list[tuple[int, str, Goal]]:
    return [
        (0, "nav", Goal("visit_red", TwitchyGoTo("go_to_red", -5.0), _visited(-5.0), latch=True)),
        (1, "nav2", Goal("visit_blue", GoTo1D("go_to_blue", 3.0), _visited(3.0), latch=True)),
        (2, "vision", Goal("sweep", ClumsySweep())),
    ]


@pytest.mark.asyncio
@pytest.mark.parametrize("mutex_split", [False, True])
@pytest.mark.parametrize("act", list(ActMode))
async def test_every_fault_of_a_cycle_is_in_its_report(mutex_split: bool, act: ActMode) -> None:
    """A behavior's fault in act is in the cycle's report, as in the engine's result:
    in the paper's order act comes after the requests went, so the fault travels with
    the commands (it was lost before)."""
    ref = reference(faulty_goals, 20, MaximaMode.GLOBAL, 0.5, act)
    got = await distributed(faulty_goals, 20, MaximaMode.GLOBAL, 0.5, mutex_split, act)

    def faults(results) -> list[list[tuple[int, str, str]]]:  # type: ignore[no-untyped-def]
        return [sorted((f.cycle, f.behavior, f.hook) for f in r.faults) for r in results]

    assert faults(got) == faults(ref)
    hooks = {f.hook for r in got for f in r.faults}
    assert {"act", "distances/counters"} <= hooks, hooks  # both phases' faults were exercised
