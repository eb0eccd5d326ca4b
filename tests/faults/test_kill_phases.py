"""SIGKILL of each kind of host in each phase of a cycle, for real (processes, Zenoh).

A gated behavior (``fault_behaviors``) holds in ``distances`` (the requests phase)
or ``act`` (the act phase) at a chosen cycle, so the kill lands while the cycle is
known to be in that phase; "idle" kills between two cycles (manual clock).

* behavior host: withdrawn from that cycle, declared gone at its end, rivals win;
* a separate mutex host (``camhost``, the camera mutex; the robot drives the camera):
  its mutex has no winner, nothing is applied to the camera; restarted, it serves
  under a new epoch and a replayed message of its old epoch is not taken;
* the clock (also the device host): the other hosts fail with "the clock host
  ... is gone" about a phase timeout later and exit, their tokens gone; the run
  record holds every cycle up to the kill.
"""

from __future__ import annotations

import asyncio
import signal
import time
from pathlib import Path

import pytest

from distarch.record.reader import read_record
from distarch.record.writer import RunRecorder, meta_from_plan
from distarch.runtime import keys
from distarch.runtime import messages as M
from distarch.testing import RunningDeployment, start_deployment

from .fault_helpers import (
    corridor,
    figure,
    host_processes,
    wait_file,
    write_deployment,
)

PHASES = ["idle", "requests", "act"]
HOOK = {"requests": "distances", "act": "act"}
AT = 3  # the cycle the kill lands in


def check_record(path: Path, reports: list) -> None:  # type: ignore[type-arg]
    """The record holds every cycle, each as the clock reported it."""
    rec = read_record(path)
    assert [c.cycle for c in rec.cycles] == [r.cycle for r in reports]
    for c, r in zip(rec.cycles, reports, strict=True):
        assert c.marker.owners == {m: r.owners.get(m) for m in c.marker.owners}
        assert set(c.auctions) == set(r.auctions)


async def kill_in(dep: RunningDeployment, host: str, phase: str, marker: Path) -> tuple[float, ...]:
    """Run the next cycle with ``host`` killed in ``phase`` (the gate's cycle);
    (kill time, cycle end, report)."""
    if phase == "idle":
        t_kill = time.monotonic()
        dep.signal(host, signal.SIGKILL)
        await dep.processes[host].wait()
        report = await dep.step()
        return t_kill, time.monotonic(), report  # type: ignore[return-value]
    step = asyncio.create_task(dep.step())
    await wait_file(marker)
    t_kill = time.monotonic()
    dep.signal(host, signal.SIGKILL)
    (marker.parent / "release").touch()  # a gated rival (if any) goes on
    report = await step
    return t_kill, time.monotonic(), report  # type: ignore[return-value]


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("phase", "receive"), [(p, "loop") for p in PHASES] + [(p, "channels") for p in PHASES]
)
async def test_behavior_host_killed(phase: str, receive: str, tmp_path: Path) -> None:
    gate = {"gate": str(tmp_path), "hook": HOOK.get(phase, "none"), "at_cycle": AT}
    # receive: channels: the clock blocked on a phase's channel hears of the kill
    # through its liveliness watch (the waker's poke), like the loop does.
    path = write_deployment(tmp_path, dict(corridor(nav2=gate), zenoh={"receive": receive}))
    async with start_deployment(path, transport="zenoh", processes=True) as dep:
        rec_path = tmp_path / "run.mcap"
        with RunRecorder(rec_path, deployment=dep.plan.name, meta=meta_from_plan(dep.plan)) as rec:
            dep.clock.on_cycle = rec.write
            r = await dep.step(AT)
            assert r.owners["motor"] == "go_to_blue"
            t_kill, t_end, r3 = await kill_in(
                dep, "nav2", phase, tmp_path / f"go_to_blue.{HOOK.get(phase)}.{AT}"
            )
            after = await dep.step()
            more = await dep.step(5)
        reports = list(dep.reports)
    cyc = r3.cycle
    if phase == "act":
        # The award went out before the kill; no command came, so none was applied:
        # the device host idled the motor.
        assert r3.auctions["motor"].winner == "go_to_blue"
        assert "motor" not in r3.owners
        assert "nav2" in r3.missed["commands"]
    else:
        assert "nav2" in r3.missed["requests"]
        assert r3.auctions["motor"].winner == "go_to_red"
        assert all(b.behavior != "go_to_blue" for b in r3.auctions["motor"].bids)
    assert "nav2" in after.gone and "nav2" not in after.members
    for r in (after, more):
        assert r.owners["motor"] == "go_to_red"
        assert r.owners["camera"] == "sweep_camera"  # the rest of the run goes on
    assert [r.cycle for r in reports] == list(range(len(reports)))
    check_record(rec_path, reports)
    if receive != "loop":
        return  # the figures (docs/faults.md) are the default's
    fault = f"behavior host SIGKILLed ({phase})"
    test = f"test_kill_phases::test_behavior_host_killed[{phase}]"
    figure(fault, "kill to end of that cycle (withdrawn)", t_end - t_kill, "s", test)
    figure(
        fault,
        "cycles without a motor command",
        sum("motor" not in r.owners for r in reports[cyc:]),
        "cycles",
        test,
    )


