"""dora-rs coordinator (the mutex node) of bench/peers_dora.py's arbitration cycle.

Each cycle: send ``tick`` (cycle n); take one ``bid_<i>`` (n, distance) from each
behavior node; award the mutex to the nearest (one ``award`` output: n, winner);
take one ``ack_<i>`` from each; cycle done. Latency of a cycle: tick sent -> last ack
(bare_cycle's definition). After ``BENCH_DORA_WARMUP + BENCH_DORA_CYCLES`` cycles it
writes ``BENCH_DORA_OUT`` (JSON) and exits, which closes the behavior nodes' inputs.
"""

from __future__ import annotations

import json
import os
import time

import pyarrow as pa
from dora import Node

BEHAVIORS = int(os.environ.get("BENCH_DORA_BEHAVIORS", "3"))
CYCLES = int(os.environ.get("BENCH_DORA_CYCLES", "1000"))
WARMUP = int(os.environ.get("BENCH_DORA_WARMUP", "100"))
OUT = os.environ.get("BENCH_DORA_OUT", "dora-result.json")
EVENT_TIMEOUT = 5.0  # seconds without an event: the dataflow is broken


def main() -> None:
    t_start = time.perf_counter()
    node = Node()
    t_ready = time.perf_counter()
    lat: list[float] = []
    bids: dict[int, float] = {}
    acks = 0
    n = 0
    t_tick = time.perf_counter()
    node.send_output("tick", pa.array([n], type=pa.int64()))
    t0 = t_tick
    error = None
    while n < WARMUP + CYCLES:
        event = node.next(timeout=EVENT_TIMEOUT)
        if event is None:
            error = "event stream closed"
            break
        if event["type"] != "INPUT":
            if event["type"] in ("STOP", "ERROR"):
                error = f"{event['type']} at cycle {n}"
                break
            continue
        eid = event["id"]
        v = event["value"].to_pylist()
        if int(v[0]) != n:
            continue  # not this cycle's (cannot happen in lockstep)
        if eid.startswith("bid_"):
            bids[int(eid[4:])] = float(v[1])
            if len(bids) == BEHAVIORS:
                winner = min(bids, key=lambda i: (bids[i], i))
                node.send_output("award", pa.array([n, winner], type=pa.int64()))
                bids.clear()
        elif eid.startswith("ack_"):
            acks += 1
            if acks == BEHAVIORS:
                t = time.perf_counter()
                lat.append(t - t_tick)
                acks = 0
                n += 1
                if n == WARMUP:
                    t0 = t
                if n < WARMUP + CYCLES:
                    t_tick = time.perf_counter()
                    node.send_output("tick", pa.array([n], type=pa.int64()))
    t_end = time.perf_counter()
    with open(OUT, "w") as f:
        json.dump(
            {
                "cycles_done": n,
                "warmup": WARMUP,
                "latencies_s": lat[WARMUP:],
                "measured_s": t_end - t0,
                "node_init_s": t_ready - t_start,
                "error": error,
            },
            f,
        )


if __name__ == "__main__":
    main()
