"""Helpers for the fault-injection tests: deployments, real host processes, a
test-side Zenoh session that watches liveliness tokens, and measured figures.

Figures: every test that measures something calls :func:`figure`, which asserts the
value against its bound in :data:`BOUNDS` (the docs' "measured" column with a margin
for a loaded machine); the values also go to a JSON file (``$DISTARCH_FAULT_FIGURES``,
default ``<tmp>/distarch-fault-figures.json``)
and ``python -m tests.faults.fault_helpers`` prints them as the table rows of
``docs/faults.md``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import os
import signal
import sys
import tempfile
import time
from collections.abc import AsyncIterator, Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from distarch.runtime import keys
from distarch.runtime import messages as M
from distarch.runtime.ports import free_tcp_port, loopback_endpoint
from distarch.runtime.transport import Transport
from distarch.runtime.zenoh_transport import ZenohSettings, ZenohTransport

ROOT = Path(__file__).resolve().parents[2]
BEHAVIORS = "tests.faults.fault_behaviors"
FIGURES = Path(
    os.environ.get(
        "DISTARCH_FAULT_FIGURES", Path(tempfile.gettempdir()) / "distarch-fault-figures.json"
    )
)
LEASE_MS = 500


# -- figures ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Bound:
    """What a measured figure must be within for its test to pass.

    ``measured`` is the docs' "measured" column for it (``docs/faults.md``; a test
    checks the page still says it), ``why`` where the bound comes from. The suite
    runs on a loaded 2-core machine: a time bound is set by what the figure proves
    (noticed a token rather than waited out a phase timeout, say), not by the
    fastest run seen, so that load alone never fails it.
    """

    low: float
    high: float
    measured: str
    why: str


INF = math.inf

#: (test, figure) -> its bound; a test id with its parameters (``...[act]``) overrides
#: the one without. Every figure a test records must have one.
BOUNDS: dict[tuple[str, str], Bound] = {
    ("test_kill_phases::test_behavior_host_killed", "kill to end of that cycle (withdrawn)"):
        Bound(0, 2.5, "0.015 s / 0.012 s", "the token's going ends the wait, not the 5 s "
              "phase timeout"),
    ("test_kill_phases::test_behavior_host_killed", "cycles without a motor command"):
        Bound(0, 0, "no cycle without a motor command", "the rival wins the same cycle"),
    ("test_kill_phases::test_behavior_host_killed[act]", "kill to end of that cycle (withdrawn)"):
        Bound(0, 2.5, "0.007 s", "as above, in the commands wait"),
    ("test_kill_phases::test_behavior_host_killed[act]", "cycles without a motor command"):
        Bound(1, 1, "1 cycle without a motor command", "the award stood; the rival drives "
              "from the next cycle"),
    ("test_kill_phases::test_mutex_host_killed_and_restarted", "kill to end of that cycle"):
        Bound(0, 2.5, "0.004-0.016 s", "the token's going ends the wait, not the phase timeout"),
    ("test_kill_phases::test_mutex_host_killed_and_restarted", "cycles without a camera command"):
        Bound(4, INF, "nothing is applied to the camera", "the cut cycle and the 3 idle "
              "ones at least; the restart's length is the machine's"),
    ("test_kill_phases::test_mutex_host_killed_and_restarted", "cycles from restart to rejoin"):
        Bound(1, 500, "restart to rejoin 2 cycles", "admitted at a cycle boundary after its "
              "hellos; the stepped cycles run on (a few ms each) while they travel, 62-64 "
              "measured under a load of 8"),
    ("test_kill_phases::test_clock_host_killed",
     "kill to the other hosts' exit (phase_timeout 2 s)"):
        Bound(1.9, 5.0, "kill to the others' exit 2.04-2.08 s", "not before the 2 s phase "
              "timeout (they ride out a lost link), and not long after"),
    ("test_kill_phases::test_clock_host_killed", "kill to the last token gone"):
        Bound(0, 5.5, "last token gone 2.01 s", "each token goes when its host exits"),
    ("test_kill_phases::test_clock_host_killed", "cycles in the record (cut short, readable)"):
        Bound(19, INF, "record 20-30 cycles", "the kill comes once cycle 20 is open; "
              "the clock opens a cycle before it records the one before"),
    ("test_frozen::test_frozen_shorter_than_the_lease_is_only_slow",
     "longest cycle (the clock waits)"):
        Bound(0.1, 1.5, "longest cycle 0.213 s", "the clock waited for the 0.2 s freeze; far "
              "from the 5 s phase timeout"),
    ("test_frozen::test_frozen_shorter_than_the_lease_is_only_slow",
     "hosts declared gone, joined or missed"):
        Bound(0, 0, "0 cycles lost", "only slow"),
    ("test_frozen::test_frozen_longer_than_the_lease_rejoins_as_a_new_epoch",
     "freeze to declared gone"):
        Bound(0.2, 2.0, "freeze to declared gone 0.503 s", "about a lease (0.5 s)"),
    ("test_frozen::test_frozen_longer_than_the_lease_rejoins_as_a_new_epoch",
     "thaw to rejoined (new epoch)"):
        Bound(0, 5.0, "thaw to rejoined 0.063 s", "a hello and a cycle boundary, not a "
              "start-up timeout"),
    ("test_frozen::test_frozen_longer_than_the_lease_rejoins_as_a_new_epoch", "cycles without it"):
        Bound(1, INF, "declared gone", "left out from the cycle after it missed"),
    ("test_frozen::test_frozen_longer_than_the_lease_rejoins_as_a_new_epoch",
     "stale messages refused after thaw"):
        Bound(0, 20, "3 stale messages refused", "what it had under way for its old cycles; "
              "copies asked for are counted apart"),
    ("test_frozen::test_frozen_clock_the_others_ride_it_out",
     "freeze to every host bidding again"):
        Bound(1.5, 16.5, "everyone bids again once it is thawed", "after the 1.5 s freeze; "
              "the test gives it 15 s"),
    ("test_frozen::test_frozen_clock_the_others_ride_it_out", "longest cycle (phase timeout 4 s)"):
        Bound(0, 3.0, "longest cycle under 3 s", "lost messages are asked for again, not "
              "waited for: the freeze plus 1.5 s at most"),
    ("test_frozen::test_frozen_clock_the_others_ride_it_out", "hosts that failed"):
        Bound(0, 0, "others ride it out (none fails)", "the freeze is under the phase timeout"),
    ("test_host_endings::test_device_step_raises_the_launcher_names_the_host",
     "token gone to launcher exit"):
        Bound(0, 20, "token gone to launcher exit 1.77 s", "the launcher stops every host: "
              "its SIGTERM grace is 5 s, then it kills; with two suites beside it the "
              "robot's own exit after its token went took up to 5 s more (10.0 s seen)"),
    ("test_ros2_robot::test_a_killed_behavior_host_stops_the_ros_robot",
     "kill to a zero Twist received"):
        Bound(0, 0.875, "kill to a zero Twist received 54-87 ms", "the watchdog's max "
              "age 0.3 s, one watchdog check, 0.5 s for a loaded machine (the test's own "
              "bound)"),
    ("test_host_endings::test_goal_builder_fails_at_start", "launch to launcher exit"):
        Bound(0, 15, "0.65 s", "refused by the file check before any host starts: one "
              "interpreter's start"),
    ("test_host_endings::test_one_host_signalled_under_the_launcher", "signal to token gone"):
        Bound(0, 2.0, "token gone 0.003 / 0.005 s", "the host closes its session on the signal"),
    ("test_host_endings::test_one_host_signalled_under_the_launcher", "signal to launcher exit"):
        Bound(0, 10, "launcher exit 2.05 / 1.45 s", "the launcher stops the others"),
    ("test_host_endings::test_ctrl_c_stops_the_whole_run", "SIGINT to launcher exit"):
        Bound(0, 10, "0.13 s to exit", "every host stops at once"),
    ("test_host_endings::test_a_signalled_host_ends_promptly_and_is_declared_gone",
     "signal to process exit"):
        Bound(0, 3.0, "exit 0.016 / 0.019 s", "ends promptly"),
    ("test_host_endings::test_a_signalled_host_ends_promptly_and_is_declared_gone",
     "signal to token gone"):
        Bound(0, 3.0, "token gone 0.001 / 0.000 s", "the token goes with the session"),
    ("test_host_endings::test_a_signalled_host_ends_promptly_and_is_declared_gone",
     "cycles until declared gone"):
        Bound(1, 3, "1 cycle", "gone at the end of the cycle it misses (the test steps 3)"),
    ("test_netns::test_link_cut_then_restored", "cycle waiting for it (to declared gone)"):
        Bound(0.2, 2.5, "cycle waiting for it 0.499 s", "about a lease (0.5 s)"),
    ("test_netns::test_link_cut_then_restored[blackhole route]",
     "cycle waiting for it (to declared gone)"):
        Bound(0.2, 2.5, "0.754 s", "about a lease (0.5 s)"),
    ("test_netns::test_link_cut_then_restored", "cut to seen in the record (polled)"):
        Bound(0.2, 10, "its token goes after a lease", "a lease, then the record's polling"),
    ("test_netns::test_link_cut_then_restored", "restore to driving again (polled)"):
        Bound(0, 15, "the robot drives again", "the test gives it 15 s"),
    ("test_netns::test_a_link_cut_longer_than_the_phase_timeout_stalls_no_healthy_host",
     "longest cycle while cut (period 0.25 s)"):
        Bound(0.2, 0.5, "longest cycle while cut 0.27-0.31 s", "every cycle "
              "opens on time: under two periods (a blocked publisher showed as a lease)"),
    ("test_netns::test_a_link_cut_longer_than_the_phase_timeout_stalls_no_healthy_host",
     "cycles nav was late while cut"):
        Bound(0, 0, "0 late", "the healthy host is never late"),
    ("test_forgery::signed", "refused, summed over hosts"):
        Bound(178, INF, "0 applied", "the forger's 150 + 3 + 3 + 9 + 3 + 6 messages at the "
              "clock, 2 of them on roles, 2 ticks at nav: each refused at least once"),
    ("test_forgery::unsigned", "refused, summed over hosts"):
        Bound(158, INF, "0 applied", "the 150 far-future requests, 5 on others' keys, a "
              "stop nav never sent, a tick of another epoch, one 10^9 cycles ahead"),
    ("test_forgery::member", "refused, summed over hosts"):
        Bound(4, INF, "0 applied", "what it says of others on its own keys"),
    ("test_fuzz::test_stale_and_wrong_version_are_refused_and_counted",
     "refused, counted (stale_messages)"):
        Bound(2, 2, "2 of 2 counted", "two stale messages were fed"),
    ("test_fuzz::test_stale_and_wrong_version_are_refused_and_counted",
     "refused, counted (rejected_messages['version'])"):
        Bound(1, 1, "1 of 1", "one message of an old version was fed"),
}  # fmt: skip


def bound_of(test: str, what: str) -> Bound:
    """The bound of figure ``what`` of ``test`` (its parameters' own, if it has one)."""
    b = BOUNDS.get((test, what)) or BOUNDS.get((test.split("[")[0], what))
    if b is None:
        raise KeyError(f"no bound for figure {what!r} of {test}: add it to BOUNDS")
    return b


def figure(fault: str, what: str, value: float | int | str, unit: str, test: str) -> None:
    """Record one measured figure (appended to :data:`FIGURES`, newest kept), then
    assert it is within its :data:`BOUNDS`."""
    try:
        data = json.loads(FIGURES.read_text())
    except (OSError, ValueError):
        data = {}
    data[f"{fault} / {what}"] = {
        "fault": fault,
        "what": what,
        "value": round(value, 3) if isinstance(value, float) else value,
        "unit": unit,
        "test": test,
        "at": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    FIGURES.write_text(json.dumps(data, indent=1, sort_keys=True))
    b = bound_of(test, what)
    assert isinstance(value, int | float), (what, value)
    assert b.low <= value <= b.high, (
        f"{fault}: {what} = {value} {unit}, outside [{b.low}, {b.high}]"
        f" (docs/faults.md: {b.measured}; {b.why})"
    )


def print_figures(path: Path = FIGURES) -> None:
    data = json.loads(path.read_text())
    print("| fault | figure | value | test |")
    print("| --- | --- | --- | --- |")
    for row in sorted(data.values(), key=lambda r: (r["test"], r["fault"], r["what"])):
        print(f"| {row['fault']} | {row['what']} | {row['value']} {row['unit']} | {row['test']} |")


# -- deployments ------------------------------------------------------------------------


def write_deployment(directory: Path, spec: Mapping[str, Any], name: str = "dep.yaml") -> Path:
    path = directory / name
    path.write_text(yaml.safe_dump(dict(spec), sort_keys=False))
    return path


def go_to(goal: str, behavior: str, target: float, **gate: Any) -> dict[str, Any]:
    """A corridor visit goal; with ``gate=DIR, hook=..., at_cycle=N`` a gated one."""
    spec: dict[str, Any] = {
        "name": goal,
        "behavior_name": behavior,
        "condition": {"type": "corridor_at", "params": {"x": target}},
        "latch": True,
        "behavior": (
            {"type": f"{BEHAVIORS}:GatedGoTo", "params": {"target": target, **gate}}
            if gate
            else {"type": "corridor_go_to", "params": {"target": target}}
        ),
    }
    return spec


def sweep(**gate: Any) -> dict[str, Any]:
    return {
        "name": "sweep",
        "behavior_name": "sweep_camera",
        "behavior": (
            {"type": f"{BEHAVIORS}:GatedSweep", "params": dict(gate)}
            if gate
            else {"type": "corridor_sweep"}
        ),
    }


def corridor(
    *,
    name: str = "faults",
    camhost: bool = False,
    nav: Mapping[str, Any] | None = None,
    nav2: Mapping[str, Any] | None = None,
    vision: Mapping[str, Any] | None = None,
    devices: Mapping[str, Any] | None = None,
    cycle: Mapping[str, Any] | None = None,
    far: bool = False,
) -> dict[str, Any]:
    """The corridor deployment; ``camhost``: the camera mutex on a host of its own
    (the robot still drives the camera: ``guards``). ``nav``/``nav2``/``vision``: gate
    parameters for that host's behavior. ``far``: targets no run reaches (±1000 m),
    so a free-running clock keeps both go-tos bidding."""
    red, blue = (-1000.0, 1000.0) if far else (-5.0, 3.0)
    robot: dict[str, Any] = {
        "name": "robot",
        "devices": dict(devices or {"type": "corridor"}),
        "mutexes": ["motor"] if camhost else ["motor", "camera"],
    }
    if camhost:
        robot["guards"] = ["motor", "camera"]
    hosts: list[dict[str, Any]] = [robot]
    if camhost:
        hosts.append({"name": "camhost", "mutexes": ["camera"]})
    hosts += [
        {"name": "nav", "goals": [go_to("visit_red", "go_to_red", red, **(nav or {}))]},
        {"name": "nav2", "goals": [go_to("visit_blue", "go_to_blue", blue, **(nav2 or {}))]},
        {"name": "vision", "goals": [sweep(**(vision or {}))]},
    ]
    return {
        "name": name,
        "plugins": [BEHAVIORS],  # the gated behaviors (and paced devices) of fault_behaviors
        "cycle": {"mode": "lockstep", "step": 0.5, "max_cycles": 200, **dict(cycle or {})},
        "hosts": hosts,
    }


async def wait_file(path: Path, timeout: float = 30.0) -> None:
    """Wait until ``path`` exists (a gated behavior reached its gate)."""
    end = time.monotonic() + timeout
    while not path.exists():
        if time.monotonic() > end:
            raise AssertionError(f"{path.name} never appeared within {timeout} s")
        await asyncio.sleep(0.005)  # another process creates it: no event to await


# -- liveliness tokens, seen from a test-side session -----------------------------------


class TokenWatch:
    """Every host token's appearances and disappearances, with ``time.monotonic()``."""

    def __init__(self, transport: Transport, deployment: str) -> None:
        self.deployment = deployment
        self.alive: dict[str, bool] = {}
        self.events: list[tuple[float, str, bool]] = []
        self._changed = asyncio.Event()
        self._sub = transport.watch_liveliness(keys.host_tokens(deployment), self._on)
        self.last_tick = -1
        self._ticks = transport.subscribe(keys.of_kind(deployment, "tick"), self._on_tick)

    def _on_tick(self, key: str, payload: bytes) -> None:
        try:
            msg = M.decode(payload)
        except M.MessageError:
            return
        if isinstance(msg, M.Tick):
            self.last_tick = max(self.last_tick, msg.cycle)
            self._changed.set()

    async def wait_cycle(self, cycle: int, timeout: float = 30.0) -> None:
        """Until the clock has opened ``cycle`` (so every cycle before it is recorded)."""
        async with asyncio.timeout(timeout):
            while self.last_tick < cycle:
                self._changed.clear()
                await self._changed.wait()

    def _on(self, key: str, alive: bool) -> None:
        host = keys.parse(key).host
        self.alive[host] = alive
        self.events.append((time.monotonic(), host, alive))
        self._changed.set()

    def gone_at(self, host: str, after: float = 0.0) -> float | None:
        for t, h, a in self.events:
            if h == host and not a and t >= after:
                return t
        return None

    async def wait(self, host: str, alive: bool, timeout: float = 30.0) -> float:
        """Until ``host``'s token is up (``alive``) or gone; when that was seen."""
        async with asyncio.timeout(timeout):
            while self.alive.get(host, False) != alive:
                self._changed.clear()
                await self._changed.wait()
        return next(t for t, h, a in reversed(self.events) if h == host and a == alive)

    async def wait_up(
        self,
        hosts: Sequence[str],
        *,
        unless_ended: Sequence[asyncio.subprocess.Process],
        log: Callable[[], str],
        timeout: float = 60.0,
    ) -> None:
        """Until every one of ``hosts`` has its token up. Fails at once, with ``log()``,
        if one of ``unless_ended`` ends first (a host that could not start, a launcher
        that gave up): waiting out the timeout would hide why."""

        async def all_up() -> None:
            async with asyncio.timeout(timeout):
                for h in hosts:
                    await self.wait(h, True, timeout=timeout)

        up = asyncio.ensure_future(all_up())
        ends = {asyncio.ensure_future(p.wait()): p for p in unless_ended}
        try:
            done, _ = await asyncio.wait([up, *ends], return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in [up, *ends]:
                t.cancel()
        seen = sorted(h for h, a in self.alive.items() if a)
        if up in done and not up.cancelled():
            if up.exception() is None:
                return
            raise AssertionError(
                f"not every host was up within {timeout} s (up: {seen}):\n{log()}"
            ) from up.exception()
        ended = next(p for t, p in ends.items() if t in done)
        raise AssertionError(
            f"process {ended.pid} ended (exit code {ended.returncode}) before every host was"
            f" up (up: {seen}):\n{log()}"
        )

    def close(self) -> None:
        self._sub.close()
        self._ticks.close()


@contextlib.asynccontextmanager
async def watcher(endpoints: Iterable[str], deployment: str) -> AsyncIterator[TokenWatch]:
    """A test-side Zenoh session connected to ``endpoints``, watching host tokens."""
    t = ZenohTransport(ZenohSettings(connect=tuple(endpoints), lease_ms=LEASE_MS), name="watch")
    await t.start()
    w = TokenWatch(t, deployment)
    try:
        yield w
    finally:
        w.close()
        await t.close()


# -- host processes ---------------------------------------------------------------------


def endpoints_for(hosts: Sequence[str]) -> dict[str, str]:
    return {h: loopback_endpoint(free_tcp_port()) for h in hosts}


class HostProcess:
    """``distarch host FILE --host H`` as an OS process (stderr to a file, never a pipe
    that nobody reads)."""

    def __init__(self, proc: asyncio.subprocess.Process, host: str, log: Path) -> None:
        self.proc = proc
        self.host = host
        self.log = log
        self.exited_at: float | None = None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def signal(self, sig: int) -> None:
        self.proc.send_signal(sig)

    async def wait(self, timeout: float) -> int:
        code = await asyncio.wait_for(self.proc.wait(), timeout)
        if self.exited_at is None:
            self.exited_at = time.monotonic()
        return code

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    async def stop(self) -> None:
        if self.proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(signal.SIGCONT)
                self.proc.kill()
            await self.proc.wait()


async def spawn_host(
    path: Path,
    host: str,
    *,
    endpoints: Mapping[str, str] | None = None,
    record: Path | None = None,
    netns: str | None = None,
    logdir: Path,
) -> HostProcess:
    args = [sys.executable, "-m", "distarch.cli", "host", str(path), "--host", host]
    if endpoints is not None:
        args += ["--endpoints", json.dumps(dict(endpoints))]
    if record is not None:
        args += ["--record", str(record)]
    if netns is not None:
        args = ["ip", "netns", "exec", netns, *args]
    log = logdir / f"{host}.log"
    with open(log, "ab") as f:
        proc = await asyncio.create_subprocess_exec(
            *args, stdout=f, stderr=f, cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"}
        )
    return HostProcess(proc, host, log)


@contextlib.asynccontextmanager
async def host_processes(
    path: Path,
    hosts: Sequence[str],
    logdir: Path,
    *,
    record: Path | None = None,
    clock: str = "robot",
) -> AsyncIterator[tuple[dict[str, HostProcess], TokenWatch]]:
    """Every host as a ``distarch host`` process (loopback endpoints, full mesh) and a
    token watch; waits until every token is up. Kills what is left on the way out."""
    eps = endpoints_for(hosts)
    procs: dict[str, HostProcess] = {}
    dep = yaml.safe_load(path.read_text())["name"]
    try:
        async with watcher(eps.values(), dep) as watch:
            for h in hosts:
                procs[h] = await spawn_host(
                    path, h, endpoints=eps, record=record if h == clock else None, logdir=logdir
                )
            await watch.wait_up(
                hosts,
                unless_ended=[p.proc for p in procs.values()],
                log=lambda: "\n".join(f"--- {p.host}\n{p.output()}" for p in procs.values()),
            )
            yield procs, watch
    finally:
        for p in procs.values():
            await p.stop()


if __name__ == "__main__":
    print_figures(Path(sys.argv[1]) if len(sys.argv) > 1 else FIGURES)


def with_endpoints(spec: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """``spec`` with a loopback listen endpoint per host, each connecting to the
    hosts before it (a full mesh), so that ``distarch run`` uses them and a test
    session can connect to them too."""
    out = json.loads(json.dumps(dict(spec)))
    names = [h["name"] for h in out["hosts"]]
    eps = endpoints_for(names)
    for i, h in enumerate(out["hosts"]):
        h["zenoh"] = {"listen": [eps[h["name"]]], "connect": [eps[n] for n in names[:i]]}
    return out, eps


def children(pid: int) -> dict[str, int]:
    """``distarch run``'s host processes: host name -> pid (from /proc).

    A host forked by the launcher (distarch.hosts.forks) has the launcher's command
    line and the process name ``distarch-<host>``; one started anew, ``--host NAME``.
    """
    out: dict[str, int] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError):
            for c in (task / "children").read_text().split():
                args = Path(f"/proc/{c}/cmdline").read_bytes().split(b"\0")
                comm = Path(f"/proc/{c}/comm").read_text().strip()
                if b"--host" in args:
                    out[args[args.index(b"--host") + 1].decode()] = int(c)
                elif comm.startswith("distarch-"):
                    out[comm.removeprefix("distarch-")] = int(c)
    return out
