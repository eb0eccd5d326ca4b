"""``distarch run``: every host of a deployment as an OS process on this machine.

Each host gets a free loopback port; hosts connect in a full mesh (multicast
scouting off: nothing outside this machine is found or needed). The launcher
prefixes each host's output with its name, stops every host at the first failure
(or on Ctrl-C), and returns non-zero with the failing host's error.

By default the clock host records the run (MCAP, see :mod:`distarch.record`) in
``runs/<deployment>-<YYYYmmdd-HHMMSS>/run.mcap`` and the launcher draws the path
and timeline figures beside it when the run ends (also after a failure: the
record holds every cycle up to it).
"""

from __future__ import annotations

import asyncio
import contextlib
import datetime as _dt
import json
import os
import queue
import signal
import sys
import threading
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TextIO

from distarch.runtime.deployment import load_deployment
from distarch.runtime.ports import free_tcp_port, loopback_endpoint

from .forks import PARENT_ENV, Forked, ForkedProcess, fork_hosts
from .process import STOP_SIGNALS
from .viewer import VIEWER_WAIT, Viewer

EXIT_BAD_INPUT = 2  # distarch.cli's (not imported here: the CLI imports this module)

__all__ = ["launch", "main"]


class _Console:
    """The launcher's output, written by a thread of its own and never waited for.

    The hosts' lines pass through the launcher; were it to block on its own stdout (a
    pipe nobody reads, a paused pager), it would stop reading the hosts' pipes, the
    hosts would block on theirs and the robot would stop mid-cycle. So lines queue (a
    bounded number) and, when the queue is full, are dropped and counted; the count is
    printed when output flows again. A closed stdout ends the writing quietly.
    """

    LIMIT = 10_000

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self._queue: queue.Queue[str | None] = queue.Queue(self.LIMIT)
        self._dropped = 0
        self._thread = threading.Thread(target=self._write, name="distarch-run-out", daemon=True)
        self._thread.start()

    def put(self, line: str) -> None:
        try:
            self._queue.put_nowait(line)
        except queue.Full:
            self._dropped += 1

    def _write(self) -> None:
        while (line := self._queue.get()) is not None:
            try:
                if self._dropped:
                    n, self._dropped = self._dropped, 0
                    self._stream.write(f"[distarch run] {n} lines not shown (output not read)\n")
                self._stream.write(line + "\n")
                if self._queue.empty():
                    self._stream.flush()
            except (BrokenPipeError, ValueError, OSError):
                return  # closed: the CLI says so on its own next write

    def close(self, timeout: float = 5.0) -> None:
        """Write what is queued (for ``timeout`` seconds at most) and stop."""
        with contextlib.suppress(queue.Full):
            self._queue.put(None, timeout=timeout)
        self._thread.join(timeout)


async def _pump(name: str, stream: asyncio.StreamReader, tail: deque[str], out: _Console) -> None:
    while True:
        line = await stream.readline()
        if not line:
            return
        text = line.decode(errors="replace").rstrip()
        tail.append(text)
        out.put(f"[{name}] {text}")


#: A host's process: started anew, or forked from the launcher (:mod:`.forks`).
HostProcess = asyncio.subprocess.Process | ForkedProcess


async def _stop(procs: dict[str, HostProcess], grace: float = 5.0) -> None:
    for p in procs.values():
        if p.returncode is None:
            p.send_signal(signal.SIGTERM)
    try:
        async with asyncio.timeout(grace):
            for p in procs.values():
                await p.wait()
    except TimeoutError:
        for p in procs.values():
            if p.returncode is None:
                p.kill()
        for p in procs.values():
            await p.wait()


#: A free port found by binding port 0 can be taken by another program before the
#: host binds it; then the launch is tried again on new ports (this many times).
PORT_ATTEMPTS = 3


async def launch(
    path: str | Path,
    record: str | Path | None = None,
    view: Mapping[str, Any] | None = None,
    forks: dict[str, Forked] | None = None,
) -> int:
    """Run every host of the deployment at ``path``; 0 when all ended cleanly.

    ``record``: the clock host writes the run record there (MCAP, a cycle at a time).
    ``view``: also run the live view (``distarch view``, :mod:`.viewer`) with these
    settings (``port``, ``wait_client``). ``forks``: children forked for the hosts
    (:func:`.forks.fork_hosts`); each is taken by the first attempt that starts its
    host, the hosts without one are started as new processes.
    """
    for attempt in range(1, PORT_ATTEMPTS + 1):
        code, port_taken = await _launch_once(
            path, record, last=attempt == PORT_ATTEMPTS, view=view, forks=forks
        )
        if not port_taken:
            return code
        print(
            f"distarch run: a port was taken before its host could bind it; starting again"
            f" ({attempt + 1}/{PORT_ATTEMPTS})",
            file=sys.stderr,
        )
    return 1


