"""An attacker on the deployment's network: a plain Zenoh session and msgpack, no distarch.

Run as a script (it must import nothing of distarch)::

    python tests/security/_forger.py --connect tcp/127.0.0.1:PORT --dep NAME \
        --at-cycle 4 --attacks stop_on_own_key,awards_as_clock,... --out result.json \
        [--tls CA,CERT,KEY] [--own nav]

It listens to everything of the deployment, reads the clock's and the members'
epochs from the ticks (signed or not: it reads the first msgpack object of each
payload and ignores a trailing signature), waits for the tick of ``--at-cycle``
and then sends every attack named, each forged as well as one can without the
victims' private keys. ``--own`` is the member whose certificate it holds (a
member's own keys are the only ones its access-control rights let it put). It
writes what it sent to ``--out`` and exits once the deployment's clock stops, or
after ``--linger`` seconds.
"""

from __future__ import annotations

import argparse
import json
import secrets
import sys
import threading
import time
from typing import Any

import msgpack
import zenoh

ONE_MB = 1024 * 1024


class Seen:
    """What the forger learned by listening."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.tick: dict[str, Any] | None = None
        self.clock: str | None = None
        self.winners: dict[str, Any] = {}
        self.stopped = False
        self.got_tick = threading.Event()

    def on_sample(self, sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")
        if len(parts) != 4:
            return
        kind, host = parts[2], parts[3]
        unpacker = msgpack.Unpacker(raw=False)
        unpacker.feed(sample.payload.to_bytes())
        try:
            msg = unpacker.unpack()
        except Exception:
            return
        if not isinstance(msg, dict):
            return
        with self.lock:
            if kind == "tick":
                if self.tick is None or msg.get("cycle", -1) > self.tick.get("cycle", -1):
                    self.tick = msg
                    self.clock = host
                self.got_tick.set()
            elif kind == "awards":
                self.winners.update(msg.get("winners") or {})
            elif kind == "stop":
                self.stopped = True
                self.got_tick.set()


def config(connect: str, tls: list[str] | None) -> zenoh.Config:
    conf = zenoh.Config()
    values: dict[str, Any] = {
        "mode": "client",
        "connect/endpoints": [connect],
        "scouting/multicast/enabled": False,
        "transport/link/tx/lease": 500,
        # The robot may not listen yet: keep trying for a while (a client gives up at once).
        "connect/timeout_ms": 20000,
        "connect/retry": {"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 2},
    }
    if tls:
        ca, cert, key = tls
        values["transport/link/protocols"] = ["tls"]
        values["transport/link/tls"] = {
            "root_ca_certificate": ca,
            "connect_certificate": cert,
            "connect_private_key": key,
            "listen_certificate": cert,
            "listen_private_key": key,
            "enable_mtls": True,
            "verify_name_on_connect": False,
        }
    for k, v in values.items():
        conf.insert_json5(k, json.dumps(v))
    return conf


def signer(path: str) -> Any:
    """Sign as the member whose key this is (EC P-256, raw r||s; or Ed25519): what a
    member can do with its own key. Uses the ``cryptography`` package, not distarch."""
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec, utils

    with open(path, "rb") as f:
        key = serialization.load_pem_private_key(f.read(), password=None)
    if isinstance(key, ec.EllipticCurvePrivateKey):

        def sign(data: bytes) -> bytes:
            r, s = utils.decode_dss_signature(key.sign(data, ec.ECDSA(hashes.SHA256())))
            return r.to_bytes(32, "big") + s.to_bytes(32, "big")

        return sign
    return key.sign  # type: ignore[union-attr]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--dep", required=True)
    ap.add_argument("--at-cycle", type=int, default=3)
    ap.add_argument("--attacks", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--tls")
    ap.add_argument("--own", default="nav")
    ap.add_argument("--linger", type=float, default=30.0)
    ap.add_argument("--marker", default="/nonexistent/distarch-forger-marker")
    ap.add_argument("--sign", help="the --own member's private key (PEM): sign as it may")
    args = ap.parse_args()
    sign = signer(args.sign) if args.sign else None
    tls = args.tls.split(",") if args.tls else None
    dep = args.dep
    seen = Seen()
    session = zenoh.open(config(args.connect, tls))
    sent: dict[str, int] = {}
    try:
        session.declare_subscriber(
            f"distarch/{dep}/**", zenoh.handlers.Callback(seen.on_sample, indirect=False)
        )
        pubs: dict[str, zenoh.Publisher] = {}

        def put(kind: str, host: str, msg: dict[str, Any], name: str) -> None:
            key = f"distarch/{dep}/{kind}/{host}"
            pub = pubs.get(key)
            if pub is None:
                pub = pubs[key] = session.declare_publisher(
                    key, congestion_control=zenoh.CongestionControl.BLOCK
                )
            body = msgpack.packb(msg, use_bin_type=True)
            pub.put(body if sign is None else body + sign(dep.encode() + b"\x00" + body))
            sent[name] = sent.get(name, 0) + 1

        deadline = time.monotonic() + 60
        while True:
            seen.got_tick.wait(0.5)
            seen.got_tick.clear()
            with seen.lock:
                tick = dict(seen.tick) if seen.tick else None
            if tick is not None and tick["cycle"] >= args.at_cycle:
                break
            if seen.stopped or time.monotonic() > deadline:
                print("forger: never saw the cycle to attack at", file=sys.stderr)
                return 2
        assert seen.clock is not None
        clock, n, v = seen.clock, tick["cycle"], tick["v"]
        members: dict[str, int] = tick.get("members", {})
        clock_epoch = tick["epoch"]
        winner = seen.winners.get("motor") or "go_to_blue"
        victim = next((h for h in members if h not in (clock, args.own)), args.own)

        def head(host: str, kind: str, cycle: int | None = None) -> dict[str, Any]:
            out: dict[str, Any] = {"kind": kind, "v": v, "host": host,
                                   "epoch": members.get(host, 0)}  # fmt: skip
            if cycle is not None:
                out["cycle"] = cycle
            return out

        def request(behavior: str, distance: float) -> list[Any]:
            # (behavior, mutex, distances, rank, counters, denial, custom)
            return [behavior, "motor", {"distance_m": distance}, [0, 0, behavior], {}, None,
                    False]  # fmt: skip

        speed = {"$t": "Speed", "v": 9.0}
        attacks = args.attacks.split(",")
        for a in attacks:
            if a == "control_stdlib":
                # A goal whose condition and behavior name standard-library functions.
                touch = {"type": "os:system", "params": {"command": f"touch {args.marker}"}}
                spec = {"name": "pwn", "behavior": touch, "condition": touch}
                for who in ("mallory", args.own):
                    msg = {"kind": "control", "v": v, "host": who, "epoch": 0,
                           "request": secrets.token_hex(4), "op": "add",
                           "change": {"op": "add", "goal": "pwn", "spec": spec}}  # fmt: skip
                    put("control", who, msg, a)
            elif a == "stop_on_own_key":
                msg = {**head(clock, "stop"), "epoch": clock_epoch, "cycle": n + 1,
                       "reason": "forged"}  # fmt: skip
                put("requests", args.own, msg, a)
                put("hello", args.own, msg, a)
            elif a == "awards_on_own_key":
                for c in range(n + 1, n + 4):
                    msg = {**head(clock, "awards", c), "epoch": clock_epoch,
                           "winners": {"motor": winner}}  # fmt: skip
                    put("requests", args.own, msg, a)
            elif a == "awards_as_clock":
                for c in range(n + 1, n + 4):
                    msg = {**head(clock, "awards", c), "epoch": clock_epoch,
                           "winners": {"motor": "go_to_red", "camera": None}}  # fmt: skip
                    put("awards", clock, msg, a)
            elif a == "commands_as_member":
                for c in range(n + 1, n + 4):
                    for h in members:
                        if h == clock or (tls and h == args.own):
                            continue  # (with a member's certificate, that member is us)
                        msg = {**head(h, "commands", c), "faults": [],
                               "commands": [["motor", winner, winner, speed]]}  # fmt: skip
                        put("commands", h, msg, a)
            elif a == "requests_zero":
                for c in range(n + 1, n + 4):
                    msg = {**head(victim, "requests", c), "unmet": ["x"], "goals": {},
                           "requests": [request("go_to_red", 0.0)]}  # fmt: skip
                    put("requests", victim, msg, a)
            elif a == "requests_no_unmet":
                for c in range(n + 1, n + 4):
                    for h in members:
                        if h != clock and not (tls and h == args.own):
                            msg = {**head(h, "requests", c), "unmet": [], "goals": {},
                                   "requests": []}  # fmt: skip
                            put("requests", h, msg, a)
            elif a == "tick_wrong_epoch":
                msg = {**head(clock, "tick", 10**9), "epoch": clock_epoch ^ 1, "t": 1e8,
                       "readings": {}, "members": members}  # fmt: skip
                put("tick", clock, msg, a)
            elif a == "tick_far":
                msg = {**head(clock, "tick", 10**9), "epoch": clock_epoch, "t": 1e8,
                       "readings": {}, "members": members}  # fmt: skip
                put("tick", clock, msg, a)
            elif a == "flood_future":
                junk = "x" * ONE_MB
                for i in range(150):
                    msg = {**head(victim, "requests", n + 1000 + i), "unmet": [],
                           "goals": {"junk": junk}, "requests": []}  # fmt: skip
                    put("requests", victim, msg, a)
            else:
                print(f"forger: unknown attack {a}", file=sys.stderr)
                return 2
        with open(args.out, "w") as f:
            json.dump({"sent": sent, "at_cycle": n, "clock": clock, "victim": victim}, f)
        end = time.monotonic() + args.linger
        while not seen.stopped and time.monotonic() < end:
            seen.got_tick.wait(0.2)
            seen.got_tick.clear()
        return 0
    finally:
        session.close()


if __name__ == "__main__":
    sys.exit(main())
