"""The benchmarks' quick modes run and write their files (no timing is asserted)."""

from __future__ import annotations

import json
import os
import shutil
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


# --- bench.all: the one entry point -------------------------------------------------


@pytest.fixture(scope="module")
def bench_all(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str | None]:
    """One tiny ``python -m bench.all --quick`` run (dora left out if it cannot run)."""
    from bench.peers_dora import unavailable

    out = tmp_path_factory.mktemp("bench-all")
    why = unavailable()
    args = ["-m", "bench.all", "--quick", "--cycles", "30", "--warmup", "5", "--out", str(out)]
    if why:
        args += ["--skip", "dora"]
    # About 1.5 min on an idle 2-core machine; 272 s measured with other suites
    # running: the timeout guards against a hang, not a slow machine.
    _run(args, timeout=600)
    return out, why


@pytest.mark.timeout(660)
def test_all_quick_writes_json_and_pngs(bench_all: tuple[Path, str | None]) -> None:
    out, _ = bench_all
    doc = json.loads((out / "bench.json").read_text())
    assert doc["bench"] == "all"
    assert doc["config"]["quick"] is True
    s = doc["sections"]
    assert set(s) == {"cycle", "scaling", "pytrees", "dora", "sim", "realtime"}
    for name in ("cycle", "scaling", "sim", "realtime"):
        assert s[name]["status"] == "ok", (name, s[name].get("reason"))
    assert {
        "runtime",
        "runtime offered",
        "runtime channels",
        "offered channels",
        "asyncio",
        "callback",
        "channel",
        "asyncio a2a",
        "callback a2a",
        "channel a2a",
    } <= set(s["cycle"]["result"]["summary"])
    assert "runtime_offered_over_bare_asyncio" in s["cycle"]["result"]["ratios"]
    assert "offered_channels_over_bare_channel" in s["cycle"]["result"]["ratios"]
    sc = s["scaling"]["result"]
    # the grid (offered commands, on the loop), the 100 x 8 point in the paper's order
    # too, and both again on channels
    assert [(r["act"], r["receive"]) for r in sc["results"]] == [
        ("with_requests", "loop"),
        ("with_requests", "loop"),
        ("after_award", "loop"),
        ("with_requests", "channels"),
        ("after_award", "channels"),
    ]
    assert "max_exponent" in sc
    for key in ("experiment_c_processes", "experiment_c_processes_offered"):
        c = s["sim"]["result"][key]
        assert {"whole_launch_speed", "simulated_s", "cycles"} <= c.keys(), key
    assert {"us_per_physics_step", "us_per_laser_scan_vectorised", "us_per_blobfinder_update"} <= (
        s["sim"]["result"]["parts"].keys()
    )
    rt = s["realtime"]["result"]
    assert rt["config"]["period_s"] == 0.01 and rt["offered"]["config"]["act"] == "with_requests"
    for r in (rt, rt["offered"]):
        # A machine too slow for 100 Hz applies no command in time: a result (the target
        # missed, the late messages counted), not a failure.
        assert r["cycles_per_s"] > 0 and r["snapshots"] > 0
        if r["samples"]:
            assert 0 < r["sense_to_actuate_median_ms"] <= r["sense_to_actuate_p99_ms"]
        else:
            assert r["sense_to_actuate_p99_ms"] is None and not r["meets_target"]
            assert r["stale_messages"] > 0
    # py_trees is in the bench extra: a plain install reports it unavailable.
    assert s["pytrees"]["status"] in {"ok", "unavailable"}
    assert doc["table"]
    for png in ("bench.png", "scaling.png"):
        assert (out / png).stat().st_size > 0


