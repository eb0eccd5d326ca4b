"""The command line's small defects: a closed pipe, the log prefix, one definition of
every command."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import yaml

from distarch.cli import EXIT_PIPE, build_parser
from distarch.examples.corridor import run_corridor
from distarch.record.writer import RunRecorder

ROOT = Path(__file__).resolve().parents[2]
CORRIDOR = ROOT / "deploy" / "corridor.yaml"


def closed_stdout(*args: str) -> subprocess.CompletedProcess[str]:
    """``distarch ARGS`` writing to a pipe whose reader has gone (``... | head -0``)."""
    r, w = os.pipe()
    os.close(r)
    try:
        return subprocess.run(
            [sys.executable, "-m", "distarch.cli", *args],
            stdout=w,
            stderr=subprocess.PIPE,
            text=True,
            timeout=60,
            cwd=ROOT,
        )
    finally:
        os.close(w)


def test_a_closed_pipe_ends_the_command_quietly(tmp_path: Path) -> None:
    record = tmp_path / "run.mcap"
    with RunRecorder(record, deployment="corridor", meta={}) as rec:
        for r in run_corridor():
            rec.record_engine_cycle(r, {})
    for args in (["summary", str(record)], ["check", str(CORRIDOR)]):
        proc = closed_stdout(*args)
        assert proc.returncode == EXIT_PIPE == 141, (args, proc.stderr)
        assert proc.stderr == "", args


def test_every_command_is_defined_once_in_the_cli() -> None:
    from distarch.record import commands

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == {  # type: ignore[arg-type]
        "demo",
        "check",
        "run",
        "host",
        "goal",
        "plot",
        "report",
        "why",
        "replay",
        "summary",
        "experiments",
        "view",
    }
    run = build_parser().parse_args(["run", "d.yaml", "--out", "o", "--record", "r.mcap"])
    assert (run.out, run.record, run.no_record) == ("o", "r.mcap", False)
    assert (run.view, run.view_port, run.view_wait) == (False, 8765, False)
    assert not hasattr(commands, "add_commands")


def test_a_hosts_log_lines_are_prefixed_once_under_the_launcher(tmp_path: Path) -> None:
    spec = yaml.safe_load(CORRIDOR.read_text())
    spec["plugins"] = ["tests.runtime.behaviors_for_tests"]
    spec["hosts"][0]["devices"] = {"type": "tests.runtime.behaviors_for_tests:LoggingCorridor"}
    path = tmp_path / "logging.yaml"
    path.write_text(yaml.safe_dump(spec))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "distarch.cli", "run", str(path), "--no-record"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = [line for line in proc.stderr.splitlines() if "corridor devices built" in line]
    assert lines == ["[robot] WARNING corridor devices built"]
