"""Realtime mode: sensing-to-actuation latency at a 100 Hz period, every host a process.

A stub deployment (bench/deployments.py: ``dev`` = the clock, the mutexes and their
actuators; ``b0``..: the behaviors; ``--processes`` 4, ``--mutexes`` 3,
``--behaviors`` 10) in **realtime** mode, ``period`` 0.01 s, run by bench/harness.py
(distarch's ``Host`` over ``ZenohTransport``, one process each).

The devices are :class:`bench.stubs.TimedStubDevices` and the behaviors
:class:`bench.stubs.StampedSeek`: the device set stamps each cycle's snapshot with
``time.monotonic()`` when it is read (just before the clock's tick), the stamp travels
in the tick to the behavior hosts, the winner's command carries it back, and the device
set's ``apply`` notes ``monotonic() - stamp``: from the sensor snapshot of a cycle to
the actuator applying that cycle's command, in one clock (the device host's; all hosts
of one machine share CLOCK_MONOTONIC). Every applied command is one sample (one per
mutex and cycle); the first ``--warmup`` cycles' samples are dropped.

Also reported: cycles/s achieved (should be the period's 100), the clock's tick ->
cycle report latency (bench/harness.py's analysis), the hosts left out of a phase
(missed) and the commands applied per cycle.

    python -m bench.realtime_latency --quick --out rt.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from bench.deployments import stub_deployment  # noqa: E402
from bench.harness import analyse, percentile, run_deployment  # noqa: E402

TARGET_P99_MS = 3.0  # issue 17 (it was 5 ms before)


def run(
    cycles: int = 3000,
    warmup: int = 100,
    period: float = 0.01,
    processes: int = 4,
    mutexes: int = 3,
    behaviors: int = 10,
    act: str = "after_award",
    receive: str | None = None,
) -> dict[str, Any]:
    """``act``: the deployment's ``cycle.act``; with ``with_requests`` the winner's
    command is applied as soon as the requests are in (no awards/commands hops).
    ``receive``: the hosts' ``zenoh.receive`` (``None``: unset, the runtime's choice
    for a host alone in its process)."""
    tmp = Path(tempfile.mkdtemp(prefix="distarch-rt-"))
    lat_file = tmp / "latencies.json"
    spec = stub_deployment(
        processes=processes,
        mutexes=mutexes,
        behaviors=behaviors,
        cycles=warmup + cycles,
        name=f"bench-rt-{processes}p-{mutexes}m-{behaviors}b",
        devices="bench.stubs:TimedStubDevices",
        device_params={"out": str(lat_file)},
        behavior="bench.stubs:StampedSeek",
        cycle={"mode": "realtime", "period": period, "step": period, "act": act},
    )
    if receive is not None:
        spec["zenoh"] = {**spec.get("zenoh", {}), "receive": receive}
    doc: dict[str, Any] = {
        "bench": "realtime_latency",
        "config": {
            "processes": processes,
            "mutexes": mutexes,
            "behaviors": behaviors,
            "cycles": cycles,
            "warmup": warmup,
            "period_s": period,
            "mode": "realtime",
            "act": act,
            "receive": receive or "default",
        },
        "target": f"p99 sensing-to-actuation < {TARGET_P99_MS} ms at a 100 Hz period",
    }
    try:
        run_ = run_deployment(spec, timeout=60.0 + 3 * period * (warmup + cycles), workdir=tmp)
    except RuntimeError as e:
        doc["error"] = str(e)
        return doc
    rt = analyse(run_, warmup)
    if not lat_file.exists():
        doc["error"] = f"the device set wrote no latencies ({lat_file})"
        return doc
    d = json.loads(lat_file.read_text())
    all_lat = d["latencies_s"]
    # One sample per applied command; drop the warm-up cycles' (about mutexes per cycle).
    per_cycle = len(all_lat) / max(1, d.get("snapshots", 1))
    lat = sorted(all_lat[int(warmup * per_cycle) :])
    missed = {h: s.get("rejected_messages", {}) for h, s in rt["statistics"].items()}
    stale = sum(int(st.get("stale_messages", 0)) for st in rt["statistics"].values())
    # A machine too slow for the period applies no command in time: that is a result
    # (the target missed, the late messages counted), not a failure of the bench.
    doc.update(
        error=None,
        samples=len(lat),
        snapshots=d.get("snapshots"),
        commands_applied_per_cycle=per_cycle,
        sense_to_actuate_median_ms=statistics.median(lat) * 1e3 if lat else None,
        sense_to_actuate_p99_ms=percentile(lat, 0.99) * 1e3 if lat else None,
        sense_to_actuate_max_ms=(lat[-1] * 1e3) if lat else None,
        cycles_per_s=rt["cycles_per_s"],
        tick_to_report_median_us=rt["median_us"],
        tick_to_report_p99_us=rt["p99_us"],
        cpu_us_per_cycle_total=rt["cpu_us_per_cycle_total"],
        cpu_us_per_cycle=rt["cpu_us_per_cycle"],
        thread_cpu_us_per_cycle=rt.get("thread_cpu_us_per_cycle"),
        statistics=rt["statistics"],
        rejected=missed,
        stale_messages=stale,
        latencies_ms=[round(x * 1e3, 4) for x in lat],
        meets_target=bool(lat) and percentile(lat, 0.99) * 1e3 < TARGET_P99_MS,
    )
    return doc


def print_table(doc: dict[str, Any]) -> None:
    c = doc["config"]
    if doc.get("error") and "samples" not in doc:
        print(f"realtime {1 / c['period_s']:.0f} Hz: ERROR {doc['error'].splitlines()[0]}")
        return
    print(
        f"realtime {1 / c['period_s']:.0f} Hz, {c['processes']} processes, act"
        f" {c.get('act', 'after_award')}, receive {c.get('receive', 'default')}:"
        f" {latency_text(doc)}; {doc['cycles_per_s']:.1f}"
        f" cycles/s; {doc['commands_applied_per_cycle']:.2f} commands applied per cycle;"
        f" {doc.get('stale_messages', 0)} messages came after their cycle; CPU per cycle"
        f" {doc.get('cpu_us_per_cycle_total', 0):.0f} us (all processes)"
    )


def latency_text(doc: dict[str, Any]) -> str:
    """Sensing-to-actuation in a few words (or that no command was applied in time)."""
    if not doc.get("samples"):
        return "no command applied in time (the machine too slow for the period)"
    return (
        f"sensing-to-actuation median {doc['sense_to_actuate_median_ms']:.2f} ms, p99"
        f" {doc['sense_to_actuate_p99_ms']:.2f} ms, max {doc['sense_to_actuate_max_ms']:.2f} ms"
        f" ({doc['samples']} commands)"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cycles", type=int, default=None)
    p.add_argument("--warmup", type=int, default=None)
    p.add_argument("--period", type=float, default=0.01)
    p.add_argument("--processes", type=int, default=4)
    p.add_argument("--mutexes", type=int, default=3)
    p.add_argument("--behaviors", type=int, default=10)
    p.add_argument("--act", choices=("after_award", "with_requests"), default="after_award")
    p.add_argument(
        "--receive",
        choices=("loop", "channels"),
        help="the hosts' zenoh.receive (default: unset, what distarch host takes)",
    )
    p.add_argument("--quick", action="store_true", help="500 cycles (5 s at 100 Hz)")
    p.add_argument("--out", type=Path)
    a = p.parse_args(argv)
    cycles = a.cycles or (500 if a.quick else 3000)
    warmup = a.warmup if a.warmup is not None else (50 if a.quick else 100)
    doc = run(cycles, warmup, a.period, a.processes, a.mutexes, a.behaviors, a.act, a.receive)
    doc.pop("latencies_ms", None)
    print_table(doc)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(doc, indent=2) + "\n")
    return 1 if doc.get("error") else 0


if __name__ == "__main__":
    sys.exit(main())
