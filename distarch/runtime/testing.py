"""A pytest-asyncio harness for deployments, shipped as a pytest plugin.

Installing distarch registers this module with pytest (entry point ``pytest11``),
so a project's tests get the ``distarch_deployment`` fixture::

    @pytest.mark.asyncio
    async def test_my_behavior(distarch_deployment):
        async with distarch_deployment("deploy/mine.yaml", transport="memory") as dep:
            report = await dep.step()                 # one cycle
            assert report.auctions["motor"].winner == "go_to_dock"
            reports = await dep.step(50)              # fifty more
            await dep.add_goal({"name": "g", "behavior": {"type": "..."}}, at_cycle=60)

The deployment runs with a *manual* clock: a cycle starts only when the test
steps it. ``transport="memory"`` runs every host in the test's event loop over
the in-memory twin (fast); ``transport="zenoh"`` gives every host its own real
Zenoh session on free loopback ports (multicast scouting off), in the test's
process or, with ``processes=True``, every host but the clock as its own OS
process (``distarch host``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import sys
import tempfile
from collections.abc import AsyncIterator, Callable, Mapping
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any, Literal

import pytest
import yaml

from ..errors import DistarchError
from . import keys
from .deployment import Plan, load_deployment
from .host import CycleReport, Host
from .memory import MemoryBus
from .messages import Reply
from .operator import Operator
from .ports import free_tcp_port, loopback_endpoint
from .transport import Transport, wait_for_tokens

__all__ = ["RunningDeployment", "distarch_deployment", "start_deployment"]


class RunningDeployment:
    """A deployment under test: step it, read its reports, change its goals."""

    def __init__(
        self,
        plan: Plan,
        clock: Host,
        operator: Operator,
        path: Path,
        endpoints: Mapping[str, str],
    ) -> None:
        self.plan = plan
        self.clock = clock
        self.operator = operator
        self.path = path
        self.endpoints = dict(endpoints)
        self.processes: dict[str, asyncio.subprocess.Process] = {}
        """The hosts running as OS processes (``processes=True``), by name."""
        self._next = 0
        self._started = 0  # processes started (names their logs under $DISTARCH_TEST_LOGS)

    async def start_host(self, host: str) -> asyncio.subprocess.Process:
        """Start ``host`` as an OS process (again, after a kill: it rejoins)."""
        logdir = os.environ.get("DISTARCH_TEST_LOGS")
        self._started += 1
        err = open(f"{logdir}/{host}.{self._started}.log", "w") if logdir else None  # noqa: SIM115
        proc = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "distarch.cli",
            "host",
            str(self.path),
            "--host",
            host,
            "--endpoints",
            json.dumps(self.endpoints),
            stdout=asyncio.subprocess.DEVNULL,
            stderr=err or asyncio.subprocess.DEVNULL,
        )
        if err is not None:
            err.close()
        self.processes[host] = proc
        return proc

    async def wait_alive(self, host: str, timeout: float = 30.0) -> None:
        """Wait until ``host``'s liveliness token is up (a process started, say)."""
        dep = self.plan.name
        await wait_for_tokens(
            self.operator.transport, keys.host_tokens(dep), [keys.host_token(dep, host)], timeout
        )

    def signal(self, host: str, sig: int) -> None:
        """Send ``sig`` (``signal.SIGKILL``, ``SIGSTOP``, ``SIGCONT``, ...) to a host process."""
        self.processes[host].send_signal(sig)

    async def wait_for(
        self,
        condition: Callable[[CycleReport], bool],
        *,
        within: int = 500,
        timeout: float = 60.0,
    ) -> CycleReport:
        """Step until a cycle's report satisfies ``condition``; that report.

        Raises :class:`AssertionError` if none does within ``within`` cycles.
        """
        for _ in range(within):
            report = await self.step(timeout=timeout)
            if condition(report):
                return report
        raise AssertionError(f"no cycle satisfied the condition within {within} cycles")

    @property
    def reports(self) -> list[CycleReport]:
        """Every cycle's report so far."""
        return list(self.clock.reports)

    async def step(self, cycles: int = 1, *, timeout: float = 60.0) -> CycleReport:
        """Run ``cycles`` more cycles; the report of the last one."""
        if cycles < 1:
            raise ValueError("step at least one cycle")
        last = self._next + cycles - 1
        self.clock.permit(cycles)
        self._next += cycles
        return await asyncio.wait_for(self.clock.wait_report(last), timeout)

    async def add_goal(
        self, spec: Mapping[str, Any], *, host: str | None = None, at_cycle: int | None = None
    ) -> Reply:
        """Add a goal (a deployment-file goal entry) at ``at_cycle`` or the next cycle."""
        return await self.operator.add(spec, host=host, cycle=at_cycle)

    async def remove_goal(self, goal: str, *, at_cycle: int | None = None) -> Reply:
        """Remove a user goal at ``at_cycle`` or the next cycle."""
        return await self.operator.remove(goal, cycle=at_cycle)


