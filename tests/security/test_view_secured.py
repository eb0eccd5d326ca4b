"""The live view of a secured deployment (TLS, access control, signing): a viewer
listed in ``observers`` receives the clock's signed cycle records; one holding another
certificate of the same CA gets nothing (the listener's policy refuses its
subscription), and one not listed is refused before it connects."""

from __future__ import annotations

import asyncio
import os
import shutil
import signal
import sys
from pathlib import Path
from typing import Any

import pytest

from distarch.runtime.ports import free_tcp_port

from ..faults.fault_helpers import BEHAVIORS, corridor, write_deployment
from ..view.helpers import FoxgloveClient, port_of

pytest.importorskip("foxglove")
pytest.importorskip("websocket")

# Free ports; no page (two viewers run at once: they would share its default port).
FREE = ("--port", "0", "--no-page")

ROOT = Path(__file__).resolve().parents[2]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


async def _cli(*args: str) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "distarch.cli", *args,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT, env=_env(), cwd=ROOT,
        start_new_session=True,
    )  # fmt: skip


async def _line(proc: asyncio.subprocess.Process, text: str, timeout: float = 60.0) -> str:
    assert proc.stdout is not None
    seen = []
    async with asyncio.timeout(timeout):
        while line := (await proc.stdout.readline()).decode(errors="replace"):
            seen.append(line)
            if text in line:
                return line
    raise AssertionError(f"no {text!r} in:\n{''.join(seen)}")


@pytest.mark.asyncio
@pytest.mark.timeout(240)
async def test_only_a_listed_viewer_sees_a_secured_run(tmp_path: Path, certs: Path) -> None:
    shutil.copytree(certs, tmp_path / "certs")
    ep = f"tls/127.0.0.1:{free_tcp_port()}"
    spec: dict[str, Any] = corridor(
        name="viewsec",
        far=True,
        devices={"type": f"{BEHAVIORS}:PacedCorridor", "params": {"pace": 0.02}},
        cycle={"max_cycles": 100000, "until": "never"},
    )
    spec["zenoh"] = {
        "security": {
            "root_ca": "certs/ca.pem",
            "certificate": "certs/{host}.pem",
            "private_key": "certs/{host}.key",
            "observers": ["viewer"],
        }
    }
    for h in spec["hosts"]:
        client = {"connect": [ep], "mode": "client"}
        h["zenoh"] = {"listen": [ep]} if h["name"] == "robot" else client
    path = write_deployment(tmp_path, spec)
    c = tmp_path / "certs"
    run = await _cli("run", str(path), "--no-record")
    procs = [run]
    clients: list[FoxgloveClient] = []
    try:
        # Not listed: refused before anything is sent.
        nolist = await _cli("view", str(path), "--connect", ep, "--as", "intruder", *FREE)
        out, _ = await asyncio.wait_for(nolist.communicate(), 60)
        assert nolist.returncode == 1 and b"not listed" in out, out
        # Listed, its own certificate: sees the run.
        good = await _cli("view", str(path), "--connect", ep, "--as", "viewer", *FREE)
        # The listed name, another member's certificate (of the same CA): refused by the
        # listener's policy (the certificate names intruder).
        other = ("--cert", str(c / "intruder.pem"), "--tls-key", str(c / "intruder.key"))
        bad = await _cli("view", str(path), "--connect", ep, "--as", "viewer", *FREE,
                         *other)  # fmt: skip
        procs += [good, bad]
        for p in (good, bad):
            port = port_of(await _line(p, "view: ws://"))
            client = await asyncio.to_thread(FoxgloveClient, port)
            clients.append(client)
            client.subscribe_all()
            await _line(p, "view: observing")
        seen, refused = clients
        await asyncio.to_thread(seen.wait_cycle, seen.cycles[0] + 30 if seen.cycles else 30)
        # By the time the listed viewer has had 30 cycles more, the other has had none.
        first = seen.cycles[-1]
        await asyncio.to_thread(seen.wait_cycle, first + 30)
        assert refused.cycles == []
        assert seen.cycles == list(range(seen.cycles[0], seen.cycles[-1] + 1))
    finally:
        for client in clients:
            client.close()
        for p in reversed(procs):
            if p.returncode is None:
                os.killpg(p.pid, signal.SIGINT)
        outs = [(await asyncio.wait_for(p.communicate(), 30))[0] for p in procs]
    for p in procs[1:]:
        assert p.returncode == 0
    # Nothing at all reached the refused viewer: not even a payload to refuse.
    assert b"view: 0 cycles received, 0 missed, 0 refused" in outs[-1], outs[-1]
