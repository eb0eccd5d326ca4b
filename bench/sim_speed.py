"""The simulator's speed: its parts, and experiment C end to end with every host a process.

Parts (``sim.bench``, best of several repeats, on deploy/worlds/bench-20-walls.yaml):
one physics step, one 181-ray laser scan (vectorised, and per-ray queries), one
blobfinder update.

Experiment C (deploy/goal-discovery.yaml: hosts ``sim``, ``nav``, ``vision``), lockstep
until its goals are met, as simulated seconds per wall-clock second:

- ``processes``: ``distarch run deploy/goal-discovery.yaml`` (every host a process over
  Zenoh, as users run it). ``whole launch``: the command's wall-clock time, start-up and
  shut-down included, with ``--no-record``; ``cycles only``: the span of the cycles in a
  second, recorded run (the record's per-cycle wall stamps: first tick to last tick),
  recording included;
- ``in-process``: the same plan in one engine (``distarch.inprocess.run_plan``), for reference.

    python -m bench.sim_speed --quick --out sim.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

EXPERIMENT_C = ROOT / "deploy" / "goal-discovery.yaml"
TARGET_SPEED = 20.0  # issue 7: experiment C >= 20x real time with every host a process
_ENDED = re.compile(r"run ended after (\d+) cycles \(t=([0-9.]+)s\)")


def parts() -> dict[str, Any]:
    """Physics step, laser scan, blobfinder (``sim.bench``), us each."""
    from sim import bench as sb

    r = sb.run(sb.DEFAULT_WORLD, deployment=None)
    return {
        k: r[k]
        for k in (
            "world",
            "us_per_physics_step",
            "us_per_laser_scan_vectorised",
            "us_per_laser_scan_per_ray_queries",
            "us_per_blobfinder_update",
            "laser_rays",
            "physics_dt_s",
        )
    }


def _launch(deployment: Path, extra: list[str], timeout: float) -> tuple[float, str, int]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "distarch.cli", "run", str(deployment), *extra],
        cwd=ROOT,
        env=env,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    return time.perf_counter() - t0, proc.stdout + proc.stderr, proc.returncode


def with_act(deployment: Path, act: str, tmp: Path) -> Path:
    """A copy of ``deployment`` in ``tmp`` with ``cycle.act`` set (world path made absolute)."""
    import yaml

    spec = yaml.safe_load(deployment.read_text())
    spec["cycle"] = dict(spec.get("cycle", {}), act=act)
    if spec.get("world"):
        spec["world"] = str((deployment.parent / spec["world"]).resolve())
    out = tmp / f"{deployment.stem}-{act}.yaml"
    out.write_text(yaml.safe_dump(spec, sort_keys=False))
    return out


def processes_run(
    deployment: Path = EXPERIMENT_C, timeout: float = 300.0, act: str | None = None
) -> dict[str, Any]:
    """Experiment C with every host a process: whole launch, and the cycles alone.

    ``act``: run it with this ``cycle.act`` instead of the file's.
    """
    out: dict[str, Any] = {"deployment": str(deployment.relative_to(ROOT)), "act": act}
    if act is not None:
        tmpdir = Path(tempfile.mkdtemp(prefix="distarch-simspeed-act-"))
        deployment = with_act(deployment, act, tmpdir)
    wall, text, code = _launch(deployment, ["--no-record"], timeout)
    m = _ENDED.search(text)
    if code != 0 or m is None:
        out["error"] = f"distarch run exited with {code}:\n" + "\n".join(text.splitlines()[-15:])
        return out
    cycles, sim_s = int(m.group(1)), float(m.group(2))
    out.update(
        cycles=cycles,
        simulated_s=sim_s,
        whole_launch_wall_s=wall,
        whole_launch_speed=sim_s / wall,
        goals_met="goal visit_red met" in text,
    )
    # The cycles alone: a recorded run's per-cycle wall stamps (tick to tick).
    from distarch.record.reader import read_record

    with tempfile.TemporaryDirectory(prefix="distarch-simspeed-") as tmp:
        rec = Path(tmp) / "c.mcap"
        wall2, text2, code2 = _launch(
            deployment, ["--record", str(rec), "--out", str(Path(tmp) / "fig")], timeout
        )
        if code2 == 0 and rec.exists():
            r = read_record(rec)
            walls = [c.marker.wall for c in r.cycles if c.marker.wall is not None]
            ts = [c.t for c in r.cycles]
            if len(walls) > 1 and walls[-1] > walls[0]:
                span_sim = ts[-1] - ts[0]
                out.update(
                    cycles_only_wall_s=walls[-1] - walls[0],
                    cycles_only_speed=span_sim / (walls[-1] - walls[0]),
                    ms_per_cycle=1e3 * (walls[-1] - walls[0]) / (len(walls) - 1),
                    recorded_launch_wall_s=wall2,
                    ms_per_cycle_median=1e3
                    * statistics.median(b - a for a, b in itertools.pairwise(walls)),
                )
        else:
            out["cycles_only_error"] = f"recorded run exited with {code2}:\n" + "\n".join(
                text2.splitlines()[-10:]
            )
    out["startup_and_shutdown_s"] = wall - out.get("cycles_only_wall_s", 0.0)
    out["meets_target"] = out["whole_launch_speed"] >= TARGET_SPEED
    return out


def in_process_run(deployment: Path = EXPERIMENT_C) -> dict[str, Any]:
    from sim import bench as sb

    return sb.whole_run(deployment, repeat=1)


def run(quick: bool = False) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "bench": "sim_speed",
        "target": f"experiment C >= {TARGET_SPEED:.0f}x real time with every host a process",
        "parts": parts(),
        "experiment_c_processes": processes_run(),
        "experiment_c_processes_offered": processes_run(act="with_requests"),
        "experiment_c_in_process": in_process_run(),
        "quick": quick,
    }
    return doc


def print_table(doc: dict[str, Any]) -> None:
    p = doc["parts"]
    print(
        f"simulator parts (us): physics step {p['us_per_physics_step']}, laser"
        f" {p['laser_rays']} rays {p['us_per_laser_scan_vectorised']} (per-ray queries"
        f" {p['us_per_laser_scan_per_ray_queries']}), blobfinder {p['us_per_blobfinder_update']}"
    )
    for key in ("experiment_c_processes", "experiment_c_processes_offered"):
        if key in doc:
            _print_processes(doc[key])
    i = doc["experiment_c_in_process"]
    print(
        f"experiment C, in process: {i['simulated_s']} simulated s in {i['wall_s']} s ="
        f" {i['sim_to_wall_speed']}x ({i['ms_per_cycle']} ms/cycle)"
    )


def _print_processes(c: dict[str, Any]) -> None:
    act = c.get("act") or "as in the file"
    if "error" in c:
        print(f"experiment C, processes (act {act}): ERROR {c['error'].splitlines()[0]}")
    else:
        line = (
            f"experiment C, every host a process (act {act}): {c['cycles']} cycles,"
            f" {c['simulated_s']:.1f}"
            f" simulated s; whole launch {c['whole_launch_wall_s']:.2f} s ="
            f" {c['whole_launch_speed']:.1f}x real time"
        )
        if "cycles_only_speed" in c:
            line += (
                f"; cycles only {c['cycles_only_wall_s']:.2f} s = {c['cycles_only_speed']:.1f}x"
                f" ({c['ms_per_cycle']:.2f} ms/cycle)"
            )
        print(line)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path)
    a = p.parse_args(argv)
    doc = run(a.quick)
    print_table(doc)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(doc, indent=2) + "\n")
    return 1 if "error" in doc["experiment_c_processes"] else 0


if __name__ == "__main__":
    sys.exit(main())
