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
from distarch.runtime.transport import TransportError
from distarch.runtime.zenoh_transport import ZenohSettings, ZenohTransport
from distarch.yamlfile import read_text_file

if TYPE_CHECKING:
    from distarch.record.writer import RunRecorder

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


def zenoh_settings(plan: Plan, host: str, endpoints: Mapping[str, str] | None) -> ZenohSettings:
    """The Zenoh session of ``host``: the file's settings, or the launcher's endpoints.

    With ``endpoints`` (host -> its listening endpoint, from ``distarch run``), a
    host with no listen/connect of its own listens on its endpoint and connects to
    the endpoints of the hosts listed before it: one link per pair, a full mesh.

    With security on (``zenoh: {security: ...}``, :mod:`distarch.runtime.security`)
    every endpoint is ``tls/``; behavior hosts are clients that listen nowhere and
    (under ``distarch run``) connect to the listening hosts, which mesh among
    themselves and carry the access-control policy. Raises :class:`ConfigError` if
    one of the host's security files is missing.
    """
    spec = plan.host(host).zenoh or plan.spec.zenoh
    listen = tuple(spec.listen)
    connect = tuple(spec.connect)
    sec = plan.security(host)
    # The launcher meshes every pair of hosts itself: no gossip, which after a frozen
    # peer came back now and then left a link carrying one direction only.
    meshed = bool(endpoints) and not listen and not connect
    gossip = spec.gossip if spec.gossip is not None else (False if meshed else None)
    if sec is None:
        if meshed:
            assert endpoints is not None
            names = plan.host_names
            listen = (endpoints[host],)
            connect = tuple(endpoints[h] for h in names[: names.index(host)] if h in endpoints)
        return ZenohSettings(
            mode=spec.mode, listen=listen, connect=connect, lease_ms=spec.lease_ms, gossip=gossip
        )

    from distarch.runtime import security

    layout = plan.layout()
    modes: dict[str, security.Mode] = {
        h: "client" if h in layout.behavior_hosts else (plan.host(h).zenoh or plan.spec.zenoh).mode
        for h in plan.host_names
    }
    listeners = [h for h in plan.host_names if modes[h] != "client"]
    if endpoints and not listen and not connect:
        tls = {h: security.tls_endpoint(e) for h, e in endpoints.items()}
        if modes[host] == "client":
            connect = tuple(tls[h] for h in listeners if h in tls)
        else:
            listen = (tls[host],)
            connect = tuple(tls[h] for h in listeners[: listeners.index(host)] if h in tls)

    def path(template: str, what: str) -> str:
        p = plan.security_path(template, host)
        if not p.is_file():
            raise ConfigError(f"host {host}: security {what} {p} is missing")
        return str(p)

    password = dictionary = None
    if sec.usrpwd is not None:
        pw_file = path(sec.usrpwd.password, "password file")
        password = read_text_file(pw_file, limit=4096, what="password file").strip()
        if modes[host] != "client":
            dictionary = path(sec.usrpwd.dictionary, "user dictionary")
    creds = security.Credentials(
        root_ca=path(sec.root_ca, "root CA certificate"),
        certificate=path(sec.certificate, "certificate"),
        private_key=path(sec.private_key, "private key"),
        verify_name=sec.verify_name,
        password=password,
        dictionary_file=dictionary,
    )
    extra = security.security_extra(
        layout, host, creds, modes, acl=sec.access_control, operators=sec.operators
    )
    return ZenohSettings(
        mode=modes[host],
        listen=() if modes[host] == "client" else listen,
        connect=connect,
        lease_ms=spec.lease_ms,
        gossip=gossip,
        extra=extra,
    )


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
) -> int:
    """Run ``host`` of the deployment at ``path`` until the run stops; the exit code."""
    plan = load_deployment(path)
    layout = plan.layout()
    recorder = open_recorder(plan, record) if record and layout.clock == host else None
    transport = ZenohTransport(zenoh_settings(plan, host, endpoints), name=host)

    def on_cycle(r: CycleReport) -> None:
        _progress(r, progress_every, node.user_goals)
        if recorder is not None:  # each cycle is on disk when write() returns
            recorder.write(r)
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
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, _stopped_by, sig, task)
        # SIGUSR1: say what the host is doing (a stuck run's first question).
        loop.add_signal_handler(signal.SIGUSR1, lambda: log.warning("%s", node.state()))
    with recorder if recorder is not None else contextlib.nullcontext():
        try:
            await transport.start()
            if ready is not None:
                await ready()
            settle_memory()
            stats = await node.run()
        finally:
            if close is not None:
                close()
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

_STOP_SIGNAL: list[int] = []  # the signal that stopped this process's run, if any


def _stopped_by(sig: int, task: asyncio.Task[Any]) -> None:
    _STOP_SIGNAL.append(sig)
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
    path: str, host: str, endpoints: Mapping[str, str] | None, record: str | None = None
) -> int:
    """Blocking entry point: run the host, turn errors into a message and exit code 1."""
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
        return run_event_loop(run_host(path, host, endpoints, record=record))
    except (DistarchError, TransportError) as e:
        text = str(e)
        prefix = "" if text.startswith(f"host {host}:") else f"host {host}: "
        print(f"{prefix}{text}", file=sys.stderr, flush=True)
        return 1
    except (KeyboardInterrupt, asyncio.CancelledError) as e:  # a signal cancels the run
        if _STOP_SIGNAL:
            name = "SIGTERM" if _STOP_SIGNAL[-1] == signal.SIGTERM else "SIGINT (Ctrl-C)"
        else:  # before run_host took the signals over: asyncio's own Ctrl-C handling
            name = "SIGINT (Ctrl-C)" if isinstance(e, KeyboardInterrupt) else "cancellation"
        print(f"host {host}: stopped by {name}", file=sys.stderr, flush=True)
        return 130
