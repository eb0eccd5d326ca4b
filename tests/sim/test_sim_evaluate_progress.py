"""``python -m sim.evaluate`` tells its progress on stderr, in plain lines when stderr is
not a terminal, and leaves its results (the table on stdout, the JSON lines) as they
were."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
# Two worlds of family A, short runs: the smallest evaluation that still has two units.
ARGS = ["--family", "A", "--worlds", "2", "--seed", "1", "--max-cycles", "300"]


def _evaluate(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TERM": "xterm"}
    return subprocess.run(
        [sys.executable, "-m", "sim.evaluate", *ARGS, *args],
        capture_output=True,
        text=True,
        timeout=110,
        cwd=cwd,
        env=env,
    )


def _without_times(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    for r in records:
        r["outcome"].pop("wall_s")
    return records


def _read(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _table(stdout: str) -> str:
    """The table without its wall-time column (the only figure that varies)."""
    return re.sub(r"\| [0-9.]+ s \|$", "| - |", stdout, flags=re.M)


def test_plain_progress_lines_on_a_pipe_and_the_results_unchanged(tmp_path: Path) -> None:
    # With progress, over two processes (worlds done in any order); without, in one.
    shown = _evaluate(tmp_path, "--jobs", "2", "--out", str(tmp_path / "shown.jsonl"))
    quiet = _evaluate(
        tmp_path, "--jobs", "1", "--no-progress", "--out", str(tmp_path / "quiet.jsonl")
    )
    assert shown.returncode == 0, shown.stderr[-2000:]
    assert quiet.returncode == 0, quiet.stderr[-2000:]

    lines = shown.stderr.splitlines()
    assert "\r" not in shown.stderr
    assert lines[0] == "evaluating 2 worlds (A: 2 each, seed set 1) on 2 processes"
    worlds = sorted(line for line in lines if line.startswith("world "))
    assert [w.split(":")[0] for w in worlds] == ["world a-s1-0000", "world a-s1-0001"]
    for w in worlds:
        assert re.search(r"goals met \d/2 \(", w), w
    counts = {m.groups() for w in worlds if (m := re.search(r"; A (\d)/2, (\d)/2 done", w))}
    assert counts == {("1", "1"), ("2", "2")}  # the first done, then the second
    done = [line for line in lines if line.startswith("family A: ")]
    assert len(done) == 1 and re.fullmatch(r"family A: 2 worlds done, [0-2] completed", done[0])
    assert lines[-1].startswith("2 worlds in ")
    # Without progress: only the closing line.
    assert [line for line in quiet.stderr.splitlines() if line] == [
        quiet.stderr.strip().splitlines()[-1]
    ]
    assert quiet.stderr.strip().startswith("2 worlds in ")

    # The results: the same records, in the tasks' order, and the same table.
    recs = _without_times(_read(tmp_path / "shown.jsonl"))
    assert [r["index"] for r in recs] == [0, 1]
    assert recs == _without_times(_read(tmp_path / "quiet.jsonl"))
    assert "\r" not in shown.stdout
    assert _table(shown.stdout) == _table(quiet.stdout)
    assert shown.stdout.startswith("seed set 1\n\n| family | worlds |")
    assert re.search(r"^\| A \| 2 \| ", shown.stdout, flags=re.M)
