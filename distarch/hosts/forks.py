"""``distarch run``'s hosts forked from the launcher, not started as new interpreters.

Started as ``python -m distarch.cli host ...``, each host imports distarch, pydantic,
Zenoh, YAML, numpy and the deployment's plugins again: 0.5-0.6 s of CPU per host
(``python -X importtime``), every host at once, so on a two-CPU machine experiment C
spent 1.6-1.9 s between the launch and its first cycle. The launcher has imported
imported most of that already. So :func:`fork_hosts`, called by the launcher
(:func:`~.launcher.prefork`) before it starts any thread, event loop or Zenoh session
and before it imports the file's plugins (a user's code, whose threads must not be
forked), forks one child per host; each child waits, doing nothing, for its command
line on a pipe, and imports the plugins itself when its host loads the file.
When the launcher starts that host (:meth:`Forked.start`), it writes the host's
arguments and the child runs exactly what ``distarch host`` runs
(:func:`distarch.cli.main`), its output on two pipes the launcher reads as it read a
started process's. The launcher watches it through a pidfd, so it stops, signals and
reaps a forked host as it did a started one (:class:`ForkedProcess`).

Forking is taken only where it is safe, and otherwise the launcher starts its hosts
as before: on Linux with ``os.pidfd_open``; when the launcher runs a single Python
thread and every other thread of the process is one that a fork leaves behind
cleanly (numpy's OpenBLAS pool, which re-creates itself in the child), told apart by
carrying the main thread's name (Zenoh's and Tokio's threads carry their own, so a
launcher that opened a Zenoh session does not fork); and unless ``DISTARCH_FORK=0``.
A second launch attempt (a port taken, see :data:`~.launcher.PORT_ATTEMPTS`) starts
its hosts anew.

A forked host is a process of its own: its own memory (copy-on-write), event loop,
Zenoh session, signals, and exit code. What it shares with the launcher is what an
``exec`` would have rebuilt the same: the imported modules. Its ``random`` generator
is reseeded (a fork copies the parent's state), and its process name (``top``,
``ps -o comm``, ``pgrep``) says which host it is: ``distarch-<host>`` (15 characters
at most), since its command line is the launcher's.
"""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import ctypes
import gc
import json
import os
import random
import signal
import sys
import threading
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field

__all__ = [
    "PARENT_ENV",
    "Forked",
    "ForkedProcess",
    "die_with_launcher",
    "die_with_parent",
    "fork_hosts",
    "fork_possible",
    "release",
]


def _load_libc() -> ctypes.CDLL | None:
    # The process's own symbols (libc's prctl among them on Linux), opened here, in the
    # launcher, once: a child between fork and exec must not look for libraries.
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None


_LIBC = _load_libc() if sys.platform == "linux" else None
# Looked up here, once: a forked child must not resolve symbols (dlsym takes a lock).
_PRCTL = getattr(_LIBC, "prctl", None) if _LIBC is not None else None

#: The exit code of a forked child whose host failed in a way no handler reported
#: (an exception escaping ``distarch.cli.main``): the interpreter's own code for it.
EXIT_UNCAUGHT = 1


def _thread_names() -> list[str]:
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return []
    names = []
    for t in tasks:
        try:
            with open(f"/proc/self/task/{t}/comm") as f:
                names.append(f.read().strip())
        except OSError:  # the thread ended meanwhile
            continue
    return names


def fork_possible() -> str | None:
    """Why this process may not fork its hosts (``None``: it may)."""
    if os.environ.get("DISTARCH_FORK", "1") == "0":
        return "DISTARCH_FORK=0"
    if not hasattr(os, "fork") or not hasattr(os, "pidfd_open"):
        return "no fork or pidfd_open on this platform"
    try:
        os.close(os.pidfd_open(os.getpid()))
    except OSError as e:  # a kernel older than 5.3, or a sandbox refusing it
        return f"pidfd_open: {e}"
    if threading.active_count() != 1:
        return f"{threading.active_count()} Python threads"
    # Zenoh's runtime, once a session was opened (even closed since), runs threads of
    # its own names (rx-0, tx-0, net-0, ...): seen here, no fork.
    names = _thread_names()
    if not names or any(n != names[0] for n in names):
        return f"threads {sorted(set(names))}"
    return None


@dataclass
class Forked:
    """A forked child that waits for its host's command line (the launcher's side)."""

    host: str
    pid: int
    control: int
    """The write end of the child's command pipe (closed once written: the child reads
    to its end)."""
    stdout: int
    stderr: int
    started: bool = field(default=False)

    async def start(self, argv: Sequence[str]) -> ForkedProcess:
        """Run ``distarch <argv>`` in the child; the process as the launcher watches it."""
        if self.started:
            raise RuntimeError(f"host {self.host}: its forked process was started already")
        self.started = True
        try:
            os.write(self.control, json.dumps(list(argv)).encode())
        except BrokenPipeError:  # it ended already (a Ctrl-C): its exit code says so
            pass
        finally:
            os.close(self.control)
        proc = ForkedProcess(self.pid)
        await proc.connect(self.stdout, self.stderr)
        return proc


