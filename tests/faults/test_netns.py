"""Two hosts on network addresses of their own: Linux network namespaces joined by a
veth pair, made (and deleted) by the test. The robot (clock, devices, the motor
mutex; it records the run) listens on its 10.x address in one namespace, the
behavior host connects to it from the other. The link is cut (link down), then
blackholed (a route), then starved (a tbf qdisc that drops), each time restored:
the behavior host is declared gone about a lease later, the motor has no owner (the
robot stops), and once the link is back the host rejoins and drives again.

Observed through the run record, read while it grows. Traffic only ever goes to
addresses inside the namespaces this test made. Needs root (skipped otherwise).
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from distarch.record.reader import CycleRecord, RecordError, read_record

from .fault_helpers import BEHAVIORS, figure, go_to, spawn_host, write_deployment

PACE = 0.02


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=10)


def tc(*args: str) -> None:
    if shutil.which("tc") is None:
        pytest.skip("tc (iproute2) is not installed")
    subprocess.run(["tc", *args], check=True, capture_output=True, timeout=10)


@contextlib.contextmanager
def namespaces() -> Iterator[tuple[str, str, str, str]]:
    """Two namespaces joined by a veth pair: (ns A, ns B, address A, address B)."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and iproute2 (ip)")
    tag = f"{os.getpid() % 100000}"
    a, b = f"dfa{tag}", f"dfb{tag}"
    net = 20 + os.getpid() % 200
    addr_a, addr_b = f"10.77.{net}.1", f"10.77.{net}.2"
    try:
        ip("netns", "add", a)
    except (subprocess.CalledProcessError, OSError) as e:
        pytest.skip(f"ip netns add failed: {getattr(e, 'stderr', b'').decode().strip() or e}")
    try:
        ip("netns", "add", b)
        ip("link", "add", f"va{tag}", "type", "veth", "peer", "name", f"vb{tag}")
        ip("link", "set", f"va{tag}", "netns", a)
        ip("link", "set", f"vb{tag}", "netns", b)
        ip("-n", a, "addr", "add", f"{addr_a}/24", "dev", f"va{tag}")
        ip("-n", b, "addr", "add", f"{addr_b}/24", "dev", f"vb{tag}")
        for ns, dev in ((a, f"va{tag}"), (b, f"vb{tag}")):
            ip("-n", ns, "link", "set", dev, "up")
            ip("-n", ns, "link", "set", "lo", "up")
        yield a, b, addr_a, addr_b
    finally:
        for ns in (a, b):
            with contextlib.suppress(subprocess.CalledProcessError, OSError):
                ip("netns", "del", ns)


def spec(addr_a: str) -> dict:  # type: ignore[type-arg]
    ep = f"tcp/{addr_a}:7447"
    return {
        "name": "netns",
        "plugins": ["tests.faults.fault_behaviors"],
        "cycle": {"mode": "lockstep", "step": 0.5, "max_cycles": None, "until": "never"},
        "hosts": [
            {
                "name": "robot",
                "devices": {
                    "type": "tests.faults.fault_behaviors:PacedCorridor",
                    "params": {"pace": PACE},
                },
                "mutexes": ["motor"],
                "zenoh": {"listen": [ep]},
            },
            {
                "name": "nav",
                "goals": [go_to("visit_red", "go_to_red", -1000.0)],
                "zenoh": {"connect": [ep]},
            },
        ],
    }


async def until(
    rec: Path, cond: Callable[[list[CycleRecord]], bool], timeout: float = 30.0
) -> list[CycleRecord]:
    """Poll the growing record until ``cond(cycles)``; the cycles then."""
    end = time.monotonic() + timeout
    while True:
        with contextlib.suppress(RecordError, FileNotFoundError):
            cycles = list(read_record(rec).cycles)
            if cond(cycles):
                return cycles
        assert time.monotonic() < end, "the record never showed it"
        await asyncio.sleep(0.05)  # polling a file that another process writes


