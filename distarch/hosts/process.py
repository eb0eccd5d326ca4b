"""One host of a deployment, as an OS process: ``distarch host DEPLOYMENT --host NAME``.

Builds the host's parts from the deployment file, opens its Zenoh session, takes
part in every cycle, and always closes the session on the way out (Ctrl-C,
SIGTERM, an exception): an open session would keep Zenoh's threads, and the
process, alive.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import os
import signal
import sys
from collections.abc import Awaitable, Callable, Coroutine, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from distarch.errors import ConfigError, DistarchError
from distarch.runtime.deployment import Plan, load_deployment
from distarch.runtime.host import CycleReport, Host, HostParts
from distarch.runtime.sessions import zenoh_settings
from distarch.runtime.transport import TransportError
from distarch.runtime.zenoh_transport import ZenohTransport

if TYPE_CHECKING:
    from distarch.record.writer import RunRecorder

    from .view_feed import ViewFeed

__all__ = [
    "EXIT_GOALS_UNMET",
    "check_record_path",
    "host_parts",
    "open_recorder",
    "run_host",
    "settle_memory",
    "zenoh_settings",
]

log = logging.getLogger("distarch.hosts")


def host_parts(plan: Plan, host: str) -> HostParts:
    """What ``host`` runs, built from the plan (fresh objects)."""
    spec = plan.host(host)
    return HostParts(
        name=host,
        goals=plan.goal_set(host),
        auctions=tuple(spec.mutexes),
        devices=plan.device_set(host),
    )


def check_record_path(record: str | Path) -> Path:
    """``record`` as a path for an MCAP run record; :class:`ConfigError` otherwise."""
    p = Path(record)
    if p.suffix != ".mcap":
        raise ConfigError(
            f"--record {record}: run records are MCAP files; give a path ending in .mcap"
        )
    if p.exists() and p.is_dir():
        raise ConfigError(f"--record {record}: is a directory")
    return p


def open_recorder(plan: Plan, record: str | Path) -> RunRecorder:
    """A :class:`~distarch.record.writer.RunRecorder` for a run of ``plan`` at ``record``."""
    from distarch.record.writer import RunRecorder, meta_from_plan

    p = check_record_path(record)
    p.parent.mkdir(parents=True, exist_ok=True)
    return RunRecorder(p, deployment=plan.name, meta=meta_from_plan(plan))


def _progress(report: CycleReport, every: int, users: frozenset[str]) -> None:
    """One line every ``every`` cycles, and whenever a user goal is met or added or a
    host is declared gone or joins (sub-goals such as 'clear of obstacles' come and go
    too often to print)."""
    met = [e.goal for e in report.events if e.event == "met" and e.goal in users]
    added = [e.goal for e in report.events if e.event == "added" and report.cycle > 0]
    if report.cycle % every == 0 or met or added or report.gone or report.joined:
        # The owner whose command was applied (a winner's delegate, say), not the winner.
        own = report.owners
        owners = "  ".join(f"{m}->{own.get(m) or '-'}" for m in report.auctions)
        extra = "".join(
            [
                f"  met: {', '.join(met)}" if met else "",
                f"  added: {', '.join(added)}" if added else "",
                f"  gone: {', '.join(report.gone)}" if report.gone else "",
                f"  joined: {', '.join(report.joined)}" if report.joined else "",
            ]
        )
        print(f"cycle {report.cycle:5d}  t={report.t:7.2f}s  {owners}{extra}", flush=True)


async def run_host(
    path: str | Path,
    host: str,
    endpoints: Mapping[str, str] | None = None,
    *,
    progress_every: int = 50,
    record: str | Path | None = None,
    wait_viewer: float | None = None,
) -> int:
    """Run ``host`` of the deployment at ``path`` until the run stops; the exit code.

    The clock host also publishes each cycle's record to viewers while one subscribes
    (:class:`~distarch.hosts.view_feed.ViewFeed`); ``wait_viewer``: seconds it waits,
    once, before joining the run, for a viewer's subscriber (``distarch run --view``).
    """
    _STOP_SIGNAL.clear()  # a run of its own (an embedding program may run several)
    _CLOSING.clear()
    plan = load_deployment(path)
    layout = plan.layout()
    recorder = open_recorder(plan, record) if record and layout.clock == host else None
    transport = ZenohTransport(zenoh_settings(plan, host, endpoints, alone=True), name=host)
    feed: ViewFeed | None = None

    def on_cycle(r: CycleReport) -> None:
        _progress(r, progress_every, node.user_goals)
        written = None
        if recorder is not None:  # each cycle is on disk when write() returns
            written = recorder.write(r)
        if feed is not None:
            feed(r, written)
        if report is not None:
            report(r)

    node = Host.from_plan(
        plan, host, transport, on_cycle=on_cycle if layout.clock == host else None
    )
    # A device set's optional hooks (a real robot's: distarch.ros2.devices): wait for
    # its first readings before joining, see each cycle's report on the clock, and
    # close on every way out (a real robot's safe state is published there).
    devices = node.parts.devices
    report: Callable[[CycleReport], None] | None = getattr(devices, "report", None)
    ready: Callable[[], Awaitable[None]] | None = getattr(devices, "wait_ready", None)
    close: Callable[[], None] | None = getattr(devices, "close", None)
    loop = asyncio.get_running_loop()
    task = asyncio.current_task()
    if task is not None:
        # Both signals through the loop's own handlers: the loop wakes at once and the
        # run is cancelled (then cleaned up: tokens removed, the session closed). A
        # Ctrl-C left to asyncio.Runner's handler under uvloop was now and then never
        # acted on (a host that went on cycling after SIGINT, seen in the fault tests).
        for sig in STOP_SIGNALS:
            loop.add_signal_handler(sig, _stopped_by, sig, task)
        # SIGUSR1: say what the host is doing (a stuck run's first question).
        loop.add_signal_handler(signal.SIGUSR1, lambda: log.warning("%s", node.state()))
    with recorder if recorder is not None else contextlib.nullcontext():
        try:
            await transport.start()
            if layout.clock == host:
                # Imported here: the record's schemas behind it cost the other hosts
                # about 45 ms of start-up CPU each, for nothing.
                from .view_feed import ViewFeed

                feed = ViewFeed(plan, host, transport, recorder)
                if wait_viewer:
                    await feed.wait(wait_viewer)
            if ready is not None:
                await ready()
            settle_memory()
            stats = await node.run()
        finally:
            # A signal from now on (the launcher's SIGTERM after the terminal's Ctrl-C)
            # must not cancel the close below: a session left half-closed can abort
            # the interpreter's exit (SIGABRT, "exception not rethrown").
            _CLOSING.append(True)
            if close is not None:
                close()
            if feed is not None:
                feed.close()
            await transport.close()
        if recorder is not None:
            recorder.close(node.stop_reason)  # /end says why the run ended
    if layout.clock == host and node.reports:
        last = node.reports[-1]
        users = node.user_goals
        met = [(e.goal, e.cycle, e.t) for e in node.goals_met if e.goal in users]
        print(f"run ended after {stats.cycles} cycles (t={last.t:.2f}s)")
        for goal, cycle, t in met:
            print(f"  goal {goal} met at cycle {cycle}, t={t:.2f}s")
        if feed is not None and (line := feed.summary()) is not None:
            print(line)
        if stats.rejected_messages or stats.rejected_commands:
            print(
                f"  rejected messages: {dict(stats.rejected_messages)},"
                f" rejected commands: {stats.rejected_commands}"
            )
    if layout.clock == host and node.unmet_at_end and layout.cycle.until_goals_met:
        print(
            f"host {host}: the run reached its cycle limit ({layout.cycle.max_cycles}) with"
            f" goals unmet: {', '.join(node.unmet_at_end)}",
            file=sys.stderr,
            flush=True,
        )
        return EXIT_GOALS_UNMET
    return 0


#: The clock host's exit code (and ``distarch run``'s) when the run reached its cycle
#: limit with user goals unmet (``until: goals_met``): it did not do what it was for.
EXIT_GOALS_UNMET = 3

_STOP_SIGNAL: list[int] = []  # the signals that came to stop this process's run, in order
_CLOSING: list[bool] = []  # non-empty once the run is being closed

#: The signals that stop a host the way SIGTERM does: the run is cancelled, the devices
#: closed (a real robot's safe state published), the tokens withdrawn and the session
#: closed. A closed terminal or a dropped ssh connection (SIGHUP) and SIGQUIT too: a
#: robot must not be left driving because its controller was stopped some other way.
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGQUIT)
_SIGNAL_NAMES = {
    signal.SIGTERM: "SIGTERM",
    signal.SIGINT: "SIGINT (Ctrl-C)",
    signal.SIGHUP: "SIGHUP (terminal closed)",
    signal.SIGQUIT: "SIGQUIT",
}


def _leave_at_once(sig: int, frame: object) -> None:
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(130)


def _stopped_by(sig: int, task: asyncio.Task[Any]) -> None:
    """A stop signal cancels the run, unless the run is closing already (see
    run_host's ``finally``; the close is bounded in time): then it is only noted, so that
    the launcher's SIGTERM after the terminal's SIGINT cannot cut the close short."""
    _STOP_SIGNAL.append(sig)
    if not _CLOSING:
        task.cancel()


def settle_memory() -> None:
    """Before the first cycle: freeze what start-up built, collect young objects less often.

    Everything built so far lives as long as the process: ``gc.freeze`` keeps the
    collector from walking it again and again (long pauses on the cycle's p99
    otherwise). A cycle allocates a few thousand short-lived containers; a larger
    first-generation threshold collects them a few times a second instead of a few
    times a cycle (the objects are freed by reference counting anyway; the collector
    is only there for cycles of references, which the runtime does not make).
    """
    gc.collect()
    gc.freeze()
    gc.set_threshold(20_000, 20, 20)


def run_event_loop(main: Coroutine[Any, Any, int]) -> int:
    """``asyncio.run``, on uvloop where it is installed (``pip install distarch[fast]``;
    ``DISTARCH_UVLOOP=0`` turns it off): measured about 1.3x on Zenoh round trips."""
    if os.environ.get("DISTARCH_UVLOOP", "1") != "0":
        try:
            import uvloop
        except ImportError:
            pass
        else:
            result: int = uvloop.run(main)
            return result
    return asyncio.run(main)


def main(
    path: str,
    host: str,
    endpoints: Mapping[str, str] | None,
    record: str | None = None,
    wait_viewer: float | None = None,
) -> int:
    """Blocking entry point: run the host, turn errors into a message and exit code 1."""
    from .forks import die_with_launcher

    die_with_launcher()  # started anew by distarch run: do not outlive it
    # Under `distarch run` (which alone passes the endpoints) the launcher prefixes each
    # line with the host's name; a host on its own names itself. DISTARCH_LOG=INFO (or
    # DEBUG) says more.
    prefix = "" if endpoints is not None else f"[{host}] "
    level = os.environ.get("DISTARCH_LOG", "WARNING").upper()
    logging.basicConfig(
        level=getattr(logging, level, logging.WARNING),
        format=f"{prefix}%(levelname)s %(message)s",
    )
    try:
        try:
            return run_event_loop(
                run_host(path, host, endpoints, record=record, wait_viewer=wait_viewer)
            )
        finally:
            # The run is over (its loop closed, and with it the loop's SIGINT handler):
            # a Ctrl-C from now on (a second one, or the launcher's beside the
            # terminal's) ends the process at once instead of raising
            # KeyboardInterrupt in whatever teardown is under way.
            for sig in STOP_SIGNALS:
                signal.signal(sig, _leave_at_once)
    except (DistarchError, TransportError) as e:
        text = str(e)
        prefix = "" if text.startswith(f"host {host}:") else f"host {host}: "
        print(f"{prefix}{text}", file=sys.stderr, flush=True)
        return 1
    except (KeyboardInterrupt, asyncio.CancelledError) as e:  # a signal cancels the run
        if _STOP_SIGNAL:  # the first: what the person did (the launcher's SIGTERM follows)
            name = _SIGNAL_NAMES.get(signal.Signals(_STOP_SIGNAL[0]), str(_STOP_SIGNAL[0]))
        else:  # before run_host took the signals over: asyncio's own Ctrl-C handling
            name = "SIGINT (Ctrl-C)" if isinstance(e, KeyboardInterrupt) else "cancellation"
        print(f"host {host}: stopped by {name}", file=sys.stderr, flush=True)
        return 130
