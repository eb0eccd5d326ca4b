"""distarch's cross-process arbitration cycle beside the same cycle as a dora-rs dataflow.

dora-rs: bench/dora/dataflow.yml, one coordinator (mutex) node and three behavior
nodes, all Python (bench/dora/coordinator.py, behavior.py), run by ``dora run`` (local,
no coordinator daemon to start by hand). Each cycle: the coordinator sends a tick, each
behavior node a bid, the coordinator one award (the nearest bid wins), each behavior
node an ack. Latency: tick sent -> last ack, in the coordinator.

distarch: the runtime's lockstep cycle on the same shape, in the same run: 4 processes
(``dev``: the clock, the mutex and its stub actuator; ``b0``..``b2``: one stub
behavior each), 1 mutex, 3 behaviors (bench/deployments.py, bench/harness.py). Its cycle
has the same four message phases (tick, requests, awards, commands) plus the gate and
the goal set; latency: tick sent -> cycle report on the clock host. Also measured,
for scale: bench/bare_cycle.py's asyncio cycle with 3 workers (zenoh-python, no logic).

cycles/s = measured cycles / their span; median and p99 of the per-cycle latency.
``--rounds`` alternate the three; the summary takes medians over rounds.

    python -m bench.peers_dora --quick --out dora.json

Needs ``pip install -e .[bench]`` (dora-rs, dora-rs-cli: the ``dora`` command).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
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

DATAFLOW = ROOT / "bench" / "dora" / "dataflow.yml"


def dora_exe() -> str | None:
    """The ``dora`` command of this environment (beside its Python), else on PATH."""
    exe = Path(sys.executable).with_name("dora")
    return str(exe) if exe.exists() else shutil.which("dora")


def unavailable() -> str | None:
    """Why dora cannot run here, or ``None``."""
    try:
        import dora  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as e:
        return f"dora-rs (Python API) not importable: {e}; pip install -e .[bench]"
    if dora_exe() is None:
        return "the dora command (dora-rs-cli) is not installed: pip install -e .[bench]"
    return None


def _stats(lat: list[float], span: float) -> dict[str, float]:
    s = sorted(lat)
    if not s:
        return {"cycles": 0, "cycles_per_s": 0.0, "median_us": 0.0, "p99_us": 0.0}
    return {
        "cycles": len(s),
        "cycles_per_s": len(s) / span if span > 0 else 0.0,
        "median_us": statistics.median(s) * 1e6,
        "p99_us": s[min(len(s) - 1, int(len(s) * 0.99))] * 1e6,
    }


def run_dora(cycles: int, warmup: int, timeout: float = 120.0) -> dict[str, Any]:
    """One ``dora run`` of the dataflow; its figures, or ``error``."""
    why = unavailable()
    if why:
        return {"error": why}
    exe = dora_exe()
    assert exe is not None
    tmp = Path(tempfile.mkdtemp(prefix="distarch-dora-"))
    out, log = tmp / "result.json", tmp / "dora.log"
    env = {
        **os.environ,
        # dora spawns `python` for .py nodes: this environment's.
        "PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
        "BENCH_DORA_CYCLES": str(cycles),
        "BENCH_DORA_WARMUP": str(warmup),
        "BENCH_DORA_OUT": str(out),
        "DORA_LOG_LEVEL": "warn",
    }
    # dora writes its logs in out/ beside the dataflow file: run a copy in the temporary
    # directory, with the node scripts' paths made absolute.
    import yaml

    flow = yaml.safe_load(DATAFLOW.read_text())
    for n in flow["nodes"]:
        n["path"] = str(DATAFLOW.parent / n["path"])
    dataflow = tmp / "dataflow.yml"
    dataflow.write_text(yaml.safe_dump(flow, sort_keys=False))
    t0 = time.perf_counter()
    try:
        with log.open("wb") as f:
            proc = subprocess.run(
                [exe, "run", str(dataflow), "--stop-after", f"{int(timeout)}s"],
                cwd=tmp,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=f,
                stderr=subprocess.STDOUT,
                timeout=timeout + 15,
            )
        code: int | str = proc.returncode
    except subprocess.TimeoutExpired:
        code = "timeout"
    wall = time.perf_counter() - t0
    tail = "\n".join(log.read_text(errors="replace").splitlines()[-15:]) if log.exists() else ""
    if not out.exists():
        return {"error": f"dora run exited with {code}, no result written:\n{tail}", "wall_s": wall}
    d = json.loads(out.read_text())
    res = _stats(d["latencies_s"], d["measured_s"])
    res.update(
        wall_s=wall,
        node_init_s=d["node_init_s"],
        exit_code=code,
        error=d["error"] or (None if code == 0 else f"dora run exited with {code}:\n{tail}"),
    )
    shutil.rmtree(tmp, ignore_errors=True)
    return res


def run_distarch(
    cycles: int, warmup: int, act: str = "after_award", receive: str = "loop"
) -> dict[str, Any]:
    """The runtime's lockstep cycle: 4 processes, 1 mutex, 3 behaviors, one per host.

    ``act``: ``after_award`` (tick, requests, awards, commands: the same 4 hops as
    the dora dataflow) or ``with_requests`` (commands offered with the requests: 2).
    ``receive``: the hosts' ``zenoh.receive`` (``channels``: what a lockstep host of
    ``distarch run`` takes).
    """
    from bench.runtime_cycle import figures_of, run_runtime

    try:
        rt, _ = run_runtime(4, 1, 3, cycles, warmup, act=act, receive=receive)
    except RuntimeError as e:
        return {"error": str(e)}
    return figures_of(rt, "wall_s") | {"error": None}


def run_bare(cycles: int, warmup: int) -> dict[str, Any]:
    from bench.runtime_cycle import run_bare as rb

    r = rb("asyncio", 3, cycles, warmup)
    return {k: r[k] for k in ("cycles", "cycles_per_s", "median_us", "p99_us", "error")}


def run(cycles: int = 2000, warmup: int = 200, rounds: int = 2) -> dict[str, Any]:
    res: dict[str, list[dict[str, Any]]] = {
        "dora-rs": [],
        "distarch-runtime": [],
        "distarch-offered": [],
        "distarch-channels": [],
        "distarch-offered-channels": [],
        "bare-asyncio": [],
    }
    for _ in range(rounds):
        res["dora-rs"].append(run_dora(cycles, warmup))
        res["distarch-runtime"].append(run_distarch(cycles, warmup))
        res["distarch-offered"].append(run_distarch(cycles, warmup, "with_requests"))
        res["distarch-channels"].append(run_distarch(cycles, warmup, receive="channels"))
        res["distarch-offered-channels"].append(
            run_distarch(cycles, warmup, "with_requests", "channels")
        )
        res["bare-asyncio"].append(run_bare(cycles, warmup))
    summary: dict[str, Any] = {}
    for name, rs in res.items():
        ok = [r for r in rs if not r.get("error")]
        if ok:
            summary[name] = {
                k: statistics.median(r[k] for r in ok)
                for k in ("cycles_per_s", "median_us", "p99_us")
            }
        else:
            summary[name] = {"error": rs[0].get("error") if rs else "not run"}
    d = summary["dora-rs"]

    def over_dora(name: str) -> float | None:
        r = summary[name]
        if "cycles_per_s" in d and "cycles_per_s" in r and d["cycles_per_s"]:
            return float(r["cycles_per_s"] / d["cycles_per_s"])
        return None

    ratio = over_dora("distarch-runtime")
    ratio_offered = over_dora("distarch-offered")
    try:
        from importlib import metadata

        dv = metadata.version("dora-rs")
    except Exception:
        dv = None
    return {
        "bench": "peers_dora",
        "config": {
            "cycles": cycles,
            "warmup": warmup,
            "rounds": rounds,
            "dora_rs": dv,
            "shape": "1 coordinator/mutex + 3 behavior processes; tick, bids, award, acks",
            "distarch_deployment": "4 processes, 1 mutex, 3 behaviors, lockstep, stub devices;"
            " act after_award (4 hops, as dora) and with_requests (2 hops)",
        },
        "summary": summary,
        "distarch_over_dora": ratio,
        "distarch_offered_over_dora": ratio_offered,
        "distarch_channels_over_dora": over_dora("distarch-channels"),
        "distarch_offered_channels_over_dora": over_dora("distarch-offered-channels"),
        "target": "distarch's cross-process arbitration cycle faster than dora-rs's",
        "meets_target": None if ratio is None else ratio > 1.0,
        "offered_meets_target": None if ratio_offered is None else ratio_offered > 1.0,
        "dora_error": d.get("error"),
        "rounds": res,
    }


def print_table(doc: dict[str, Any]) -> None:
    print(f"{'arbitration cycle, 4 proc.':28} {'cycles/s':>9} {'median us':>10} {'p99 us':>9}")
    for name, s in doc["summary"].items():
        if "error" in s:
            print(f"{name:28} ERROR {str(s['error']).splitlines()[0]}")
        else:
            print(f"{name:28} {s['cycles_per_s']:9.0f} {s['median_us']:10.0f} {s['p99_us']:9.0f}")
    if doc["distarch_over_dora"] is not None:
        print(f"distarch (act after_award) / dora-rs cycles/s: {doc['distarch_over_dora']:.2f}x")
    for key, label in (
        ("distarch_offered_over_dora", "act with_requests"),
        ("distarch_channels_over_dora", "act after_award, receive channels"),
        ("distarch_offered_channels_over_dora", "act with_requests, receive channels"),
    ):
        if doc.get(key) is not None:
            print(f"distarch ({label}) / dora-rs cycles/s: {doc[key]:.2f}x")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cycles", type=int, default=None)
    p.add_argument("--warmup", type=int, default=None)
    p.add_argument("--rounds", type=int, default=None)
    p.add_argument("--quick", action="store_true", help="1 round of 1000 cycles")
    p.add_argument("--out", type=Path)
    a = p.parse_args(argv)
    cycles = a.cycles or (1000 if a.quick else 3000)
    warmup = a.warmup if a.warmup is not None else (100 if a.quick else 200)
    rounds = a.rounds or (1 if a.quick else 3)
    doc = run(cycles, warmup, rounds)
    print_table(doc)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
