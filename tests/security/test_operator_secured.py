"""A person's goal changes under security: ``distarch goal`` over TLS with the
operator's own certificate and key, each request signed; only listed operators are
heard.

The deployment runs under ``distarch run`` (TLS, access control, signing by default)
until the test stops it; the operator ``ops`` is listed, ``intruder`` holds a
certificate of the same CA but is not.
"""

from __future__ import annotations

import asyncio
import os
import shutil
import signal
import sys
from pathlib import Path
from typing import Any

import pytest

from distarch.runtime.deployment import load_deployment
from distarch.runtime.operator import OperatorCredentials, OperatorError, run_goal_command
from distarch.runtime.ports import free_tcp_port

from ..faults.fault_helpers import BEHAVIORS, corridor, write_deployment

ROOT = Path(__file__).resolve().parents[2]
FAR = {
    "name": "visit_far",
    "condition": {"type": "corridor_at", "params": {"x": 900.0}},
    "latch": True,
    "behavior": {"type": "corridor_go_to", "params": {"target": 900.0}},
    "behavior_name": "go_to_far",
}


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


async def goal(*args: str, timeout: float = 60.0) -> tuple[int, str]:
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "distarch.cli", "goal", *args,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT, env=_env(), cwd=ROOT,
    )  # fmt: skip
    out, _ = await asyncio.wait_for(proc.communicate(), timeout)
    assert proc.returncode is not None
    return proc.returncode, out.decode(errors="replace")


@pytest.mark.asyncio
async def test_only_listed_operators_change_goals(tmp_path: Path, certs: Path) -> None:
    shutil.copytree(certs, tmp_path / "certs")
    ep = f"tls/127.0.0.1:{free_tcp_port()}"
    spec: dict[str, Any] = corridor(
        name="opsec",
        far=True,
        devices={"type": f"{BEHAVIORS}:PacedCorridor", "params": {"pace": 0.02}},
        cycle={"max_cycles": 5000, "until": "never"},
    )
    spec["zenoh"] = {
        "security": {
            "root_ca": "certs/ca.pem",
            "certificate": "certs/{host}.pem",
            "private_key": "certs/{host}.key",
            "operators": ["ops"],
        }
    }
    for h in spec["hosts"]:
        client = {"connect": [ep], "mode": "client"}
        h["zenoh"] = {"listen": [ep]} if h["name"] == "robot" else client
    path = write_deployment(tmp_path, spec)
    run = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "distarch.cli", "run", str(path), "--no-record",
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT, env=_env(), cwd=ROOT,
        start_new_session=True,
    )  # fmt: skip
    try:
        # A listed operator, its files from the deployment's templates: heard.
        code, out = await goal("list", str(path), "--connect", ep, "--as", "ops", "--timeout", "30")
        assert code == 0, out
        code, out = await goal(
            "add", str(path), "--connect", ep, "--as", "ops", "--host", "nav",
            "--spec", str(FAR).replace("'", '"'), "--timeout", "20",
        )  # fmt: skip
        assert code == 0 and out.startswith("ok: add visit_far"), out
        # Not listed: refused before anything is sent.
        code, out = await goal("list", str(path), "--connect", ep, "--as", "intruder")
        assert code == 2 and "operator 'intruder' is not listed" in out, out
        # Without a name on a secured deployment: told what to give.
        code, out = await goal("list", str(path), "--connect", ep)
        assert code == 1 and "--as NAME" in out, out
        plan = load_deployment(path)
        c = tmp_path / "certs"
        # ops's certificate but another party's signing key: the clock hears nothing
        # it can verify, so there is no answer.
        with pytest.raises(OperatorError, match="did not answer"):
            await run_goal_command(
                plan, "list", connect=[ep], name="ops", timeout=3.0,
                credentials=OperatorCredentials(signing_key=str(c / "intruder.key")),
            )  # fmt: skip
        # A stranger to the policy with a CA certificate, posing as ops in its
        # messages: the listener's access control drops its puts.
        with pytest.raises(OperatorError):
            await run_goal_command(
                plan, "list", connect=[ep], name="ops", timeout=3.0,
                credentials=OperatorCredentials(
                    certificate=str(c / "intruder.pem"), private_key=str(c / "intruder.key"),
                    signing_key=str(c / "intruder.key"),
                ),
            )  # fmt: skip
        # The change made by ops is there.
        code, out = await goal("list", str(path), "--connect", ep, "--as", "ops")
        assert code == 0 and "visit_far" in out, out
    finally:
        if run.returncode is None:
            os.killpg(run.pid, signal.SIGINT)
        out, _ = await asyncio.wait_for(run.communicate(), 30)
    assert "Traceback" not in out.decode(errors="replace")
