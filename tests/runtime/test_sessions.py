"""Which way a host takes its messages (``zenoh.receive``) when the file says nothing:
Zenoh's channels for a lockstep host alone in its process, the loop's callbacks
wherever a block would stall someone else (hosts sharing a loop) and in realtime
(where the file may still choose channels)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from distarch.runtime.deployment import load_deployment
from distarch.runtime.sessions import zenoh_settings

ROOT = Path(__file__).resolve().parents[2]


def _plan(tmp_path: Path, **changes: Any) -> Any:
    spec = yaml.safe_load((ROOT / "deploy" / "corridor.yaml").read_text())
    for k, v in changes.items():
        if k == "host_zenoh":
            spec["hosts"][0]["zenoh"] = v
        else:
            spec[k] = v
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(spec))
    return load_deployment(path)


RT = {"mode": "realtime", "period": 0.1}


@pytest.mark.parametrize(
    ("changes", "alone", "robot", "nav"),
    [
        ({}, True, "channels", "channels"),  # distarch host: one host, lockstep
        ({}, False, "loop", "loop"),  # hosts sharing one event loop
        # Realtime keeps the loop unless the file says channels (measured: no clear
        # gain in latency there, bench/README.md).
        ({"cycle": RT}, True, "loop", "loop"),
        ({"cycle": RT}, False, "loop", "loop"),
        ({"cycle": RT, "zenoh": {"receive": "channels"}}, True, "channels", "channels"),
        ({"zenoh": {"receive": "loop"}}, True, "loop", "loop"),  # the file's word wins
        ({"zenoh": {"receive": "channels"}}, False, "channels", "channels"),
        ({"host_zenoh": {"receive": "loop"}}, True, "loop", "channels"),  # a host's own
        ({"cycle": RT, "host_zenoh": {"receive": "channels"}}, True, "channels", "loop"),
    ],
)
def test_receive_when_the_file_says_nothing(
    tmp_path: Path, changes: dict[str, Any], alone: bool, robot: str, nav: str
) -> None:
    plan = _plan(tmp_path, **changes)
    eps = {h: f"tcp/127.0.0.1:{7100 + i}" for i, h in enumerate(plan.host_names)}
    assert zenoh_settings(plan, "robot", eps, alone=alone).receive == robot
    assert zenoh_settings(plan, "nav", eps, alone=alone).receive == nav
