"""Deployments and processes of the ROS 2 tests."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[2]

# The period of the ROS tests' realtime cycles, and the watchdog's max age (3 periods:
# on a loaded 2-core machine a cycle now and then takes longer than one period).
PERIOD = 0.1
MAX_AGE = 0.3


def robot_host(**params: Any) -> dict[str, Any]:
    """The device host of a ROS robot (the clock, the motor's mutex)."""
    base: dict[str, Any] = {"ready_timeout": 60.0, "reading_max_age": 1.0}
    base.update(params)
    return {"name": "robot", "devices": {"type": "ros2", "params": base}, "mutexes": ["motor"]}


def visit_goals() -> list[dict[str, Any]]:
    """Experiment A's goals (deploy/visit-two-targets.yaml): visit blue, visit red."""
    return [
        {"name": "visit_blue",
         "factory": {"type": "visit_target", "params": {"target": "blue", "x": 5.0, "y": 6.0}}},
        {"name": "visit_red",
         "factory": {"type": "visit_target", "params": {"target": "red", "x": 8.5, "y": 2.0}}},
    ]


def write_deployment(path: Path, name: str, hosts: list[dict[str, Any]],
                     max_cycles: int = 1200, until: str = "goals_met") -> Path:
    spec = {
        "name": name,
        "cycle": {"mode": "realtime", "period": PERIOD, "max_cycles": max_cycles,
                  "until": until, "command_max_age": MAX_AGE},
        "hosts": hosts,
    }
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def start(args: list[str], env: Mapping[str, str], log: Path) -> subprocess.Popen[bytes]:
    """``distarch ARGS`` as a process of its own group, its output to ``log``."""
    with log.open("wb") as out:  # the child has its own copy of the descriptor
        return subprocess.Popen(
            [sys.executable, "-m", "distarch.cli", *args], cwd=REPO, env=dict(env),
            stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
        )


def stop(proc: subprocess.Popen[bytes], timeout: float = 20.0) -> int:
    """SIGTERM the process (its group, if it is still there); its exit code."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return proc.wait(5)


def wait_for(what: str, cond: Callable[[], bool], timeout: float,
             procs: tuple[subprocess.Popen[bytes], ...] = (), logs: tuple[Path, ...] = ()) -> None:
    """Poll ``cond`` until it holds (another process's doing: nothing to await here),
    failing at ``timeout`` or when one of ``procs`` has exited, with their logs."""
    end = time.monotonic() + timeout
    while not cond():
        dead = [p for p in procs if p.poll() is not None]
        if dead or time.monotonic() > end:
            text = "\n".join(f"--- {p}\n{p.read_text(errors='replace')[-3000:]}" for p in logs)
            why = f"exited ({[p.returncode for p in dead]})" if dead else f"{timeout} s"
            raise AssertionError(f"{what}: not within {why}\n{text}")
        time.sleep(0.05)