async def _launch_once(
    path: str | Path,
    record: str | Path | None,
    *,
    last: bool,
    view: Mapping[str, Any] | None = None,
    forks: dict[str, Forked] | None = None,
) -> tuple[int, bool]:
    """One launch; the exit code, and whether it failed only for a port taken."""
    plan = load_deployment(path)
    endpoints = {h: loopback_endpoint(free_tcp_port()) for h in plan.host_names}
    procs: dict[str, HostProcess] = {}
    tails: dict[str, deque[str]] = {}
    console_out, console_err = _Console(sys.stdout), _Console(sys.stderr)
    pumps: list[asyncio.Task[None]] = []
    clock = plan.layout().clock
    viewer: Viewer | None = None
    if view is not None:
        # The viewer first, so that it sees cycle 0 (the clock waits for it, a while).
        # A secured deployment's viewer is its first listed observer (its own files).
        sec = plan.spec.zenoh.security
        name = sec.observers[0] if sec is not None and sec.observers else None
        page = view.get("page_port", 8766)
        viewer = Viewer(
            path,
            endpoints,
            port=int(view.get("port", 8765)),
            page_port=None if page is None else int(page),
            name=name,
            record=record,
        )
        if not await viewer.start(console_out, console_err, bool(view.get("wait_client"))):
            console_out.close()
            console_err.close()
            return 1, False
    for h in plan.host_names:
        argv = [
            "host",
            str(path),
            "--host",
            h,
            "--endpoints",
            json.dumps(endpoints),
            *(["--record", str(record)] if record and h == clock else []),
            *(["--wait-viewer", str(VIEWER_WAIT)] if viewer is not None and h == clock else []),
        ]
        forked = forks.pop(h, None) if forks else None
        if forked is not None:
            procs[h] = await forked.start(argv)
        else:
            procs[h] = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "distarch.cli",
                *argv,
                stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE,
                # The host itself asks the kernel for SIGTERM when this process dies
                # (distarch.hosts.process.main): no Python between fork and exec here.
                env={**os.environ, PARENT_ENV: str(os.getpid())},
            )
        tails[h] = deque(maxlen=20)
        out, err = procs[h].stdout, procs[h].stderr
        assert out is not None and err is not None
        pumps.append(asyncio.create_task(_pump(h, out, tails[h], console_out)))
        pumps.append(asyncio.create_task(_pump(h, err, tails[h], console_err)))
    # Where `distarch goal` finds this run (hosts that name their own endpoints in the
    # file use those instead; the file lists what the launcher chose for the others).
    # Written once the hosts are starting: the imports it needs would otherwise delay
    # every host by a tenth of a second.
    from distarch.runtime.operator import endpoints_file, write_endpoints
    from distarch.runtime.sessions import zenoh_settings

    reach: dict[str, str] = {}
    for h in plan.host_names:
        listen = zenoh_settings(plan, h, endpoints).listen
        if listen:
            reach[h] = listen[0]
    write_endpoints(plan.name, reach)
    clock_tail = tails[clock]
    failed: tuple[str, int] | None = None
    # Ctrl-C reaches the launcher and every host at once (one process group). A host
    # that exits 130 first must not be taken for a host that failed: the launcher's
    # own SIGINT, already delivered, is read in the loop's next turn.
    # SIGTERM (kill, systemctl stop, docker stop), SIGHUP (the terminal closed) and
    # SIGQUIT reach the launcher alone, or first: it stops every host as on Ctrl-C
    # (each publishes its safe state), instead of dying and leaving them to run on.
    loop = asyncio.get_running_loop()
    interrupted = asyncio.Event()
    signals: list[int] = []

    def on_signal(sig: int) -> None:
        if not signals and sig != signal.SIGINT:
            name = signal.Signals(sig).name
            console_err.put(f"distarch run: stopped by {name}; stopping the hosts")
        signals.append(sig)
        interrupted.set()

    for sig in STOP_SIGNALS:
        loop.add_signal_handler(sig, on_signal, sig)
    ctrl_c = asyncio.create_task(interrupted.wait())
    try:
        waiters: dict[asyncio.Task[Any], str] = {
            asyncio.create_task(p.wait()): h for h, p in procs.items()
        }
        pending: set[asyncio.Task[Any]] = {*waiters, ctrl_c}
        while pending - {ctrl_c} and not interrupted.is_set():
            done, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_COMPLETED)
            for t in done - {ctrl_c}:
                code: int = t.result()
                if code == 130 and not interrupted.is_set():
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(interrupted.wait(), 1.0)
                if code != 0 and failed is None:
                    failed = (waiters[t], code)
            if failed is not None:
                break
    finally:
        for sig in STOP_SIGNALS:
            loop.remove_signal_handler(sig)
        ctrl_c.cancel()
        await _stop(procs)
        if viewer is not None:
            await viewer.stop()
        await asyncio.gather(*pumps, return_exceptions=True)
        endpoints_file(plan.name).unlink(missing_ok=True)
        console_out.close()
        console_err.close()
    # A run that printed a cycle has started: a later failure is not a port race.
    started = any(line.startswith("cycle ") for line in clock_tail)
    if interrupted.is_set():
        return 130, False
    if failed is not None:
        host, code = failed
        from distarch.hosts.process import EXIT_GOALS_UNMET

        if host == clock and code == EXIT_GOALS_UNMET:
            # Not a failure of a host: the run did not reach its goals in its cycles.
            print(f"distarch run: {tails[host][-1] if tails[host] else 'goals unmet'}",
                  file=sys.stderr)  # fmt: skip
            return EXIT_GOALS_UNMET, False
        text = "\n  ".join(tails[host]) or "(no output)"
        if not last and "Address already in use" in text and not started:
            return 1, True
        print(f"distarch run: host {host!r} failed (exit code {code}):\n  {text}", file=sys.stderr)
        return 1, False
    return 0, False


