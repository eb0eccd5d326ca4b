"""How a run ends, as a person sees it: its exit code, what it says, and what the record
keeps (``/end``'s reason)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

from distarch.record.reader import read_record

ROOT = Path(__file__).resolve().parents[2]
CORRIDOR = ROOT / "deploy" / "corridor.yaml"


def run(path: Path, record: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "distarch.cli", "run", str(path), "--record", str(record)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


def test_a_run_that_meets_its_goals_exits_0_and_its_record_says_why_it_ended(
    tmp_path: Path,
) -> None:
    rec = tmp_path / "run.mcap"
    done = run(CORRIDOR, rec)
    assert done.returncode == 0, done.stderr
    end = read_record(rec).end
    assert end is not None and end.reason == "all goals met"


def test_a_run_cut_by_its_cycle_limit_with_goals_unmet_exits_3_naming_them(
    tmp_path: Path,
) -> None:
    data = yaml.safe_load(CORRIDOR.read_text())
    data["cycle"]["max_cycles"] = 20  # blue is met at cycle 12, red needs 44
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(data))
    rec = tmp_path / "run.mcap"
    done = run(path, rec)
    assert done.returncode == 3, (done.stdout, done.stderr)
    lines = [x for x in done.stderr.splitlines() if "goals unmet" in x]
    assert lines and "visit_red" in lines[-1] and "visit_blue" not in lines[-1], done.stderr
    assert "Traceback" not in done.stderr
    end = read_record(rec).end
    assert end is not None and end.reason == "cycle limit 20 reached with goals unmet: visit_red"
