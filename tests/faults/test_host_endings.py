"""A host ended by an uncaught exception, SIGTERM or Ctrl-C (SIGINT): it ends promptly,
its liveliness token goes (seen from a test-side Zenoh session), and under
``distarch run`` the launcher stops every host, names the one that failed and why,
and exits non-zero without hanging. The clock's run record stays readable."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import socket
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any, ClassVar

import pytest

from distarch.record.reader import read_record
from distarch.runtime.deployment import DeploymentError, load_deployment
from distarch.testing import start_deployment

from .fault_helpers import (
    ROOT,
    TokenWatch,
    children,
    corridor,
    figure,
    watcher,
    with_endpoints,
    write_deployment,
)

HOSTS = ["robot", "nav", "nav2", "vision"]
PACED = {"type": "tests.faults.fault_behaviors:PacedCorridor", "params": {"pace": 0.01}}


class Launch:
    """``distarch run FILE --record R`` as a process of its own session (like a shell
    job: Ctrl-C goes to its whole process group)."""

    started: ClassVar[list[Launch]] = []  # killed at the end of each test (a failed test too)

    def __init__(self, proc: asyncio.subprocess.Process, out: Path, err: Path) -> None:
        self.proc, self.out, self.err = proc, out, err
        Launch.started.append(self)

    @classmethod
    async def start(cls, path: Path, tmp: Path) -> Launch:
        out, err = tmp / "run.out", tmp / "run.err"
        with open(out, "wb") as o, open(err, "wb") as e:
            proc = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "distarch.cli",
                "run",
                str(path),
                "--record",
                str(tmp / "run.mcap"),
                stdout=o,
                stderr=e,
                cwd=ROOT,
                start_new_session=True,
            )
        return cls(proc, out, err)

    async def wait(self, timeout: float) -> int:
        try:
            return await asyncio.wait_for(self.proc.wait(), timeout)
        except TimeoutError:
            os.killpg(self.proc.pid, signal.SIGKILL)
            await self.proc.wait()
            raise AssertionError(f"distarch run hung:\n{self.stderr()}") from None

    async def hosts_up(self, watch: TokenWatch) -> None:
        """Until every host's token is up; fails at once, with the launcher's stderr,
        if the launcher ends first."""
        await watch.wait_up(HOSTS, unless_ended=[self.proc], log=self.stderr)

    def stderr(self) -> str:
        return self.err.read_text(errors="replace")


@pytest.fixture(autouse=True)
def _no_launch_left() -> Any:
    """A test that fails half-way must not leave its launcher and hosts cycling (they
    would load the machine for the rest of the suite): kill each launch's group."""
    yield
    while Launch.started:
        run = Launch.started.pop()
        if run.proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(run.proc.pid, signal.SIGKILL)


def launched(tmp: Path, **kw: Any) -> tuple[Path, dict[str, str]]:
    spec, eps = with_endpoints(corridor(**kw))
    return write_deployment(tmp, spec), eps


@pytest.mark.asyncio
async def test_device_step_raises_the_launcher_names_the_host(tmp_path: Path) -> None:
    path, eps = launched(
        tmp_path,
        far=True,
        devices={**PACED, "params": {"pace": 0.01, "fail_when": str(tmp_path / "fail")}},
        cycle={"max_cycles": None, "until": "never"},
    )
    async with watcher(eps.values(), "faults") as watch:
        run = await Launch.start(path, tmp_path)
        await run.hosts_up(watch)
        await watch.wait_cycle(2, timeout=60)  # under way: cycles 0 and 1 are recorded
        (tmp_path / "fail").touch()
        t_gone = await watch.wait("robot", False, timeout=20)
        code = await run.wait(20)
        t_exit = time.monotonic()
        for h in HOSTS:
            await watch.wait(h, False, timeout=5)
    err = run.stderr()
    assert code == 1
    assert "distarch run: host 'robot' failed (exit code 1)" in err
    assert "RuntimeError: motor driver fault at step" in err
    rec = read_record(tmp_path / "run.mcap")
    # The last cycle was recorded before its step raised; the recorder closed on the
    # way out, saying why.
    assert rec.cycles and [c.cycle for c in rec.cycles] == list(range(len(rec.cycles)))
    assert rec.complete and rec.end is not None and "motor driver fault" in (rec.end.reason or "")
    test = "test_host_endings::test_device_step_raises_the_launcher_names_the_host"
    figure(
        "device step() raises (clock host)",
        "token gone to launcher exit",
        t_exit - t_gone,
        "s",
        test,
    )


