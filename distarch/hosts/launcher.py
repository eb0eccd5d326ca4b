"""``distarch run``: every host of a deployment as an OS process on this machine.

Each host gets a free loopback port; hosts connect in a full mesh (multicast
scouting off: nothing outside this machine is found or needed). The launcher
prefixes each host's output with its name, stops every host at the first failure
(or on Ctrl-C), and returns non-zero with the failing host's error.
"""

from __future__ import annotations

import asyncio
import json
import signal
import sys
from collections import deque
from pathlib import Path

from distarch.runtime.deployment import load_deployment
from distarch.runtime.ports import free_tcp_port, loopback_endpoint

__all__ = ["launch", "main"]


async def _pump(name: str, stream: asyncio.StreamReader, tail: deque[str], err: bool) -> None:
    out = sys.stderr if err else sys.stdout
    while True:
        line = await stream.readline()
        if not line:
            return
        text = line.decode(errors="replace").rstrip()
        tail.append(text)
        print(f"[{name}] {text}", file=out, flush=True)


async def _stop(procs: dict[str, asyncio.subprocess.Process], grace: float = 5.0) -> None:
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


async def launch(path: str | Path, record: str | Path | None = None) -> int:
    """Run every host of the deployment at ``path``; 0 when all ended cleanly.

    ``record``: the clock host writes each cycle's awards there as JSON lines.
    """
    plan = load_deployment(path)
    endpoints = {h: loopback_endpoint(free_tcp_port()) for h in plan.host_names}
    procs: dict[str, asyncio.subprocess.Process] = {}
    tails: dict[str, deque[str]] = {}
    pumps: list[asyncio.Task[None]] = []
    clock = plan.layout().clock
    for h in plan.host_names:
        procs[h] = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "distarch.cli",
            "host",
            str(path),
            "--host",
            h,
            "--endpoints",
            json.dumps(endpoints),
            *(["--record", str(record)] if record and h == clock else []),
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
        )
        tails[h] = deque(maxlen=20)
        out, err = procs[h].stdout, procs[h].stderr
        assert out is not None and err is not None
        pumps.append(asyncio.create_task(_pump(h, out, tails[h], False)))
        pumps.append(asyncio.create_task(_pump(h, err, tails[h], True)))
    failed: tuple[str, int] | None = None
    try:
        waiters = {asyncio.create_task(p.wait()): h for h, p in procs.items()}
        pending = set(waiters)
        while pending:
            done, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_COMPLETED)
            for t in done:
                code = t.result()
                if code != 0 and failed is None:
                    failed = (waiters[t], code)
            if failed is not None:
                break
    finally:
        await _stop(procs)
        await asyncio.gather(*pumps, return_exceptions=True)
    if failed is not None:
        host, code = failed
        last = "\n  ".join(tails[host]) or "(no output)"
        print(f"distarch run: host {host!r} failed (exit code {code}):\n  {last}", file=sys.stderr)
        return 1
    return 0


def main(path: str | Path, record: str | Path | None = None) -> int:
    """Blocking entry point of ``distarch run``; 130 on Ctrl-C."""
    try:
        return asyncio.run(launch(path, record))
    except KeyboardInterrupt:
        return 130
