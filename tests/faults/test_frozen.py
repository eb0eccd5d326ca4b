"""Hosts frozen (SIGSTOP) while cycles run, then thawed (SIGCONT).

Shorter than the lease (500 ms) the deployment is only slow: the clock waits for
the frozen host's requests and nothing is left out. Longer, its links expire: it is
left out and declared gone, the rivals win, and once thawed it rejoins under a new
epoch; what it sends for its old cycles is refused as stale, never applied. A frozen
clock: the others ride it out (under a phase timeout), and the run recovers.
"""

from __future__ import annotations

import asyncio
import itertools
import signal
import time
from pathlib import Path

import pytest

from distarch.record.reader import read_record
from distarch.testing import start_deployment

from .fault_helpers import corridor, figure, host_processes, write_deployment

PACED = {"type": "tests.faults.fault_behaviors:PacedCorridor", "params": {"pace": 0.005}}


def longest_cycle(reports: list) -> float:  # type: ignore[type-arg]
    return max(b.tick_wall - a.tick_wall for a, b in itertools.pairwise(reports))


@pytest.mark.asyncio
async def test_frozen_shorter_than_the_lease_is_only_slow(tmp_path: Path) -> None:
    freeze = 0.2
    path = write_deployment(tmp_path, corridor(far=True, devices=PACED))
    async with start_deployment(path, transport="zenoh", processes=True) as dep:
        await dep.step(5)
        stepping = asyncio.create_task(dep.step(150))
        await dep.clock.wait_report(20)
        dep.signal("nav2", signal.SIGSTOP)
        await asyncio.sleep(freeze)  # the fault: how long it stays frozen
        dep.signal("nav2", signal.SIGCONT)
        await stepping
        reports = list(dep.reports)
        stats = dep.clock.statistics()
    assert not any(r.gone or r.joined or r.missed for r in reports)
    assert all("nav2" in r.members for r in reports)
    assert stats.stale_messages == 0 and not stats.rejected_messages
    slowest = longest_cycle(reports)
    assert slowest > freeze * 0.5  # the clock did wait for it
    test = "test_frozen::test_frozen_shorter_than_the_lease_is_only_slow"
    fault = "behavior host SIGSTOP 0.2 s (< lease 0.5 s)"
    figure(fault, "longest cycle (the clock waits)", slowest, "s", test)
    lost = sum(bool(r.gone or r.joined or r.missed) for r in reports)
    figure(fault, "hosts declared gone, joined or missed", lost, "cycles", test)


@pytest.mark.asyncio
async def test_frozen_longer_than_the_lease_rejoins_as_a_new_epoch(tmp_path: Path) -> None:
    freeze = 1.5
    path = write_deployment(tmp_path, corridor(far=True, devices=PACED))
    async with start_deployment(path, transport="zenoh", processes=True) as dep:
        await dep.step(5)
        stepping = asyncio.create_task(dep.step(100_000))
        await dep.clock.wait_report(20)
        t_stop = time.monotonic()
        dep.signal("nav2", signal.SIGSTOP)
        await asyncio.sleep(freeze)  # the fault: how long it stays frozen
        dep.signal("nav2", signal.SIGCONT)
        t_cont = time.monotonic()
        stale_before = dep.clock.statistics().stale_messages
        await dep.wait_alive("nav2")
        while not any("nav2" in r.joined for r in dep.reports):
            await asyncio.wait([stepping], timeout=0.05)
        t_back = time.monotonic()
        dep.clock.stop("test over")
        with pytest.raises(Exception, match="run stopped"):
            await stepping
        reports = list(dep.reports)
        stats = dep.clock.statistics()
    missed = next(r for r in reports if "nav2" in r.missed.get("requests", ()))
    gone = next(r for r in reports if "nav2" in r.gone)
    back = next(r for r in reports if "nav2" in r.joined)
    assert gone.cycle == missed.cycle + 1
    # The cycle that waited for the frozen host ended when its token went (a lease).
    declared = gone.tick_wall - t_stop
    assert 0.2 < declared < 1.5 + 0.5, declared
    for r in reports[gone.cycle : back.cycle]:
        assert "nav2" not in r.members
        assert r.owners.get("motor") != "go_to_blue"
        assert all(b.behavior != "go_to_blue" for b in r.auctions["motor"].bids)
    after = reports[back.cycle :]
    assert after and all("nav2" in r.members for r in after)
    assert any(b.behavior == "go_to_blue" for r in after for b in r.auctions["motor"].bids)
    assert [r.cycle for r in reports] == list(range(len(reports)))
    test = "test_frozen::test_frozen_longer_than_the_lease_rejoins_as_a_new_epoch"
    fault = "behavior host SIGSTOP 1.5 s (> lease)"
    figure(fault, "freeze to declared gone", declared, "s", test)
    figure(fault, "thaw to rejoined (new epoch)", t_back - t_cont, "s", test)
    figure(fault, "cycles without it", back.cycle - gone.cycle, "cycles", test)
    figure(
        fault, "stale messages refused after thaw", stats.stale_messages - stale_before, "", test
    )