def broken(tmp: Path) -> Path:
    path, _ = launched(tmp)
    text = path.read_text().replace(
        "type: corridor_go_to\n      params:\n        target: 3.0",
        "type: tests.faults.fault_behaviors:BrokenGoTo\n      params:\n        target: 3.0",
    )
    assert "BrokenGoTo" in text
    path.write_text(text)
    return path


@pytest.mark.asyncio
async def test_goal_builder_fails_at_start(tmp_path: Path) -> None:
    """nav2's behavior cannot be built: the run ends at once, non-zero, saying why.

    (Checking the file builds every host's goals, so this happens in the launcher,
    before any host starts; see the next test.)"""
    path = broken(tmp_path)
    t0 = time.monotonic()
    run = await Launch.start(path, tmp_path)
    code = await run.wait(30)
    took = time.monotonic() - t0
    err = run.stderr()
    assert code == 2  # a bad file: the launcher refuses it before any host starts
    assert "go_to_blue: calibration file missing" in err
    assert "Traceback" not in err
    figure(
        "goal builder fails at start (behavior host)",
        "launch to launcher exit",
        took,
        "s",
        "test_host_endings::test_goal_builder_fails_at_start",
    )


def test_goal_builder_failure_is_a_deployment_error(tmp_path: Path) -> None:
    with pytest.raises(DeploymentError, match=r"hosts\[2\]\.goals.*calibration file missing"):
        load_deployment(broken(tmp_path))


STOPS = [signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGQUIT]


async def ended(pidfds: Iterable[int], timeout: float) -> None:
    """Until every process of ``pidfds`` (pidfds of processes that are not this one's
    children: ``os.pidfd_open``) has exited; the fds are closed."""
    loop = asyncio.get_running_loop()
    for fd in pidfds:
        done = loop.create_future()
        loop.add_reader(fd, lambda f=done: f.done() or f.set_result(None))
        try:
            await asyncio.wait_for(done, timeout)
        finally:
            loop.remove_reader(fd)
            os.close(fd)


@pytest.mark.asyncio
@pytest.mark.parametrize("sig", STOPS, ids=[signal.Signals(s).name for s in STOPS])
async def test_one_host_signalled_under_the_launcher(sig: int, tmp_path: Path) -> None:
    path, eps = launched(
        tmp_path, far=True, devices=PACED, cycle={"max_cycles": None, "until": "never"}
    )
    async with watcher(eps.values(), "faults") as watch:
        run = await Launch.start(path, tmp_path)
        await run.hosts_up(watch)
        await watch.wait_cycle(2, timeout=60)  # under way: cycles 0 and 1 are recorded
        pids = children(run.proc.pid)
        assert set(pids) == set(HOSTS)
        t_sig = time.monotonic()
        os.kill(pids["nav"], sig)
        t_gone = await watch.wait("nav", False, timeout=10)
        code = await run.wait(20)
        t_exit = time.monotonic()
        for h in HOSTS:
            await watch.wait(h, False, timeout=5)
    err = run.stderr()
    name = signal.Signals(sig).name
    assert code == 1, err
    assert "distarch run: host 'nav' failed (exit code 130)" in err
    assert f"host nav: stopped by {name}" in err
    rec = read_record(tmp_path / "run.mcap")
    assert rec.cycles and [c.cycle for c in rec.cycles] == list(range(len(rec.cycles)))
    test = f"test_host_endings::test_one_host_signalled_under_the_launcher[{name}]"
    fault = f"behavior host {name} (distarch run)"
    figure(fault, "signal to token gone", t_gone - t_sig, "s", test)
    figure(fault, "signal to launcher exit", t_exit - t_sig, "s", test)


