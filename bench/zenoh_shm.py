"""Does Zenoh's shared memory make a host's messages cheaper? Round trips between two
processes on one machine, with shared memory off, on as Zenoh ships it, and on for
every message.

eclipse-zenoh 1.x (the Python wheel too) has shared memory on by default
(``transport/shared_memory``: ``enabled: true``, ``transport_optimization``: a put
larger than ``message_size_threshold``, 3072 B, is copied into a 16 MiB pool that both
processes map, and only its descriptor crosses the link). So a host's big messages (a
tick whose readings carry an image) already travel that way when both hosts run on
one machine; its usual messages (85-1100 B) do not. This probe measures what that
gives, and what lowering the threshold to every message would give:

    python -m bench.zenoh_shm                       # a table, about a minute
    python -m bench.zenoh_shm --out shm.json --round-trips 2000

Two processes on loopback TCP (multicast scouting off): this one puts a payload of
the size, the other (``--child``) puts it back on another key; both take their
samples from FIFO channels on their main thread (no Python on Zenoh's threads, as
``receive: channels``). Per configuration and size: the round trip's median and p99,
and the CPU time of both processes per round trip (``/proc/<pid>/stat``, every
thread, kernel included). The configurations alternate size by size, so the
machine's drift falls on all of them alike.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from importlib.metadata import version
from pathlib import Path
from typing import Any

import zenoh

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from distarch.runtime.ports import loopback_endpoint  # noqa: E402

SIZES = (256, 1_024, 4_096, 65_536, 1_048_576)
#: name -> ``transport/shared_memory`` (None: the key is not set, Zenoh's default).
CONFIGS: dict[str, dict[str, Any] | None] = {
    "off": {"enabled": False},
    "default": None,
    "every message": {
        "enabled": True,
        "mode": "init",
        "transport_optimization": {
            "enabled": True,
            "pool_size": 16 * 1024 * 1024,
            "message_size_threshold": 1,
            "messages": ["put"],
        },
    },
}
PING, PONG = "distarch-bench/shm/ping", "distarch-bench/shm/pong"
_TICK = os.sysconf("SC_CLK_TCK")


def _config(shm: dict[str, Any] | None, listen: str | None, connect: str | None) -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/delay", "0")
    c.insert_json5("listen/endpoints", json.dumps([listen] if listen else []))
    c.insert_json5("connect/endpoints", json.dumps([connect] if connect else []))
    if shm is not None:
        c.insert_json5("transport/shared_memory", json.dumps(shm))
    return c


def _cpu_s(pid: int) -> float:
    """User plus system CPU seconds of every thread of process ``pid``."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _TICK


def child(config: str, connect: str) -> int:
    """The echo: every ping's payload back as a pong, until an empty ping."""
    session = zenoh.open(_config(CONFIGS[config], None, connect))
    try:
        sub = session.declare_subscriber(PING, zenoh.handlers.FifoChannel(1024))
        pub = session.declare_publisher(PONG)
        token = session.liveliness().declare_token(PONG)
        while True:
            payload = sub.recv().payload.to_bytes()
            if not payload:
                break
            pub.put(payload)
        token.undeclare()
    finally:
        session.close()
    return 0


def measure(config: str, size: int, round_trips: int, warmup: int) -> dict[str, Any]:
    """``round_trips`` round trips of ``size`` bytes under ``config``, after ``warmup``."""
    ep = loopback_endpoint()
    session = zenoh.open(_config(CONFIGS[config], ep, None))
    proc: subprocess.Popen[bytes] | None = None
    try:
        sub = session.declare_subscriber(PONG, zenoh.handlers.FifoChannel(1024))
        pub = session.declare_publisher(PING)
        alive = session.liveliness().declare_subscriber(PONG, zenoh.handlers.FifoChannel(16))
        proc = subprocess.Popen(
            [sys.executable, "-m", "bench.zenoh_shm", "--child", config, ep], cwd=ROOT
        )
        if alive.recv() is None:  # the echo's token: its subscriber is declared
            raise RuntimeError("the echo process did not come up")
        payload = os.urandom(size)
        times: list[float] = []
        cpu0 = 0.0
        for i in range(warmup + round_trips):
            if i == warmup:
                cpu0 = _cpu_s(os.getpid()) + _cpu_s(proc.pid)
            t = time.perf_counter()
            pub.put(payload)
            got = sub.recv().payload.to_bytes()
            times.append(time.perf_counter() - t)
            if got != payload:
                raise RuntimeError(f"{config}, {size} B: got {len(got)} other bytes back")
        cpu = _cpu_s(os.getpid()) + _cpu_s(proc.pid) - cpu0
        pub.put(b"")  # the echo's end
        proc.wait(timeout=10)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        session.close()
    rt = sorted(times[warmup:])
    return {
        "config": config,
        "bytes": size,
        "round_trips": round_trips,
        "median_us": rt[len(rt) // 2] * 1e6,
        "p99_us": rt[min(len(rt) - 1, int(len(rt) * 0.99))] * 1e6,
        "cpu_us_per_round_trip": cpu / round_trips * 1e6,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--round-trips", type=int, default=1000)
    p.add_argument("--warmup", type=int, default=100)
    p.add_argument("--sizes", default=",".join(map(str, SIZES)), help="bytes, comma-separated")
    p.add_argument("--out", type=Path)
    p.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        return child(*a.child)
    sizes = [int(s) for s in a.sizes.split(",")]
    results = []
    print(f"{'bytes':>9} {'shared memory':>14} {'median us':>10} {'p99 us':>9} {'CPU us/rt':>10}")
    for size in sizes:
        for config in CONFIGS:
            r = measure(config, size, a.round_trips, a.warmup)
            results.append(r)
            print(
                f"{size:>9} {config:>14} {r['median_us']:>10.0f} {r['p99_us']:>9.0f}"
                f" {r['cpu_us_per_round_trip']:>10.0f}",
                flush=True,
            )
    if a.out:
        doc = {
            "bench": "zenoh_shm",
            "eclipse_zenoh": version("eclipse-zenoh"),
            "load": os.getloadavg(),
            "results": results,
        }
        a.out.write_text(json.dumps(doc, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