def driving(c: CycleRecord) -> bool:
    return c.owner("motor") == "go_to_red"


def nav_missed(c: CycleRecord) -> bool:
    """The clock waited for nav in some phase of ``c`` and went on without it."""
    return any("nav" in hosts for hosts in c.missed.values())


FAULTS = {
    "link down": (("link", "set", "{dev}", "down"), ("link", "set", "{dev}", "up")),
    "blackhole route": (
        ("route", "add", "blackhole", "{b}/32"),
        ("route", "del", "blackhole", "{b}/32"),
    ),
}


@pytest.mark.asyncio
@pytest.mark.parametrize("fault", list(FAULTS))
async def test_link_cut_then_restored(fault: str, tmp_path: Path) -> None:
    test = f"test_netns::test_link_cut_then_restored[{fault}]"
    name = f"link to a behavior host: {fault} (netns, veth)"
    with namespaces() as (a, b, addr_a, addr_b):
        path = write_deployment(tmp_path, spec(addr_a))
        rec = tmp_path / "run.mcap"
        robot = await spawn_host(path, "robot", record=rec, netns=a, logdir=tmp_path)
        nav = await spawn_host(path, "nav", netns=b, logdir=tmp_path)
        dev = f"va{a[3:]}"
        cut, restore = (tuple(x.format(dev=dev, b=addr_b) for x in args) for args in FAULTS[fault])
        try:
            await until(rec, lambda cs: len(cs) > 5 and driving(cs[-1]), timeout=60)
            # The cycles recorded before the cut are not the fault's: a miss among
            # them (nav slow under load) is not what is judged below.
            before = len(await until(rec, lambda cs: True))
            t_cut = time.monotonic()
            ip("-n", a, *cut)
            # The cut lands in whichever phase the clock is waiting for nav in
            # (requests, or commands in the paper's order): either is a miss.
            await until(
                rec, lambda cs: any(nav_missed(c) for c in cs[before:]) and not driving(cs[-1])
            )
            t_seen = time.monotonic()
            await asyncio.sleep(1.0)  # the fault: the link stays cut a while longer
            cycles = await until(rec, lambda cs: True)
            ip("-n", a, *restore)
            t_restore = time.monotonic()
            # The cycle that waited for nav lasted about a lease (its token went).
            i = next(i for i, c in enumerate(cycles) if i >= before and nav_missed(c))
            waited = (cycles[i + 1].marker.wall or 0) - (cycles[i].marker.wall or 0)
            assert 0.2 < waited < 2.5, waited
            # No owner, no command: the robot stood still while nav was away.
            away = cycles[i + 1 :]
            assert len(away) > 5
            assert all(c.owner("motor") is None and c.winner("motor") is None for c in away)
            assert len({c.pose.x for c in away if c.pose is not None}) == 1
            figure(name, "cycle waiting for it (to declared gone)", waited, "s", test)
            figure(name, "cut to seen in the record (polled)", t_seen - t_cut, "s", test)
            assert robot.proc.returncode is None and nav.proc.returncode is None
            # Recovery: nav rejoins and drives again (this used to fail: the robot's
            # queue of samples from Zenoh stalled after the long cut; see _Bridge.heal).
            await until(rec, lambda cs: driving(cs[-1]), timeout=15)
            figure(
                name, "restore to driving again (polled)", time.monotonic() - t_restore, "s", test
            )
        finally:
            await nav.stop()
            await robot.stop()
        final = read_record(rec)
    assert [c.cycle for c in final.cycles] == list(range(len(final.cycles)))


PERIOD = 0.25