@pytest.mark.asyncio
async def test_ctrl_c_stops_the_whole_run(tmp_path: Path) -> None:
    path, eps = launched(
        tmp_path, far=True, devices=PACED, cycle={"max_cycles": None, "until": "never"}
    )
    async with watcher(eps.values(), "faults") as watch:
        run = await Launch.start(path, tmp_path)
        await run.hosts_up(watch)
        pids = children(run.proc.pid)
        t_sig = time.monotonic()
        os.killpg(run.proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
        code = await run.wait(20)
        t_exit = time.monotonic()
        for h in HOSTS:
            await watch.wait(h, False, timeout=5)
    assert code == 130, run.stderr()
    for pid in pids.values():
        assert (
            not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text()
        )
    rec = read_record(tmp_path / "run.mcap")
    assert rec.complete and [c.cycle for c in rec.cycles] == list(range(len(rec.cycles)))
    figure(
        "Ctrl-C to distarch run",
        "SIGINT to launcher exit",
        t_exit - t_sig,
        "s",
        "test_host_endings::test_ctrl_c_stops_the_whole_run",
    )


@pytest.mark.asyncio
@pytest.mark.parametrize(
    "sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM (kill, systemctl stop)", "SIGHUP"]
)
async def test_the_launcher_signalled_alone_stops_every_host(sig: int, tmp_path: Path) -> None:
    # Not the terminal's Ctrl-C (which reaches every host too): a signal to the launcher
    # only. It stops every host itself, as on Ctrl-C, and the record is whole; before,
    # it died and its hosts drove on until their next progress line met a closed pipe.
    path, eps = launched(
        tmp_path, far=True, devices=PACED, cycle={"max_cycles": None, "until": "never"}
    )
    async with watcher(eps.values(), "faults") as watch:
        run = await Launch.start(path, tmp_path)
        await run.hosts_up(watch)
        await watch.wait_cycle(2, timeout=60)
        pids = children(run.proc.pid)
        assert set(pids) == set(HOSTS)
        os.kill(run.proc.pid, sig)
        code = await run.wait(20)
        for h in HOSTS:
            await watch.wait(h, False, timeout=5)
    err = run.stderr()
    assert code == 130, err
    assert f"distarch run: stopped by {signal.Signals(sig).name}; stopping the hosts" in err
    for h in HOSTS:
        assert f"host {h}: stopped by SIGTERM" in err, err
    rec = read_record(tmp_path / "run.mcap")
    assert rec.complete and [c.cycle for c in rec.cycles] == list(range(len(rec.cycles)))


@pytest.mark.asyncio
async def test_hosts_stop_when_the_launcher_is_killed(tmp_path: Path) -> None:
    # SIGKILL leaves the launcher no say: the kernel sends each host SIGTERM as its
    # parent dies (PR_SET_PDEATHSIG), and each stops as on SIGTERM.
    path, eps = launched(
        tmp_path, far=True, devices=PACED, cycle={"max_cycles": None, "until": "never"}
    )
    async with watcher(eps.values(), "faults") as watch:
        run = await Launch.start(path, tmp_path)
        await run.hosts_up(watch)
        await watch.wait_cycle(2, timeout=60)  # under way: cycles 0 and 1 are recorded
        pids = children(run.proc.pid)
        assert set(pids) == set(HOSTS)
        fds = {h: os.pidfd_open(pid) for h, pid in pids.items()}  # not our children
        os.kill(run.proc.pid, signal.SIGKILL)
        assert await run.wait(20) == -signal.SIGKILL
        for h in HOSTS:
            await watch.wait(h, False, timeout=10)
        await ended(fds.values(), timeout=20)  # the clock writes the record's end last
    rec = read_record(tmp_path / "run.mcap")
    assert rec.complete and [c.cycle for c in rec.cycles] == list(range(len(rec.cycles)))


