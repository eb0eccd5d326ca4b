"""dora-rs behavior node of bench/peers_dora.py's arbitration cycle.

On ``tick`` (n): send ``bid`` (n, its distance); on ``award`` (n, winner): act (a
command if it won) and send ``ack`` (n). Its index comes from ``BENCH_DORA_INDEX``
(set per node in the dataflow). Exits when the coordinator's outputs close.
"""

from __future__ import annotations

import os

import pyarrow as pa
from dora import Node

INDEX = int(os.environ["BENCH_DORA_INDEX"])


def main() -> None:
    node = Node()
    x = 0.0
    target = float(1 + INDEX) * (1.0 if INDEX % 2 == 0 else -1.0)
    for event in node:
        if event["type"] != "INPUT":
            if event["type"] == "STOP":
                break
            continue
        v = event["value"].to_pylist()
        n = int(v[0])
        if event["id"] == "tick":
            node.send_output("bid", pa.array([n, int(abs(target - x) * 1000)], type=pa.int64()))
        elif event["id"] == "award":
            if int(v[1]) == INDEX:
                x += 0.05 if target > x else -0.05  # the command, applied at once
            node.send_output("ack", pa.array([n], type=pa.int64()))


if __name__ == "__main__":
    main()