def _manual(plan: Plan, tmp: Path) -> Path:
    """The deployment file again, with a manual clock and no stop condition."""
    data = plan.spec.model_dump(mode="json", exclude_defaults=True)
    cycle = dict(data.get("cycle", {}))
    cycle.update(manual=True, until="never", max_cycles=None)
    data["cycle"] = cycle
    if plan.spec.world is not None:
        data["world"] = str((plan.base / plan.spec.world).resolve())
    path = tmp / f"{plan.name}.manual.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@contextlib.asynccontextmanager
async def start_deployment(
    deployment: str | Path,
    *,
    transport: Literal["memory", "zenoh"] = "memory",
    processes: bool = False,
) -> AsyncIterator[RunningDeployment]:
    """Start every host of ``deployment`` with a manual clock; stop them on exit."""
    if processes and transport != "zenoh":
        raise DistarchError("hosts as processes need transport='zenoh'")
    with tempfile.TemporaryDirectory(prefix="distarch-test-") as tmpdir:
        original = load_deployment(deployment)
        path = _manual(original, Path(tmpdir))
        plan = load_deployment(path)
        layout = plan.layout()
        transports: dict[str, Transport] = {}
        endpoints: dict[str, str] = {}
        op_transport: Transport
        if transport == "memory":
            bus = MemoryBus()
            for h in layout.hosts:
                transports[h] = bus.transport(h)
            op_transport = bus.transport("operator")
        else:
            from .zenoh_transport import ZenohSettings, ZenohTransport

            endpoints = {h: loopback_endpoint(free_tcp_port()) for h in layout.hosts}
            names = list(layout.hosts)
            local = names if not processes else [layout.clock]
            # The same sessions `distarch host` opens (lease, mesh, security), so that
            # the hosts in this process and those in processes agree.
            from .sessions import zenoh_settings

            for h in local:
                transports[h] = ZenohTransport(
                    zenoh_settings(plan, h, endpoints, sharing=len(local) > 1), name=h
                )
            op_transport = ZenohTransport(
                ZenohSettings(
                    mode="client",
                    connect=tuple(endpoints.values()),
                    lease_ms=plan.spec.zenoh.lease_ms,
                ),
                name="operator",
            )
        hosts = {
            h: Host.from_plan(
                plan,
                h,
                t,
                manual=h == layout.clock,
                keep_reports=None,  # a test may look at any cycle
            )
            for h, t in transports.items()
        }
        for t in (*transports.values(), op_transport):
            await t.start()
        operator = Operator(op_transport, layout.deployment, layout.clock)
        dep = RunningDeployment(plan, hosts[layout.clock], operator, path, endpoints)
        try:
            if processes:
                for h in layout.hosts:
                    if h != layout.clock:
                        await dep.start_host(h)
            async with asyncio.TaskGroup() as tg:
                tasks = [tg.create_task(host.run()) for host in hosts.values()]
                try:
                    yield dep
                finally:
                    operator.close()
                    hosts[layout.clock].stop("test over")
                    for task in tasks:
                        with contextlib.suppress(Exception):
                            await asyncio.wait_for(asyncio.shield(task), 30)
        finally:
            for p in dep.processes.values():
                if p.returncode is None:
                    with contextlib.suppress(ProcessLookupError):
                        p.send_signal(signal.SIGCONT)  # a test may have left it stopped
                try:
                    await asyncio.wait_for(p.wait(), 15)
                except TimeoutError:
                    p.kill()
                    await p.wait()
            for t in (*transports.values(), op_transport):
                await t.close()


StartDeployment = Callable[..., AbstractAsyncContextManager[RunningDeployment]]


@pytest.fixture
def distarch_deployment() -> StartDeployment:
    """``async with distarch_deployment(path, transport=..., processes=...) as dep``."""
    return start_deployment