class ForkedProcess:
    """A forked host as ``asyncio.subprocess.Process`` offers a started one: ``pid``,
    ``returncode`` (negative: the signal that ended it), ``stdout`` and ``stderr``
    streams, :meth:`wait`, :meth:`send_signal`, :meth:`terminate` and :meth:`kill`.

    Its end is seen on a pidfd (readable once the child has exited) and reaped with
    ``waitpid`` on that pid only, so asyncio's own child watcher, which waits for the
    processes it started, never takes this one's status."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None
        self.stdout: asyncio.StreamReader | None = None
        self.stderr: asyncio.StreamReader | None = None
        self._loop = asyncio.get_running_loop()
        self._done: asyncio.Future[int] = self._loop.create_future()
        self._pidfd = os.pidfd_open(pid)
        self._loop.add_reader(self._pidfd, self._reap)

    async def connect(self, stdout: int, stderr: int) -> None:
        self.stdout = await self._reader(stdout)
        self.stderr = await self._reader(stderr)

    async def _reader(self, fd: int) -> asyncio.StreamReader:
        reader = asyncio.StreamReader(limit=2**16)
        await self._loop.connect_read_pipe(
            lambda: asyncio.StreamReaderProtocol(reader), os.fdopen(fd, "rb", buffering=0)
        )
        return reader

    def _reap(self) -> None:
        try:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
        except ChildProcessError:  # reaped elsewhere: its status is lost
            pid, status = self.pid, 255 << 8
        if pid == 0:
            return
        self._loop.remove_reader(self._pidfd)
        os.close(self._pidfd)
        self.returncode = os.waitstatus_to_exitcode(status)
        if not self._done.done():
            self._done.set_result(self.returncode)

    async def wait(self) -> int:
        return await asyncio.shield(self._done)

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def fork_hosts(hosts: Sequence[str]) -> dict[str, Forked]:
    """One waiting child per host (empty when :func:`fork_possible` says no)."""
    if fork_possible() is not None:
        return {}
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()  # what is buffered here would be written again by every child
    gc.freeze()  # the children's collectors leave the shared pages alone (no copies)
    out: dict[str, Forked] = {}
    parent = os.getpid()
    for host in hosts:
        control_r, control_w = os.pipe()
        out_r, out_w = os.pipe()
        err_r, err_w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: never returns
            inherited = [fd for f in out.values() for fd in (f.control, f.stdout, f.stderr)]
            _child(host, parent, control_r, out_w, err_w, [control_w, out_r, err_r, *inherited])
        os.close(control_r)
        os.close(out_w)
        os.close(err_w)
        out[host] = Forked(host, pid, control_w, out_r, err_r)
    gc.unfreeze()
    return out


def release(forks: dict[str, Forked]) -> None:
    """The children no host was started in: told to end (their pipe closes), reaped."""
    for f in forks.values():
        if f.started:
            continue
        for fd in (f.control, f.stdout, f.stderr):
            with contextlib.suppress(OSError):
                os.close(fd)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(f.pid, 0)
        f.started = True


#: Set by the launcher for a host it starts anew (not forked): the launcher's pid.
PARENT_ENV = "DISTARCH_LAUNCHER_PID"


def die_with_launcher() -> None:
    """A host started anew by the launcher (``PARENT_ENV`` set): die with it as a forked
    host does, and leave at once if it is gone already."""
    parent = os.environ.pop(PARENT_ENV, None)
    if parent is None or not parent.isdigit():
        return
    die_with_parent()
    if os.getppid() != int(parent):
        os._exit(130)


def die_with_parent() -> None:
    """Have the kernel send this process SIGTERM when the launcher dies (Linux's
    ``PR_SET_PDEATHSIG``), whatever kills it (SIGKILL included): a host must not drive
    on, unsupervised, once ``distarch run`` is gone. Called in the child, before it
    runs anything else; nothing where prctl is missing."""
    if _PRCTL is not None:
        with contextlib.suppress(Exception):
            _PRCTL(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG


def _name(host: str) -> None:
    """The process's name (``/proc/<pid>/comm``: top, ps -o comm, pgrep), 15 bytes."""
    if _PRCTL is not None:
        with contextlib.suppress(Exception):
            _PRCTL(15, f"distarch-{host}".encode()[:15], 0, 0, 0)  # PR_SET_NAME


def _child(host: str, parent: int, control: int, out_w: int, err_w: int, close: list[int]) -> None:
    """The forked child: wait for the command line, run it as ``distarch`` would,
    leave with its exit code. Never returns, whatever happens."""
    code = EXIT_UNCAUGHT
    try:
        die_with_parent()
        if os.getppid() != parent:  # the launcher died before that: stop at once
            os._exit(130)
        for fd in close:
            with contextlib.suppress(OSError):
                os.close(fd)
        os.dup2(out_w, 1)
        os.dup2(err_w, 2)
        os.close(out_w)
        os.close(err_w)
        _name(host)
        random.seed()
        nprandom = sys.modules.get("numpy.random")  # imported: reseeded (38 ms otherwise)
        if nprandom is not None:
            with contextlib.suppress(Exception):
                nprandom.seed()
        data = b""
        while chunk := os.read(control, 65536):
            data += chunk
        os.close(control)
        if not data:  # never started: the launcher released it
            os._exit(0)
        argv = json.loads(data)
        from distarch import cli

        try:
            code = cli.main(argv)
        except SystemExit as e:  # argparse, or a sys.exit in a plugin
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
            if isinstance(e.code, str):
                print(e.code, file=sys.stderr)
        # As an interpreter that ends: the exit functions (logging's flush, the
        # modules' own), unless a Zenoh session was abandoned (see cli._exit: the
        # teardown could abort the process).
        zt = sys.modules.get("distarch.runtime.zenoh_transport")
        if zt is None or not zt.abandoned_sessions():
            atexit._run_exitfuncs()
    except KeyboardInterrupt:  # Ctrl-C before the host took the signals over
        code = 130
    except BaseException:
        with contextlib.suppress(Exception):
            traceback.print_exc()
        code = EXIT_UNCAUGHT
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code)
