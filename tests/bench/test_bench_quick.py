"""The benchmarks' quick modes run and write their files (no timing is asserted)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(args: list[str], timeout: float) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]


@pytest.mark.timeout(180)
def test_runtime_cycle_quick_writes_json_and_png(tmp_path: Path) -> None:
    out, png = tmp_path / "runtime.json", tmp_path / "runtime.png"
    _run(
        [
            "-m",
            "bench.runtime_cycle",
            "--quick",
            "--cycles",
            "30",
            "--warmup",
            "5",
            "--out",
            str(out),
            "--plot",
            str(png),
        ],
        timeout=150,
    )
    doc = json.loads(out.read_text())
    assert doc["bench"] == "runtime_cycle"
    assert {"machine", "config", "summary", "rounds", "codec"} <= doc.keys()
    s = doc["summary"]
    for key in (
        "runtime_cycles_per_s",
        "runtime_median_us",
        "runtime_p99_us",
        "bare_asyncio_cycles_per_s",
        "bare_callback_cycles_per_s",
        "ratio_vs_asyncio",
        "ratio_vs_callback",
        "meets_target",
    ):
        assert key in s, key
    rt = doc["rounds"][0]["runtime"]
    assert rt["cycles"] == 30
    assert {"stages", "behavior_hosts", "messages", "cpu_us_per_cycle"} <= rt.keys()
    assert set(doc["rounds"][0]["bare"]) >= {"asyncio", "callback"}
    assert png.stat().st_size > 0


@pytest.mark.timeout(180)
def test_scaling_quick_writes_json_and_png(tmp_path: Path) -> None:
    out, png = tmp_path / "scaling.json", tmp_path / "scaling.png"
    _run(
        [
            "-m",
            "bench.scaling",
            "--quick",
            "--cycles",
            "30",
            "--warmup",
            "5",
            "--out",
            str(out),
            "--plot",
            str(png),
        ],
        timeout=150,
    )
    doc = json.loads(out.read_text())
    assert doc["bench"] == "runtime_scaling"
    assert len(doc["results"]) == 2
    for r in doc["results"]:
        assert {"behaviors", "processes", "mutexes", "split", "cycles_per_s"} <= r.keys()
        assert "cpu_us_per_cycle_total" in r
    assert png.stat().st_size > 0
