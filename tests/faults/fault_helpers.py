"""Helpers for the fault-injection tests: deployments, real host processes, a
test-side Zenoh session that watches liveliness tokens, and measured figures.

Figures: every test that measures something calls :func:`figure`; the values go to
a JSON file (``$DISTARCH_FAULT_FIGURES``, default ``<tmp>/distarch-fault-figures.json``)
and ``python -m tests.faults.fault_helpers`` prints them as the table rows of
``docs/faults.md``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import sys
import tempfile
import time
from collections.abc import AsyncIterator, Callable, Iterable, Mapping, Sequence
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


def figure(fault: str, what: str, value: float | int | str, unit: str, test: str) -> None:
    """Record one measured figure (appended to :data:`FIGURES`, newest kept)."""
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
    """``distarch run``'s host processes: host name -> pid (from /proc)."""
    out: dict[str, int] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError):
            for c in (task / "children").read_text().split():
                args = Path(f"/proc/{c}/cmdline").read_bytes().split(b"\0")
                if b"--host" in args:
                    out[args[args.index(b"--host") + 1].decode()] = int(c)
    return out