@pytest.mark.timeout(660)
def test_all_quick_dora_peer(bench_all: tuple[Path, str | None]) -> None:
    out, why = bench_all
    if why:
        pytest.skip(f"dora-rs cannot run here: {why}")
    d = json.loads((out / "bench.json").read_text())["sections"]["dora"]
    if d["status"] == "unavailable":
        pytest.skip(f"dora-rs could not start: {d['reason']}")
    assert d["status"] == "ok", d.get("reason")
    summary = d["result"]["summary"]
    assert summary["dora-rs"]["cycles_per_s"] > 0
    assert summary["distarch-runtime"]["cycles_per_s"] > 0
    assert summary["distarch-offered"]["cycles_per_s"] > 0
    assert d["result"]["distarch_over_dora"] is not None
    assert d["result"]["distarch_offered_over_dora"] is not None


@pytest.mark.timeout(180)
def test_realtime_bench_reports_a_period_no_machine_can_keep(tmp_path: Path) -> None:
    # 10 kHz: no four-hop cycle between processes makes it, so no command is applied in
    # time. That is a figure (the late messages counted), and the bench exits 0.
    out = tmp_path / "rt.json"
    _run(["-m", "bench.realtime_latency", "--cycles", "60", "--warmup", "10",
          "--period", "0.0001", "--out", str(out)], timeout=170)  # fmt: skip
    doc = json.loads(out.read_text())
    assert doc["error"] is None and doc["samples"] == 0 and not doc["meets_target"]
    assert doc["sense_to_actuate_p99_ms"] is None and doc["stale_messages"] > 0
    assert doc["snapshots"] >= 60 and doc["commands_applied_per_cycle"] == 0


@pytest.mark.timeout(120)
def test_shared_memory_probe_gets_every_payload_back_in_every_configuration(
    tmp_path: Path,
) -> None:
    # The probe checks each echoed payload byte for byte; a small one and one far over
    # Zenoh's shared-memory threshold (3072 B), with shared memory off, as Zenoh ships
    # it, and for every message.
    out = tmp_path / "shm.json"
    _run(["-m", "bench.zenoh_shm", "--round-trips", "20", "--warmup", "5",
          "--sizes", "256,1048576", "--out", str(out)], timeout=110)  # fmt: skip
    doc = json.loads(out.read_text())
    got = {(r["config"], r["bytes"]) for r in doc["results"]}
    assert got == {(c, s) for c in ("off", "default", "every message") for s in (256, 1048576)}
    for r in doc["results"]:
        assert r["round_trips"] == 20
        # CPU is counted in clock ticks (10 ms): 20 small round trips may count none.
        assert 0 < r["median_us"] <= r["p99_us"] and r["cpu_us_per_round_trip"] >= 0


@pytest.mark.timeout(300)
def test_view_cost_quick_writes_json(tmp_path: Path) -> None:
    pytest.importorskip("foxglove")
    pytest.importorskip("websocket")
    out = tmp_path / "view.json"
    _run(["-m", "bench.view_cost", "--quick", "--out", str(out)], timeout=280)
    doc = json.loads(out.read_text())
    assert doc["bench"] == "view_cost"
    s = doc["summary"]
    assert {"none_cycles_per_s", "viewer_cycles_per_s", "ratio_viewer_vs_none"} <= s.keys()
    assert "feed_us_per_cycle_on_the_clock" in s
    assert s["same_awards_every_run"] and s["viewer_saw_every_cycle"]


@pytest.mark.timeout(300)
@pytest.mark.skipif(
    not (shutil.which("valgrind") and shutil.which("callgrind_control")), reason="no valgrind"
)
def test_instructions_in_process_counts_the_window(tmp_path: Path) -> None:
    """bench.instructions counts the cycles between its two marks under callgrind: a
    positive count per cycle for each act mode, the offered cycle's the smaller (it
    has no awards and commands round)."""
    out = tmp_path / "instructions.json"
    _run(
        ["-m", "bench.instructions", "--only", "inprocess", "--window", "3:8", "--out", str(out)],
        timeout=280,
    )
    doc = json.loads(out.read_text())
    assert doc["window"] == [3, 8]
    paper = doc["results"]["inprocess/after_award"]["instructions_per_cycle"]
    offered = doc["results"]["inprocess/with_requests"]["instructions_per_cycle"]
    assert 0 < offered < paper
