"""What the live view costs the robot: lockstep cycle rate with and without a viewer.

Experiment C (deploy/goal-discovery.yaml: hosts ``sim``, ``nav``, ``vision``, every
host a process, lockstep, recorded as ``distarch run`` records by default), run in
alternate rounds

- ``none``: ``distarch run FILE --record R``;
- ``viewer``: ``distarch run FILE --record R --view --view-port 0 --view-wait``, with a
  Foxglove WebSocket client (websocket-client, ``foxglove.sdk.v1``) subscribed to every
  channel from before cycle 0 and reading every message as it comes,

the order swapped every round (ABBA...) so that a drift in the machine's load falls
on both. Cycles/s come from the record's per-cycle wall stamps (the clock's tick to
tick, as ``bench.sim_speed``'s "cycles only"): the same clock, the same cycles, the same
record in both; only the viewer differs. The summary takes the medians over rounds.

    python -m bench.view_cost --rounds 5 --out view.json
    python -m bench.view_cost --quick --out view.json          # one round each
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import re
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from importlib import metadata
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

EXPERIMENT_C = ROOT / "deploy" / "goal-discovery.yaml"
# The clock's own account of what sending to viewers cost it (distarch host prints it).
_FILLED = re.compile(r"view: (\d+) cycles missed live filled in from the record")
_FEED = re.compile(r"viewers: (\d+) cycles sent, ([0-9.]+) us per cycle on the clock")
VARIANTS = ("none", "viewer")
TARGET = 0.95  # the robot with a viewer at >= 95 % of its rate without (noise: a few %)


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    versions = {}
    for pkg in ("eclipse-zenoh", "foxglove-sdk"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = "?"
    return {
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        **versions,
        "loadavg_1min": os.getloadavg()[0],
    }


class _Client:
    """Subscribes to every channel of the view and reads every message until the end."""

    def __init__(self, port: int) -> None:
        import websocket

        self.ws = websocket.create_connection(
            f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], timeout=300
        )
        channels: list[dict[str, Any]] = []
        while not channels:
            frame = self.ws.recv()
            if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
                channels = json.loads(frame)["channels"]
        self.channels = len(channels)
        self.topics = {i: c["topic"] for i, c in enumerate(channels)}
        subs = [{"id": i, "channelId": c["id"]} for i, c in enumerate(channels)]
        self.messages = 0
        self.cycles: list[int] = []
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        try:
            while True:
                frame = self.ws.recv()
                if isinstance(frame, bytes) and frame and frame[0] == 0x01:
                    (sub,) = struct.unpack_from("<I", frame, 1)
                    self.messages += 1
                    if self.topics[sub] == "/cycle":
                        self.cycles.append(json.loads(frame[13:])["cycle"])
        except Exception:  # the server went away at the end of the run
            pass


def _walls(record: Path) -> dict[str, Any]:
    from distarch.record.reader import read_record

    rec = read_record(record)
    walls = [c.marker.wall for c in rec.cycles if c.marker.wall is not None]
    steps = sorted(b - a for a, b in itertools.pairwise(walls))
    span = walls[-1] - walls[0]
    return {
        "cycles": len(rec.cycles),
        "cycles_wall_s": span,
        "cycles_per_s": (len(walls) - 1) / span,
        "ms_per_cycle_median": 1e3 * statistics.median(steps),
        "ms_per_cycle_p99": 1e3 * steps[min(len(steps) - 1, int(0.99 * len(steps)))],
        "awards": [{m: a.winner for m, a in sorted(c.auctions.items())} for c in rec.cycles],
    }


def run_once(variant: str, deployment: Path, timeout: float = 600.0) -> dict[str, Any]:
    """One ``distarch run`` of ``deployment``, with or without a viewer."""
    with tempfile.TemporaryDirectory(prefix="distarch-viewcost-") as tmp:
        rec = Path(tmp) / "run.mcap"
        args = [sys.executable, "-m", "distarch.cli", "run", str(deployment), "--record",
                str(rec), "--out", str(Path(tmp) / "fig")]  # fmt: skip
        if variant == "viewer":
            args += ["--view", "--view-port", "0", "--view-page-port", "0", "--view-wait"]
        t0 = time.monotonic()
        proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        assert proc.stdout is not None
        lines: list[str] = []
        client: _Client | None = None
        for raw in proc.stdout:
            line = raw.decode(errors="replace").rstrip()
            lines.append(line)
            if variant == "viewer" and client is None and "view: ws://" in line:
                port = int(line.split("ws://", 1)[1].split()[0].rsplit(":", 1)[1])
                client = _Client(port)
        code = proc.wait(timeout)
        proc.stdout.close()
        out: dict[str, Any] = {"variant": variant, "launch_wall_s": time.monotonic() - t0}
        if code != 0 or not rec.exists():
            out["error"] = f"exit code {code}:\n" + "\n".join(lines[-15:])
            return out
        out.update(_walls(rec))
        feed = _FEED.search("\n".join(lines))
        if feed is not None:
            out["feed_cycles"] = int(feed.group(1))
            out["feed_us_per_cycle"] = float(feed.group(2))
        if client is not None:
            client.thread.join(60)
            # Cycles the viewer missed live (it yields to the hosts), sent at the end
            # from the finished record.
            filled = next((int(m.group(1)) for ln in lines if (m := _FILLED.search(ln))), 0)
            out["client"] = {
                "channels": client.channels,
                "messages": client.messages,
                "cycles": len(client.cycles),
                "every_cycle": sorted(client.cycles) == list(range(out["cycles"])),
                "live_in_order": client.cycles[: len(client.cycles) - filled]
                == sorted(client.cycles[: len(client.cycles) - filled]),
                "filled_in_from_the_record": filled,
            }
        return out


def summarise(rounds: list[dict[str, dict[str, Any]]]) -> dict[str, Any]:
    """Medians over rounds, the ratio viewer / none, and whether the awards matched."""
    s: dict[str, Any] = {}
    for v in VARIANTS:
        ok = [r[v] for r in rounds if "error" not in r[v]]
        if ok:
            s[f"{v}_cycles_per_s"] = statistics.median(x["cycles_per_s"] for x in ok)
            s[f"{v}_ms_per_cycle_median"] = statistics.median(x["ms_per_cycle_median"] for x in ok)
    if "none_cycles_per_s" in s and "viewer_cycles_per_s" in s:
        s["ratio_viewer_vs_none"] = s["viewer_cycles_per_s"] / s["none_cycles_per_s"]
        s["meets_target"] = s["ratio_viewer_vs_none"] >= TARGET
        per_round = [
            r["viewer"]["cycles_per_s"] / r["none"]["cycles_per_s"]
            for r in rounds
            if "error" not in r["viewer"] and "error" not in r["none"]
        ]
        s["ratio_per_round"] = per_round
    feeds = [r["viewer"]["feed_us_per_cycle"] for r in rounds if "feed_us_per_cycle" in r["viewer"]]
    if feeds:
        s["feed_us_per_cycle_on_the_clock"] = statistics.median(feeds)
        if "none_cycles_per_s" in s:
            s["feed_share_of_a_cycle"] = (
                s["feed_us_per_cycle_on_the_clock"] * 1e-6 * s["none_cycles_per_s"]
            )
    awards = [r[v]["awards"] for r in rounds for v in VARIANTS if "error" not in r[v]]
    s["same_awards_every_run"] = all(a == awards[0] for a in awards)
    clients = [r["viewer"].get("client", {}) for r in rounds if "error" not in r["viewer"]]
    s["viewer_saw_every_cycle"] = all(c.get("every_cycle") for c in clients)
    s["cycles_filled_in_per_round"] = [c.get("filled_in_from_the_record", 0) for c in clients]
    return s


def print_table(doc: dict[str, Any]) -> None:
    print(f"live view cost: {doc['config']['deployment']}, {len(doc['rounds'])} rounds,"
          f" load {doc['machine']['loadavg_1min']:.1f}")  # fmt: skip
    print(f"{'round':>5}  {'variant':8} {'cycles/s':>9} {'ms/cycle p50':>13} {'p99':>7}  client")
    for i, r in enumerate(doc["rounds"]):
        for v in r["order"]:
            x = r[v]
            if "error" in x:
                print(f"{i:>5}  {v:8} ERROR {x['error'].splitlines()[0]}")
                continue
            c = x.get("client")
            extra = (
                f"{c['cycles']} cycles ({c['filled_in_from_the_record']} filled in at the"
                f" end), {c['messages']} messages, every cycle: {c['every_cycle']};"
                f" clock's feed {x.get('feed_us_per_cycle', 0):.0f} us/cycle"
                if c
                else ""
            )
            print(f"{i:>5}  {v:8} {x['cycles_per_s']:9.1f} {x['ms_per_cycle_median']:13.2f}"
                  f" {x['ms_per_cycle_p99']:7.2f}  {extra}")  # fmt: skip
    s = doc["summary"]
    if "ratio_viewer_vs_none" in s:
        print(
            f"median: none {s['none_cycles_per_s']:.1f} cycles/s, viewer"
            f" {s['viewer_cycles_per_s']:.1f} cycles/s: ratio {s['ratio_viewer_vs_none']:.3f}"
            f" (target >= {TARGET}: {'met' if s['meets_target'] else 'missed'}); per round"
            f" {', '.join(f'{x:.3f}' for x in s['ratio_per_round'])}"
        )
    if "feed_us_per_cycle_on_the_clock" in s:
        print(
            f"the clock's time sending to the viewer: {s['feed_us_per_cycle_on_the_clock']:.0f}"
            f" us per cycle (median), {100 * s.get('feed_share_of_a_cycle', 0):.2f} % of a cycle"
        )
    print(f"same awards in every run: {s['same_awards_every_run']}; the viewer saw every cycle:"
          f" {s['viewer_saw_every_cycle']} (filled in from the record at the end, per round:"
          f" {s['cycles_filled_in_per_round']})")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="one round of each")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--deployment", type=Path, default=EXPERIMENT_C)
    p.add_argument("--out", type=Path)
    a = p.parse_args(argv)
    rounds_n = 1 if a.quick else a.rounds
    rounds: list[dict[str, Any]] = []
    for i in range(rounds_n):
        order = VARIANTS if i % 2 == 0 else VARIANTS[::-1]
        r: dict[str, Any] = {"order": list(order)}
        for v in order:
            r[v] = run_once(v, a.deployment)
        rounds.append(r)
    dep = a.deployment.resolve()
    doc = {
        "bench": "view_cost",
        "machine": machine(),
        "config": {
            "deployment": str(dep.relative_to(ROOT) if dep.is_relative_to(ROOT) else dep),
            "rounds": rounds_n,
        },
        "rounds": [{k: v for k, v in r.items()} for r in rounds],
        "summary": summarise(rounds),
    }
    for r in doc["rounds"]:
        for v in VARIANTS:
            r[v].pop("awards", None)
    print_table(doc)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(doc, indent=2) + "\n")
    errors = any("error" in r[v] for r in rounds for v in VARIANTS)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
