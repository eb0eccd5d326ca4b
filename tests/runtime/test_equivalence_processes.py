"""Hosts as OS processes over real Zenoh award exactly what the in-process engine awards."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from distarch.record import read_record
from distarch.runtime.deployment import load_deployment
from distarch.runtime.reference import run_reference

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def variants(src: Path) -> dict[str, dict]:
    """The corridor deployment as written, and arranged differently."""
    base = yaml.safe_load(src.read_text())
    robot, *behavior_hosts = base["hosts"]
    all_goals = [g for h in behavior_hosts for g in h["goals"]]
    one_host = dict(base, hosts=[robot, {"name": "brain", "goals": all_goals}])
    split = dict(
        base,
        hosts=[
            dict(robot, mutexes=["motor"], guards=["motor", "camera"]),
            {"name": "camhost", "mutexes": ["camera"]},
            *behavior_hosts,
        ],
    )
    own = dict(
        base,
        hosts=[robot, *({"name": f"g{i}", "goals": [g]} for i, g in enumerate(all_goals))],
    )
    return {
        "as-written": base,
        "one-behavior-host": one_host,
        "mutexes-split": split,
        "goal-per-host": own,
    }


@pytest.mark.parametrize(
    ("variant", "act", "receive"),
    [
        ("as-written", "after_award", "loop"),
        ("one-behavior-host", "after_award", "loop"),
        ("mutexes-split", "after_award", "loop"),
        ("goal-per-host", "after_award", "loop"),
        # Commands offered with the requests: the same awards and commands, over
        # processes too; split mutexes exercise awards sent to a remote actuator host.
        ("as-written", "with_requests", "loop"),
        ("mutexes-split", "with_requests", "loop"),
        # The hosts taking their messages on their own thread (Zenoh's channels).
        ("as-written", "after_award", "channels"),
        ("mutexes-split", "after_award", "channels"),
        ("goal-per-host", "with_requests", "channels"),
        # Only the clock's host (the robot) takes its messages so: the others are told
        # nothing of it, nor need be.
        ("as-written", "after_award", "mixed"),
    ],
)
def test_processes_over_zenoh_match_the_engine(
    tmp_path: Path, variant: str, act: str, receive: str
) -> None:
    spec = variants(DEPLOY / "corridor.yaml")[variant]
    spec["cycle"] = dict(spec["cycle"], until="never", max_cycles=300, act=act)
    if receive == "mixed":
        spec["hosts"][0] = dict(spec["hosts"][0], zenoh={"receive": "channels"})
    else:
        spec["zenoh"] = dict(spec.get("zenoh") or {}, receive=receive)
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    record = tmp_path / "run.mcap"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "distarch.cli",
            "run",
            str(path),
            "--record",
            str(record),
            "--out",
            str(tmp_path / "figures"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    rec = read_record(record)
    assert rec.complete
    ref = run_reference(load_deployment(path))
    assert len(rec.cycles) == len(ref) == 300
    for got, want in zip(rec.cycles, ref, strict=True):
        assert got.cycle == want.cycle
        assert got.auctions == dict(want.auctions), f"cycle {want.cycle}"
        assert {m: c.behavior for m, c in got.applied.items()} == {
            m: c.behavior for m, c in want.applied.items()
        }