def record_path(
    deployment: str, record: str | Path | None, out: str | Path | None
) -> tuple[Path, Path]:
    """Where the record and its figures go: ``(record file, figures directory)``.

    ``record`` given: there, figures in ``out`` or beside it. Else
    ``out/run.mcap``, or ``runs/<deployment>-<YYYYmmdd-HHMMSS>/run.mcap``.
    """
    from .process import check_record_path

    if record is not None:
        rec = check_record_path(record).resolve()
        return rec, Path(out).resolve() if out is not None else rec.parent
    if out is None:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{deployment}-{stamp}"
    d = Path(out).resolve()
    return d / "run.mcap", d


def _figures(record: Path, out: Path) -> None:
    """Draw the record's figures and print where everything is; never raises."""
    print(f"record: {record}")
    try:
        from distarch.record.plot import plot_run
        from distarch.record.reader import read_record

        rec = read_record(record)
        if not rec.cycles:
            print("figures: none (no cycle recorded)")
            return
        path, timeline = plot_run(rec, out)
    except Exception as e:  # the run's outcome stands; say why there are no figures
        print(f"figures: not drawn ({type(e).__name__}: {e})", file=sys.stderr)
        return
    print(f"figures: {path}")
    print(f"         {timeline}")


def prefork(path: str | Path) -> dict[str, Forked]:
    """Fork a waiting child for each host of the file at ``path`` (:mod:`.forks`),
    before anything of the file's own runs here: the children are forked once distarch,
    Zenoh and (for a simulator host) the simulator are imported, and before the file's
    plugins are, so no thread or state of a user's module (an OpenMP pool that a
    vision behavior starts, say) is forked with them; each host imports its plugins
    itself. Empty if the file does not parse or forking is not safe here."""
    import distarch.hosts.process  # noqa: F401  (what every host imports first)
    from distarch.errors import DistarchError
    from distarch.runtime.deployment import read_spec

    with contextlib.suppress(ImportError):
        import uvloop  # noqa: F401  (the hosts' event loop, where installed)
    try:
        spec, _ = read_spec(path)
    except DistarchError:  # the file's load, next, says what is wrong
        return {}
    if spec.world is not None:
        import sim.plugin  # noqa: F401  (numpy, pymunk: the simulator host's)
    return fork_hosts([h.name for h in spec.hosts])


def main(
    path: str | Path,
    record: str | Path | None = None,
    *,
    out: str | Path | None = None,
    no_record: bool = False,
    view: Mapping[str, Any] | None = None,
    forks: dict[str, Forked] | None = None,
) -> int:
    """Blocking entry point of ``distarch run``; 130 on Ctrl-C.

    Records the run and draws its figures unless ``no_record`` (see
    :func:`record_path` for where). ``forks``: the hosts' children from
    :func:`prefork` (none: every host is started anew); whoever forked them releases
    those no host was started in (:func:`.forks.release`).
    """
    rec: Path | None = None
    figs: Path | None = None
    if not no_record:
        rec, figs = record_path(load_deployment(path).name, record, out)
        try:
            rec.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:  # a path that cannot be a folder: one line, exit 2
            print(f"distarch run: cannot write the record in {rec.parent}: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        code = asyncio.run(launch(path, rec, view, forks))
    except KeyboardInterrupt:
        code = 130
    if rec is not None and figs is not None and rec.exists():
        _figures(rec, figs)
    return code