@pytest.mark.asyncio
@pytest.mark.parametrize("phase", PHASES)
async def test_mutex_host_killed_and_restarted(phase: str, tmp_path: Path) -> None:
    gate = {"gate": str(tmp_path), "hook": HOOK.get(phase, "none"), "at_cycle": -1}
    path = write_deployment(tmp_path, corridor(camhost=True, vision=gate, far=True))
    async with start_deployment(path, transport="zenoh", processes=True) as dep:
        dname = dep.plan.name
        seen: list[M.Message] = []
        sub = dep.operator.transport.subscribe(
            keys.key(dname, "awards", "camhost"), lambda k, p: seen.append(M.decode(p))
        )
        rec_path = tmp_path / "run.mcap"
        with RunRecorder(rec_path, deployment=dname, meta=meta_from_plan(dep.plan)) as rec:
            dep.clock.on_cycle = rec.write
            # (the test's subscription takes a moment to reach camhost)
            r = await dep.wait_for(lambda r: bool(seen), within=5000)
            assert r.owners["camera"] == "sweep_camera"
            at = r.cycle + 1
            (tmp_path / "arm").write_text(str(at))
            t_kill, t_end, r3 = await kill_in(
                dep, "camhost", phase, tmp_path / f"sweep_camera.{HOOK.get(phase)}.{at}"
            )
            assert r3.cycle == at
            # Killed in the act phase, its awards were out: the cycle may end before
            # its token is seen to go, and then the next cycle leaves it out.
            after = await dep.wait_for(lambda r: "camhost" in r.gone, within=2)
            assert after.cycle == at + 1 or phase == "act"
            idle = await dep.step(3)
            # Nobody owns the camera: no award, no command applied; the motor goes on.
            for r in dep.reports[at if phase != "act" else at + 1 :]:
                assert "camera" not in r.auctions
                assert "camera" not in r.owners
                assert "motor" in r.owners
            assert not any(x.command.mutex == "camera" for x in idle.rejected)
            old_epoch = {m.epoch for m in seen}
            assert len(old_epoch) == 1
            # Restarted: it rejoins under a new epoch at a cycle boundary.
            await dep.start_host("camhost")
            await dep.wait_alive("camhost")
            back = await dep.wait_for(lambda r: "camhost" in r.joined, within=5000)
            served = await dep.step()
            assert served.owners["camera"] == "sweep_camera"
            new_epoch = {m.epoch for m in seen} - old_epoch
            assert len(new_epoch) == 1
            # A message of its old epoch, replayed for the next cycle, is not taken:
            # it would give the camera to a behavior that never asked for it.
            old = next(m for m in seen if m.epoch in old_epoch)
            assert isinstance(old, M.Awards)
            forged = old.model_copy(update={"cycle": served.cycle + 1, "winners": {"camera": "x"}})
            rejected_before = dep.clock.statistics().rejected_messages.get("epoch", 0)
            dep.operator.transport.publish(keys.key(dname, "awards", "camhost"), M.encode(forged))
            nxt = await dep.step()
            assert nxt.owners["camera"] == "sweep_camera"
            assert nxt.auctions["camera"].winner == "sweep_camera"
            rejected = dep.clock.statistics().rejected_messages.get("epoch", 0) - rejected_before
            await dep.step()
        sub.close()
        reports = list(dep.reports)
    assert rejected == 1
    assert [r.cycle for r in reports] == list(range(len(reports)))
    check_record(rec_path, reports)
    fault = f"mutex host SIGKILLed ({phase})"
    test = f"test_kill_phases::test_mutex_host_killed_and_restarted[{phase}]"
    figure(fault, "kill to end of that cycle", t_end - t_kill, "s", test)
    figure(
        fault,
        "cycles without a camera command",
        sum("camera" not in r.owners for r in reports),
        "cycles",
        test,
    )
    figure(fault, "cycles from restart to rejoin", back.cycle - idle.cycle, "cycles", test)


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("phase", "receive"),
    [("requests", "loop"), ("act", "loop"), ("any", "loop"), ("any", "channels")],
)
async def test_clock_host_killed(phase: str, receive: str, tmp_path: Path) -> None:
    """The clock (the robot: devices, motor and camera mutexes) dies; everyone fails
    cleanly about a phase timeout later, naming it (``receive: channels`` too: the
    hosts blocked on the tick's channel are woken by the token's going)."""
    timeout = 2.0
    hook = HOOK.get(phase, "distances")
    gate = {"gate": str(tmp_path), "hook": hook, "at_cycle": 20}
    spec = corridor(
        nav2=gate,
        far=True,
        devices={"type": "tests.faults.fault_behaviors:PacedCorridor", "params": {"pace": 0.01}},
        cycle={"phase_timeout": timeout, "max_cycles": None, "until": "never"},
    )
    path = write_deployment(tmp_path, dict(spec, zenoh={"receive": receive}))
    hosts = ["robot", "nav", "nav2", "vision"]
    rec_path = tmp_path / "run.mcap"
    async with host_processes(path, hosts, tmp_path, record=rec_path) as (procs, watch):
        await wait_file(tmp_path / f"go_to_blue.{hook}.20", timeout=60)
        if phase == "any":
            (tmp_path / "release").touch()
            await asyncio.sleep(0.137)  # some moment of the running cycles
        t_kill = time.monotonic()
        procs["robot"].signal(signal.SIGKILL)
        (tmp_path / "release").touch()
        codes = {}
        for h in hosts[1:]:
            codes[h] = await procs[h].wait(timeout + 10)
        exits = {h: procs[h].exited_at - t_kill for h in hosts[1:]}  # type: ignore[operator]
        for h in hosts:
            await watch.wait(h, False, timeout=5)
        token_gone = {h: watch.gone_at(h, t_kill) - t_kill for h in hosts}  # type: ignore[operator]
    for h in hosts[1:]:
        assert codes[h] == 1, procs[h].output()
        assert "the clock host 'robot' is gone" in procs[h].output()
        assert "Traceback" not in procs[h].output()
        # Not before the phase timeout (they ride out a lost link), and not long after.
        assert timeout - 0.1 < exits[h] < timeout + 3.0, exits
    rec = read_record(rec_path)
    assert not rec.complete and rec.cycles
    assert [c.cycle for c in rec.cycles] == list(range(len(rec.cycles)))
    # The kill comes once cycle 20 is open; the clock sends a cycle's tick before it
    # records the cycle before, so cycle 19 may be lost with it (a kill in between).
    assert len(rec.cycles) >= 19
    if receive != "loop":
        return  # the figures (docs/faults.md) are the default's
    fault = f"clock host SIGKILLed ({phase})"
    test = f"test_kill_phases::test_clock_host_killed[{phase}]"
    figure(
        fault, "kill to the other hosts' exit (phase_timeout 2 s)", max(exits.values()), "s", test
    )
    figure(fault, "kill to the last token gone", max(token_gone.values()), "s", test)
    figure(fault, "cycles in the record (cut short, readable)", len(rec.cycles), "cycles", test)
