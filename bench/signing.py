"""What signing costs per message: sign on the sender, verify on each receiver.

Messages of the shapes a cycle carries (a requests message of 10 requests; a tick with
a 181-ray laser scan), each timed beside what a host does to it anyway in the same run
(msgpack encode on the sender; decode and validation on a receiver), for both key
types distarch signs with (Ed25519; ECDSA P-256, the key type of the test TLS
certificates). The figures are medians over rounds, in microseconds; the ratio to the
message's own encode + decode is what the machine's speed does not change much.

    python -m bench.signing [--rounds 7] [--n 2000] [--out bench/out/signing.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from distarch.auction import Request  # noqa: E402
from distarch.devices import LaserScan, Odometry  # noqa: E402
from distarch.runtime import messages as M  # noqa: E402
from distarch.runtime.signing import (  # noqa: E402
    Signer,
    Verifier,
    generate_key,
    load_private_key,
    load_public_key,
)


def _messages() -> dict[str, M.Wire]:
    reqs = [
        Request(f"go_to_{i}", "motor", {"distance_m": 1.0 + i, "yaw_rad": 0.3}, {}, (0, i, f"g{i}"))
        for i in range(10)
    ]
    requests = M.requests_wire(host="nav", epoch=7, cycle=100, requests=reqs, unmet=["visit"])
    scan = LaserScan(-1.5708, 0.01745, 8.0, tuple(2.0 + (i % 7) / 10 for i in range(181)))
    readings = {"position2d": Odometry(1.0, 2.0, 0.5, 0.3, 0.0), "laser": scan}
    tick = M.Tick(
        v=M.PROTOCOL_VERSION,
        host="robot",
        epoch=9,
        cycle=100,
        t=10.0,
        readings=M.readings_to_wire(readings),
        members={"robot": 9, "nav": 7},
    ).model_dump(mode="python")
    return {"requests (10 requests)": requests, "tick (181-ray laser)": tick}


def _median_us(fn: Any, n: int, rounds: int) -> float:
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(times)


def _keys(tmp: Path) -> dict[str, tuple[Signer, Verifier]]:
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    out: dict[str, tuple[Signer, Verifier]] = {}
    generate_key(tmp / "ed.key", tmp / "ed.pub")
    out["Ed25519"] = (
        Signer(load_private_key(tmp / "ed.key")),
        Verifier({"h": load_public_key(tmp / "ed.pub", "h")}),
    )
    k = ec.generate_private_key(ec.SECP256R1())
    (tmp / "ec.key").write_bytes(
        k.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )
    (tmp / "ec.pub").write_bytes(
        k.public_key().public_bytes(
            serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo
        )
    )
    out["ECDSA P-256"] = (
        Signer(load_private_key(tmp / "ec.key")),
        Verifier({"h": load_public_key(tmp / "ec.pub", "h")}),
    )
    return out


def run(n: int, rounds: int) -> dict[str, Any]:
    key = "distarch/bench/requests/h"
    rows = []
    with tempfile.TemporaryDirectory() as d:
        keys = _keys(Path(d))
        for name, msg in _messages().items():
            body = M.encode(msg)
            encode = _median_us(lambda msg=msg: M.encode(msg), n, rounds)
            decode = _median_us(lambda body=body: M.decode(body), n, rounds)
            for kname, (signer, verifier) in keys.items():
                signed = signer.sign(key, body)
                assert verifier.open("h", key, signed) == body
                sign = _median_us(lambda s=signer, b=body: s.sign(key, b), n, rounds)
                verify = _median_us(lambda v=verifier, p=signed: v.open("h", key, p), n, rounds)
                rows.append(
                    {
                        "message": name,
                        "bytes": len(body),
                        "key": kname,
                        "encode_us": round(encode, 1),
                        "decode_us": round(decode, 1),
                        "sign_us": round(sign, 1),
                        "verify_us": round(verify, 1),
                        "sign_over_encode": round(sign / encode, 2),
                        "verify_over_decode": round(verify / decode, 2),
                    }
                )
    return {"n": n, "rounds": rounds, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="messages per round")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--out", default="bench/out/signing.json")
    args = ap.parse_args(argv)
    doc = run(args.n, args.rounds)
    print("| message | bytes | key | encode | decode | sign | verify | sign/encode |"
          " verify/decode |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in doc["rows"]:
        print(
            f"| {r['message']} | {r['bytes']} | {r['key']} | {r['encode_us']} us |"
            f" {r['decode_us']} us | {r['sign_us']} us | {r['verify_us']} us |"
            f" {r['sign_over_encode']}x | {r['verify_over_decode']}x |"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