@pytest.mark.asyncio
async def test_frozen_clock_the_others_ride_it_out(tmp_path: Path) -> None:
    """The clock (robot) frozen longer than the lease, shorter than the phase timeout:
    no host fails; the run goes on, everyone rejoins; the record has every cycle."""
    freeze = 1.5
    spec = corridor(
        far=True,
        devices={**PACED, "params": {"pace": 0.01}},
        cycle={"phase_timeout": 4.0, "max_cycles": None, "until": "never"},
    )
    path = write_deployment(tmp_path, spec)
    hosts = ["robot", "nav", "nav2", "vision"]
    rec_path = tmp_path / "run.mcap"
    async with host_processes(path, hosts, tmp_path, record=rec_path) as (procs, watch):
        await watch.wait("robot", True)
        t_stop = time.monotonic()
        procs["robot"].signal(signal.SIGSTOP)
        await asyncio.sleep(freeze)  # the fault
        procs["robot"].signal(signal.SIGCONT)
        await watch.wait("robot", True, timeout=10)
        # Recovered: every behavior host bids again (read from the growing record).
        deadline = time.monotonic() + 15
        while True:
            rec = read_record(rec_path)
            tail = rec.cycles[-1] if rec.cycles else None
            if tail is not None and tail.marker.wall is not None:
                bidders = {b.behavior for a in tail.auctions.values() for b in a.bids}
                # Past the freeze (the clock's cycles go on), everyone bids again. (A
                # thawed clock used to hear nobody again: its queue of samples from
                # Zenoh stalled; see _Bridge.heal.)
                past = (tail.marker.wall or 0) > (rec.cycles[0].marker.wall or 0) + freeze
                if bidders == {"go_to_red", "go_to_blue", "sweep_camera"} and past:
                    break
            left = deadline - time.monotonic()
            assert left > 0, "the run did not recover"
            try:  # the clock's next tick: one more cycle in the record to look at
                await watch.wait_cycle(watch.last_tick + 1, timeout=left)
            except TimeoutError:
                raise AssertionError("the run did not recover") from None
        t_back = time.monotonic()
        failed = sum(procs[h].proc.returncode is not None for h in hosts)
        for h in hosts:
            assert procs[h].proc.returncode is None, procs[h].output()
    assert [c.cycle for c in rec.cycles] == list(range(len(rec.cycles)))
    # What was sent while the clock's links were down was asked for again, not waited
    # for: no cycle lasted the freeze plus a phase timeout (it used to, now and then).
    walls = [c.marker.wall or 0.0 for c in rec.cycles]
    longest = max(b - a for a, b in itertools.pairwise(walls))
    assert longest < freeze + 1.5, longest
    test = "test_frozen::test_frozen_clock_the_others_ride_it_out"
    fault = "clock host SIGSTOP 1.5 s (> lease, < phase timeout)"
    figure(fault, "freeze to every host bidding again", t_back - t_stop, "s", test)
    figure(fault, "longest cycle (phase timeout 4 s)", longest, "s", test)
    figure(fault, "hosts that failed", failed, "hosts", test)
