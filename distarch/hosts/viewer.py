"""``distarch run --view``: the live view as a process beside the hosts.

The launcher starts ``distarch view`` first (it connects to the clock's endpoint and
waits for it to listen), waits for its server to be up (and, with ``--view-wait``, for
a client to subscribe), then starts the hosts, telling the clock to wait up to
:data:`VIEWER_WAIT` seconds for the viewer's subscriber before cycle 0 (so the view
starts at cycle 0). The viewer starts at the hosts' priority and lowers its own to
:data:`VIEWER_NICE` once it observes. From then on nothing waits for the viewer: if it
dies, the launcher says so and the run goes on; when the run ends, the viewer is
stopped.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import sys
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

__all__ = ["VIEWER_NICE", "VIEWER_WAIT", "Viewer"]

VIEWER_WAIT = 30.0
"""Seconds the clock waits, once before the run, for the viewer's subscriber (it
ends as soon as the subscriber comes: only a viewer that never links costs them)."""
VIEWER_NICE = 10
"""The viewer's niceness (``nice``) once it observes: the hosts have the CPU first.
It starts at theirs: started below them, on a machine whose cores were all busy, its
few CPU-seconds of start-up took minutes, and the clock ran without it."""
_READY = "view: ws://"
_CLIENT = "view: a client subscribed"


class _Out(Protocol):
    def put(self, line: str) -> None: ...


class Viewer:
    """The ``distarch view`` process of a launch."""

    def __init__(
        self,
        path: str | Path,
        endpoints: Mapping[str, str],
        *,
        port: int,
        page_port: int | None = None,
        name: str | None = None,
        record: str | Path | None = None,
    ) -> None:
        self._path = path
        self._endpoints = dict(endpoints)
        self._port = port
        self._page_port = page_port
        self._record = record
        self._name = name
        self._proc: asyncio.subprocess.Process | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._ready = asyncio.Event()
        self._client = asyncio.Event()
        self._stopping = False
        self.tail: deque[str] = deque(maxlen=20)
        self.url: str | None = None

    async def start(self, out: _Out, err: _Out, wait_client: bool) -> bool:
        """Start the viewer; whether it came up (else its last lines are printed)."""
        self._proc = proc = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "distarch.cli",
            "view",
            str(self._path),
            "--endpoints",
            json.dumps(self._endpoints),
            "--port",
            str(self._port),
            *(["--no-page"] if self._page_port is None else ["--page-port", str(self._page_port)]),
            *(["--as", self._name] if self._name else []),
            *(["--complete-from", str(self._record)] if self._record else []),
            "--nice",
            str(VIEWER_NICE),
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
        )
        assert proc.stdout is not None and proc.stderr is not None
        self._tasks = [
            asyncio.create_task(self._pump(proc.stdout, out)),
            asyncio.create_task(self._pump(proc.stderr, err)),
        ]
        exited = asyncio.create_task(proc.wait())
        ok = await self._until(self._ready, exited)
        if ok and wait_client:
            out.put(f"[distarch run] waiting for a client of the live view at {self.url}")
            ok = await self._until(self._client, exited)
        exited.cancel()
        if not ok:
            await asyncio.gather(*self._tasks, return_exceptions=True)
            text = "\n  ".join(self.tail) or "(no output)"
            err.put(f"distarch run: the live view did not start:\n  {text}")
            return False
        self._tasks.append(asyncio.create_task(self._watch(out)))
        return True

    async def _until(self, event: asyncio.Event, exited: asyncio.Task[int]) -> bool:
        waiter = asyncio.create_task(event.wait())
        try:
            await asyncio.wait({waiter, exited}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            waiter.cancel()
        return event.is_set()

    async def _pump(self, stream: asyncio.StreamReader, out: _Out) -> None:
        while line := await stream.readline():
            text = line.decode(errors="replace").rstrip()
            self.tail.append(text)
            if text.startswith(_READY):
                self.url = text.removeprefix("view: ").split()[0]
                self._ready.set()
            elif text.startswith(_CLIENT):
                self._client.set()
            out.put(f"[view] {text}")

    async def _watch(self, out: _Out) -> None:
        assert self._proc is not None
        code = await self._proc.wait()
        if not self._stopping:
            out.put(f"[distarch run] the live view ended (exit code {code}); the run goes on")

    async def stop(self, grace: float = 60.0) -> None:
        """Stop the viewer (SIGTERM, then SIGKILL after ``grace`` seconds). The viewer
        runs below the hosts' priority: on a busy machine it may be many cycles behind
        when the run ends, and is given time to show the run to its end."""
        self._stopping = True
        proc = self._proc
        if proc is not None and proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)
            try:
                await asyncio.wait_for(proc.wait(), grace)
            except TimeoutError:
                with contextlib.suppress(ProcessLookupError):
                    proc.kill()
                await proc.wait()
        await asyncio.gather(*self._tasks, return_exceptions=True)
