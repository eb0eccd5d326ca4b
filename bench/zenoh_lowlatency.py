"""Does Zenoh's low-latency transport deliver every payload size? A probe, not a speed.

Zenoh 1.x offers ``transport/unicast/lowlatency`` (with ``qos`` off): the caller's
thread writes to the link itself, so no tx thread wakes per message, which measured
here took Zenoh's tx threads' CPU off every host. distarch does not use it: with
eclipse-zenoh 1.10.2 this probe finds payloads that it silently loses (a 60,000 B
payload, between 30,000 B and 64,000 B ones that arrive), while the default transport
delivers them all. A host whose readings carry a camera image would lose its tick
without a word. Rerun this after a Zenoh upgrade before using it::

    python -m bench.zenoh_lowlatency            # both transports, prints a table
    python -m bench.zenoh_lowlatency --out probe.json

Two sessions of this process on loopback (multicast scouting off), one put per size,
each awaited for up to a second.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from distarch.runtime.ports import loopback_endpoint  # noqa: E402

SIZES = (1_000, 30_000, 60_000, 64_000, 65_600, 70_000, 300_000, 1_000)


def _config(lowlatency: bool, listen: str | None = None, connect: str | None = None) -> Any:
    c = zenoh.Config()
    c.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        c.insert_json5("listen/endpoints", json.dumps([listen]))
    if connect:
        c.insert_json5("connect/endpoints", json.dumps([connect]))
    if lowlatency:
        c.insert_json5("transport/unicast/lowlatency", "true")
        c.insert_json5("transport/unicast/qos/enabled", "false")
    return c


def probe(lowlatency: bool, sizes: tuple[int, ...] = SIZES) -> list[dict[str, Any]]:
    """One put of each size from one session to another; what arrived."""
    ep = loopback_endpoint()
    a = zenoh.open(_config(lowlatency, listen=ep))
    b = zenoh.open(_config(lowlatency, connect=ep))
    got: list[int] = []
    arrived = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        got.append(len(sample.payload.to_bytes()))
        arrived.set()

    sub = b.declare_subscriber("probe/**", zenoh.handlers.Callback(on_sample, indirect=False))
    ready = b.liveliness().declare_token("probe/ready")
    seen = a.liveliness().get("probe/ready", timeout=5.0)
    assert any(True for _ in seen), "the sessions did not connect"
    time.sleep(0.2)  # the subscriber's declaration travels after the token's reply
    out = []
    try:
        for n in sizes:
            arrived.clear()
            a.put("probe/x", b"a" * n, congestion_control=zenoh.CongestionControl.BLOCK)
            ok = arrived.wait(1.0)
            out.append({"bytes": n, "delivered": ok and got[-1] == n})
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]
        ready.undeclare()  # type: ignore[no-untyped-call]
        b.close()
        a.close()
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, help="write JSON here")
    args = p.parse_args(argv)
    doc: dict[str, Any] = {"bench": "zenoh_lowlatency", "results": {}}
    for name, low in (("default", False), ("lowlatency", True)):
        res = probe(low)
        doc["results"][name] = res
        lost = [r["bytes"] for r in res if not r["delivered"]]
        print(
            f"{name:10}: "
            + "  ".join(f"{r['bytes']} {'ok' if r['delivered'] else 'LOST'}" for r in res)
        )
        print(f"{'':10}  lost: {lost or 'none'}")
    if args.out:
        args.out.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
