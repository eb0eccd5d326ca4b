"""The Zenoh transport between two OS processes: messages, liveliness, death and exit.

The other process is ``tests/runtime/_peer.py`` run with ``sys.executable``; it
connects to this process's listener on a free loopback port.
"""

from __future__ import annotations

import asyncio
import os
import signal
import sys
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import pytest

from distarch.runtime.ports import loopback_endpoint
from distarch.runtime.zenoh_transport import ZenohSettings, ZenohTransport

PEER = Path(__file__).with_name("_peer.py")
ROOT = Path(__file__).resolve().parents[2]
T = 5.0  # generous bound for anything awaited; normally milliseconds
LEASE_MS = 1000


class Peer:
    """The other process, seen from the test: its token events and its pongs."""

    def __init__(self, transport: ZenohTransport, prefix: str) -> None:
        self.t = transport
        self.prefix = prefix
        self.alive: asyncio.Queue[bool] = asyncio.Queue()
        self.pongs: asyncio.Queue[bytes] = asyncio.Queue()
        self.proc: asyncio.subprocess.Process | None = None

    def send(self, what: str, payload: bytes) -> None:
        self.t.publish(f"{self.prefix}/{what}", payload)

    async def wait_alive(self, expected: bool) -> None:
        assert await asyncio.wait_for(self.alive.get(), T) is expected

    async def wait_exit(self) -> tuple[int, str]:
        assert self.proc is not None
        _, err = await asyncio.wait_for(self.proc.communicate(), T)
        assert self.proc.returncode is not None
        return self.proc.returncode, err.decode(errors="replace")


@asynccontextmanager
async def peer_process(*flags: str, on_alive_ping: bool = False) -> AsyncIterator[Peer]:
    """Listen on a free port, start ``_peer.py`` connected to it, yield a :class:`Peer`.

    With *on_alive_ping*, a ping is published inside the liveliness handler that
    reports the peer's token: the put-right-after-the-token measurement.
    """
    ep = loopback_endpoint()
    t = ZenohTransport(ZenohSettings(listen=(ep,), lease_ms=LEASE_MS), name="test")
    await t.start()
    prefix = f"ptest/{os.getpid()}/{time.monotonic_ns()}"
    peer = Peer(t, prefix)

    def on_token(key: str, alive: bool) -> None:
        if alive and on_alive_ping:
            peer.send("ping", b"first")
        peer.alive.put_nowait(alive)

    try:
        t.subscribe(f"{prefix}/pong", lambda k, p: peer.pongs.put_nowait(p))
        t.watch_liveliness(f"{prefix}/alive/peer", on_token)
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        peer.proc = await asyncio.create_subprocess_exec(
            sys.executable,
            str(PEER),
            "--connect",
            ep,
            "--prefix",
            prefix,
            "--lease-ms",
            str(LEASE_MS),
            "--max-life",
            "20",
            *flags,
            stdin=asyncio.subprocess.DEVNULL,
            stdout=asyncio.subprocess.DEVNULL,
            stderr=asyncio.subprocess.PIPE,
            env=env,
        )
        yield peer
    finally:
        proc = peer.proc
        if proc is not None and proc.returncode is None:
            proc.kill()
            await proc.communicate()
        await t.close()


@pytest.mark.asyncio
async def test_messages_and_put_right_after_token_between_processes() -> None:
    async with peer_process(on_alive_ping=True) as peer:
        await peer.wait_alive(True)
        # Published inside the handler that reported the token: it must arrive.
        assert await asyncio.wait_for(peer.pongs.get(), T) == b"first"
        for i in range(200):
            peer.send("ping", str(i).encode())
        for i in range(200):
            assert await asyncio.wait_for(peer.pongs.get(), T) == str(i).encode()
        peer.send("cmd", b"return")
        code, err = await peer.wait_exit()
        assert code == 0, err
        await peer.wait_alive(False)


@pytest.mark.asyncio
async def test_sigkill_is_seen_as_delete_within_milliseconds() -> None:
    async with peer_process() as peer:
        await peer.wait_alive(True)
        assert peer.proc is not None
        t0 = time.monotonic()
        peer.proc.send_signal(signal.SIGKILL)
        await peer.wait_alive(False)
        # The kernel closes the dead process's socket: no need to wait for the lease.
        assert time.monotonic() - t0 < LEASE_MS / 1000
        code, _ = await peer.wait_exit()
        assert code == -signal.SIGKILL


@pytest.mark.parametrize("close", [True, False], ids=["close-in-finally", "never-closed"])
@pytest.mark.parametrize(
    ("cmd", "expected_code", "expected_err"),
    [
        (b"raise", 1, "deliberate uncaught exception"),
        (b"exit", 3, ""),
        (b"return", 0, ""),
    ],
    ids=["uncaught-exception", "sys-exit", "script-end"],
)
@pytest.mark.asyncio
async def test_peer_exits_promptly_and_its_token_goes(
    cmd: bytes, expected_code: int, expected_err: str, close: bool
) -> None:
    flags = () if close else ("--no-close",)
    async with peer_process(*flags) as peer:
        await peer.wait_alive(True)
        t0 = time.monotonic()
        peer.send("cmd", cmd)
        code, err = await peer.wait_exit()  # bounded by T: a hang fails here
        elapsed = time.monotonic() - t0
        assert code == expected_code, err
        assert expected_err in err
        assert "Traceback" in err or expected_code != 1
        await peer.wait_alive(False)
        assert elapsed < 2.0, f"exit took {elapsed:.2f} s"