@pytest.mark.asyncio
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
async def test_a_signalled_host_ends_promptly_and_is_declared_gone(
    sig: int, tmp_path: Path
) -> None:
    path = write_deployment(tmp_path, corridor())
    async with (
        start_deployment(path, transport="zenoh", processes=True) as dep,
        watcher(dep.endpoints.values(), dep.plan.name) as watch,
    ):
        await watch.wait("nav2", True)
        await dep.step(3)
        t_sig = time.monotonic()
        dep.signal("nav2", sig)
        code = await asyncio.wait_for(dep.processes["nav2"].wait(), 10)
        t_exit = time.monotonic()
        t_gone = await watch.wait("nav2", False, timeout=5)
        gone = await dep.wait_for(lambda r: "nav2" in r.gone, within=3)
        after = await dep.step()
    assert code == 130
    assert after.owners["motor"] == "go_to_red"
    name = signal.Signals(sig).name
    test = f"test_host_endings::test_a_signalled_host_ends_promptly_and_is_declared_gone[{name}]"
    fault = f"behavior host {name} (distarch host)"
    figure(fault, "signal to process exit", t_exit - t_sig, "s", test)
    figure(fault, "signal to token gone", t_gone - t_sig, "s", test)
    figure(fault, "cycles until declared gone", gone.cycle - 3, "cycles", test)


@pytest.mark.asyncio
async def test_a_second_signal_during_the_close_does_not_abort_the_host(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # What distarch run does after a terminal's Ctrl-C: the host has its SIGINT, then the
    # launcher's SIGTERM comes while it closes. That SIGTERM used to cancel the close
    # too, and the half-closed Zenoh session aborted the interpreter's exit ("FATAL:
    # exception not rethrown", exit -6) in about half the runs. Here the second signal
    # goes when the host's token is gone: its session is closing, or closed.
    monkeypatch.setenv("DISTARCH_TEST_LOGS", str(tmp_path))  # the host's stderr, kept
    path = write_deployment(tmp_path, corridor(far=True))
    async with (
        start_deployment(path, transport="zenoh", processes=True) as dep,
        watcher(dep.endpoints.values(), dep.plan.name) as watch,
    ):
        await watch.wait("nav2", True)
        await dep.step(3)
        dep.signal("nav2", signal.SIGINT)
        await watch.wait("nav2", False, timeout=10)
        with contextlib.suppress(ProcessLookupError):
            dep.signal("nav2", signal.SIGTERM)
        code = await asyncio.wait_for(dep.processes["nav2"].wait(), 10)
    err = next(tmp_path.glob("nav2.*.log")).read_text()
    assert code == 130, err
    assert "host nav2: stopped by SIGINT (Ctrl-C)" in err, err


@pytest.mark.asyncio
async def test_a_launch_that_cannot_start_fails_the_wait_at_once(tmp_path: Path) -> None:
    """The robot's port is taken for good: the launcher gives up, and the wait for the
    hosts' tokens says so with the launcher's stderr instead of waiting out its
    timeout (a CI run once spent 60 s there and said only TimeoutError)."""
    path, eps = launched(tmp_path, far=True, cycle={"max_cycles": None, "until": "never"})
    port = int(eps["robot"].rsplit(":", 1)[1])
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", port))
        taken.listen()
        async with watcher([e for h, e in eps.items() if h != "robot"], "faults") as watch:
            run = await Launch.start(path, tmp_path)
            with pytest.raises(AssertionError, match=r"(?s)ended \(exit code 1\).*Address"):
                await watch.wait_up(HOSTS, unless_ended=[run.proc], log=run.stderr, timeout=120)
    assert "robot" not in {h for h, a in watch.alive.items() if a}