def realtime_spec(addr_a: str) -> dict:  # type: ignore[type-arg]
    """Realtime, a robot with a bulky sensor (~110 kB a tick to every host), a healthy
    behavior host beside it (namespace A) and one across the veth (namespace B)."""
    ep = f"tcp/{addr_a}:7447"
    return {
        "name": "netns-rt",
        "plugins": [BEHAVIORS],
        "cycle": {
            "mode": "realtime",
            "period": PERIOD,
            "phase_timeout": 1.0,
            "max_cycles": None,
            "until": "never",
        },
        "hosts": [
            {
                "name": "robot",
                "devices": {"type": f"{BEHAVIORS}:BulkyCorridor"},
                "mutexes": ["motor"],
                "zenoh": {"listen": [ep]},
            },
            {
                "name": "nav",
                "goals": [go_to("visit_red", "go_to_red", -1000.0)],
                "zenoh": {"connect": [ep]},
            },
            {
                "name": "nav2",
                "goals": [go_to("visit_blue", "go_to_blue", 1000.0)],
                "zenoh": {"connect": [ep]},
            },
        ],
    }


@pytest.mark.asyncio
async def test_a_link_cut_longer_than_the_phase_timeout_stalls_no_healthy_host(
    tmp_path: Path,
) -> None:
    """Both directions of nav2's link silently dropped (tbf) for 3 s, three phase
    timeouts: the robot's publications to nav2 cannot leave, and must not hold up the
    robot or nav (publishing drops on a full link instead of blocking the event loop).
    Every cycle starts on time, nav is never late, nav2 is left out (and, cut off from
    the clock for longer than a phase timeout, ends saying so)."""
    test = "test_netns::test_a_link_cut_longer_than_the_phase_timeout_stalls_no_healthy_host"
    fault = "link to a behavior host silently dropped 3 s (tbf both ways), realtime"
    with namespaces() as (a, b, addr_a, addr_b):
        path = write_deployment(tmp_path, realtime_spec(addr_a))
        rec = tmp_path / "run.mcap"
        robot = await spawn_host(path, "robot", record=rec, netns=a, logdir=tmp_path)
        nav = await spawn_host(path, "nav", netns=a, logdir=tmp_path)
        nav2 = await spawn_host(path, "nav2", netns=b, logdir=tmp_path)
        tag = a[3:]
        drop = ("qdisc", "add", "dev", "{dev}", "root", "tbf", "rate", "1kbit", "burst", "10",
                "limit", "10")  # fmt: skip
        try:
            before = await until(
                rec, lambda cs: len(cs) > 8 and not any(c.missed for c in cs[-4:]), timeout=60
            )
            tc("-n", a, *(x.format(dev=f"va{tag}") for x in drop))
            tc("-n", b, *(x.format(dev=f"vb{tag}") for x in drop))
            cut_at = len(before)
            await asyncio.sleep(3.0)  # the fault: the link stays cut
            during = await until(rec, lambda cs: True)
            tc("-n", a, "qdisc", "del", "dev", f"va{tag}", "root")
            tc("-n", b, "qdisc", "del", "dev", f"vb{tag}", "root")
            # Cut off from the clock for longer than a phase timeout, nav2 gave up,
            # saying why; the others went on.
            code = await nav2.wait(10)
            assert robot.proc.returncode is None and nav.proc.returncode is None
        finally:
            await nav2.stop()
            await nav.stop()
            await robot.stop()
    cut = during[cut_at:]
    assert len(cut) >= int(2.5 / PERIOD), len(cut)
    gaps = [(q.marker.wall or 0) - (p.marker.wall or 0) for p, q in itertools.pairwise(cut)]
    # Every cycle opened on time: none waited on the cut link (a blocked publisher
    # showed as a cycle of a whole lease or more).
    assert max(gaps) < 2 * PERIOD, max(gaps)
    late = [(c.cycle, c.missed) for c in cut if any("nav" in h for h in c.missed.values())]
    assert not late, (late, cut_at)
    assert any("nav2" in c.gone for c in cut)
    assert all(c.winner("motor") is not None for c in cut)  # nav drove on
    figure(fault, "longest cycle while cut (period 0.25 s)", max(gaps), "s", test)
    figure(fault, "cycles nav was late while cut", len(late), "cycles", test)
    assert code == 1 and "the clock host 'robot' is gone" in nav2.output(), nav2.output()
