"""`distarch goal add|list|remove` reach a running deployment over Zenoh."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import yaml

from distarch.runtime.ports import free_tcp_port

CORRIDOR = Path(__file__).resolve().parents[2] / "deploy" / "corridor.yaml"


def goal(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "distarch.cli", "goal", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_goal_commands_against_a_running_deployment(tmp_path: Path) -> None:
    spec = yaml.safe_load(CORRIDOR.read_text())
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    spec["name"] = f"corridor-cli-{port}"
    spec["cycle"] = {"mode": "realtime", "period": 0.05, "until": "never", "max_cycles": 100000}
    robot, *others = spec["hosts"]
    robot["zenoh"] = {"listen": [endpoint]}
    for h in others:
        h["zenoh"] = {"connect": [endpoint]}
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    run = subprocess.Popen(
        [sys.executable, "-m", "distarch.cli", "run", str(path), "--no-record"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert run.stdout is not None
        for line in run.stdout:  # the run is under way once the clock reports a cycle
            if "cycle" in line:
                break
        new = {
            "name": "visit_far",
            "condition": {"type": "corridor_at", "params": {"x": 6.0}},
            "latch": True,
            "behavior": {"type": "corridor_go_to", "params": {"target": 6.0}},
        }
        added = goal(
            "add",
            str(path),
            "--connect",
            endpoint,
            "--host",
            "nav",
            "--spec",
            json.dumps(new),
            "--timeout",
            "30",
        )
        assert added.returncode == 0, added.stderr
        assert added.stdout.startswith("ok: add visit_far at cycle")
        again = goal("add", str(path), "--connect", endpoint, "--spec", json.dumps(new))
        assert again.returncode == 1 and "exists already" in again.stdout
        bad = goal(
            "add", str(path), "--connect", endpoint, "--spec", "{name: x, behavior: {type: nope}}"
        )
        assert bad.returncode == 1 and "unknown behavior type" in bad.stdout
        listing = goal("list", str(path), "--connect", endpoint)
        assert listing.returncode == 0, listing.stderr
        assert "visit_blue" in listing.stdout and "sweep" in listing.stdout
        removed = goal("remove", str(path), "visit_red", "--connect", endpoint)
        assert removed.returncode == 0 and "remove visit_red" in removed.stdout
    finally:
        run.send_signal(signal.SIGINT)  # Ctrl-C: the launcher stops every host cleanly
        out, err = run.communicate(timeout=60)
    assert run.returncode == 130, err
    assert "Traceback" not in err


def test_goal_command_without_a_deployment_running_says_so(tmp_path: Path) -> None:
    port = free_tcp_port()
    r = goal("list", str(CORRIDOR), "--connect", f"tcp/127.0.0.1:{port}", "--timeout", "1")
    assert r.returncode == 1
    assert "deployment 'corridor' not reachable" in r.stderr
    assert "Traceback" not in r.stderr
