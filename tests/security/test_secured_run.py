"""A secured deployment end to end: real OS processes over TLS, reaching its goals.

``distarch run`` on deploy/secured/corridor.yaml (the launcher's loopback ports,
turned into tls/ endpoints; behavior hosts as clients of robot), and the
several-machines file (explicit endpoints, user/password) with one
``distarch host`` per host.
"""

from __future__ import annotations

import asyncio
import os
import shutil
import sys
from pathlib import Path

import pytest

from distarch.runtime.ports import free_tcp_port

ROOT = Path(__file__).resolve().parents[2]
SECURED = ROOT / "deploy" / "secured"
HOSTS = ("robot", "nav", "nav2", "vision")
TIMEOUT = 30.0


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


async def _run(*args: str) -> tuple[int, str]:
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "distarch.cli",
        *args,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.STDOUT,
        env=_env(),
        cwd=ROOT,
    )
    try:
        out, _ = await asyncio.wait_for(proc.communicate(), TIMEOUT)
    except TimeoutError:
        proc.kill()
        out, _ = await proc.communicate()
        pytest.fail(f"distarch {' '.join(args)} did not end:\n{out.decode()}")
    assert proc.returncode is not None
    return proc.returncode, out.decode(errors="replace")


def _place(tmp: Path, certs: Path, name: str) -> Path:
    shutil.copy(SECURED / name, tmp / name)
    shutil.copytree(certs, tmp / "certs", dirs_exist_ok=True)
    return tmp / name


def _goals_met(out: str) -> None:
    assert "goal visit_blue met at cycle 12" in out, out
    assert "goal visit_red met at cycle 44" in out, out


@pytest.mark.asyncio
async def test_distarch_run_over_tls(tmp_path: Path, certs: Path) -> None:
    path = _place(tmp_path, certs, "corridor.yaml")
    code, out = await _run("run", str(path), "--no-record")
    assert code == 0, out
    _goals_met(out)


@pytest.mark.asyncio
async def test_hosts_on_their_own_with_user_and_password(tmp_path: Path, certs: Path) -> None:
    path = _place(tmp_path, certs, "corridor-machines.yaml")
    ep = f"tls/127.0.0.1:{free_tcp_port()}"
    text = path.read_text().replace("tls/0.0.0.0:7447", ep).replace("tls/robot.local:7447", ep)
    path.write_text(text)
    runs = [_run("host", str(path), "--host", h) for h in HOSTS]
    results = await asyncio.gather(*runs)
    for h, (code, out) in zip(HOSTS, results, strict=True):
        assert code == 0, f"{h}:\n{out}"
    _goals_met(results[0][1])


@pytest.mark.asyncio
async def test_a_host_without_its_key_does_not_start(tmp_path: Path, certs: Path) -> None:
    path = _place(tmp_path, certs, "corridor.yaml")
    (tmp_path / "certs" / "nav.key").unlink()
    code, out = await _run("host", str(path), "--host", "nav")
    assert code == 1
    assert "host nav: security private key" in out and "nav.key is missing" in out
