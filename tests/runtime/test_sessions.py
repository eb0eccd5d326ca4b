"""Which way a host takes its messages (``zenoh.receive``) when the file says nothing:
Zenoh's channels for a lockstep host alone in its process, the loop's callbacks
wherever a block would stall someone else (hosts sharing a loop, realtime)."""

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


@pytest.mark.parametrize(
    ("changes", "alone", "expected"),
    [
        ({}, True, "channels"),  # distarch host: one host, lockstep
        ({}, False, "loop"),  # hosts sharing one event loop
        ({"cycle": {"mode": "realtime", "period": 0.1}}, True, "loop"),
        ({"zenoh": {"receive": "loop"}}, True, "loop"),  # the file's word wins
        ({"zenoh": {"receive": "channels"}}, False, "channels"),
        ({"host_zenoh": {"receive": "loop"}}, True, "loop"),  # a host's own section
    ],
)
def test_receive_when_the_file_says_nothing(
    tmp_path: Path, changes: dict[str, Any], alone: bool, expected: str
) -> None:
    plan = _plan(tmp_path, **changes)
    eps = {h: f"tcp/127.0.0.1:{7100 + i}" for i, h in enumerate(plan.host_names)}
    assert zenoh_settings(plan, "robot", eps, alone=alone).receive == expected
    # The other hosts follow the deployment's section (the first host's own aside).
    assert zenoh_settings(plan, "nav", eps, alone=alone).receive == (
        expected if "host_zenoh" not in changes else ("channels" if alone else "loop")
    )
