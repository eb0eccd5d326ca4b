"""ROS 2: odometry in to Twist out, through distarch and through a plain rclpy relay.

One run, one machine, the same odometry messages on two paths:

* **distarch**: ``distarch run`` of a realtime deployment (``--period``, default
  0.05 s) with two hosts as processes: ``robot`` (device set ``ros2``: the clock, the
  motor's mutex) and ``nav`` (one behavior, :class:`EchoOdometry`, that commands
  ``v = odometry.x``). Odometry in on ``odom``; the cycle snapshots the newest, the
  behavior host requests and wins the motor, its command goes back over Zenoh, the
  robot host publishes it on ``cmd_vel``;
* **relay**: a plain rclpy node in a process of its own (``--relay``) that publishes
  each ``odom_relay`` message's x as a Twist on ``cmd_vel_relay`` in its callback.

The bench's own node (in this process) publishes odometry at ``--rate`` Hz on both
topics, ``x`` a sequence number (k / 1000), and stamps each send and each receipt with
``time.monotonic()`` (one clock for all processes of a machine). Two figures per path:

* *acted on*: for each odometry message a Twist answers, the first such Twist's
  receipt minus the message's send (distarch answers only the newest message at each
  cycle's snapshot: its age then, plus the cycle's phases: tick, requests, awards,
  commands between two processes);
* *reaction*: for every odometry message sent, the first Twist that answers it or a
  newer one (distarch's includes waiting for the next cycle: up to one period). Every
path is Fast DDS on loopback, discovery limited to this machine, a domain of its own.

    python -m bench.ros2_latency [--seconds 15] [--period 0.05] [--rate 100] [--out FILE]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from distarch.behavior import Behavior, Snapshot
from distarch.devices import Odometry, VelocityCommand

ROOT = Path(__file__).resolve().parents[1]


class EchoOdometry(Behavior):
    """Commands ``v = odometry.x``: the Twist says which odometry message it answers."""

    mutexes = ("motor",)
    sensors = ("position2d",)

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        return {"distance_m": 1.0}

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        if "motor" not in owned:
            return {}
        return {"motor": VelocityCommand(snap.reading("position2d", Odometry).x, 0.0)}


def _ros_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
        PYTHONPATH=os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep),
    )
    return env


def relay() -> None:
    """The baseline: odom_relay -> cmd_vel_relay in the subscription's callback."""
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry as OdometryMsg

    rclpy.init()
    node = rclpy.create_node("relay")
    pub = node.create_publisher(Twist, "cmd_vel_relay", 10)

    def on_odom(msg: Any) -> None:
        out = Twist()
        out.linear.x = msg.pose.pose.position.x
        pub.publish(out)

    node.create_subscription(OdometryMsg, "odom_relay", on_odom, 10)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    with contextlib.suppress(Exception):  # shut down by SIGTERM: rclpy raises as spin ends
        rclpy.spin(node)


def _deployment(path: Path, period: float) -> Path:
    import yaml

    spec = {
        "name": "ros2-latency",
        "plugins": ["bench.ros2_latency"],
        "cycle": {"mode": "realtime", "period": period, "max_cycles": 10**6, "until": "never"},
        "hosts": [
            {
                "name": "robot",
                "mutexes": ["motor"],
                "devices": {
                    "type": "ros2",
                    "params": {
                        "scan": None,
                        "status": None,
                        "max_speed": 20.0,
                        "reading_max_age": 1.0,
                        "odom": {"topic": "odom", "qos": {"reliability": "reliable", "depth": 10}},
                        "odom_frame": "odom",
                        "base_frame": "base_link",
                    },
                },
            },
            {
                "name": "nav",
                "goals": [
                    {"name": "echo", "behavior": {"type": "bench.ros2_latency:EchoOdometry"}}
                ],
            },
        ],
    }
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def _reaction(sent: Mapping[int, float], got: Mapping[int, float]) -> list[float]:
    """For every odometry message sent, the time until the first Twist that answers it
    or a newer one (a path that skips messages answers the next newer one)."""
    first_after: list[tuple[int, float]] = []  # (k, earliest receipt of any k' >= k)
    best = float("inf")
    for k in sorted(got, reverse=True):
        best = min(best, got[k])
        first_after.append((k, best))
    first_after.reverse()
    out, i = [], 0
    for k in sorted(sent):
        while i < len(first_after) and first_after[i][0] < k:
            i += 1
        if i < len(first_after):
            out.append(first_after[i][1] - sent[k])
    return out


def _stats(lat: list[float]) -> dict[str, float]:
    ms = sorted(x * 1000 for x in lat)
    if len(ms) < 2:  # the path (nearly) never delivered in the window
        nan = float("nan")
        return {
            "n": len(ms),
            "p50_ms": nan,
            "p90_ms": nan,
            "p99_ms": nan,
            "max_ms": ms[-1] if ms else nan,
            "mean_ms": nan,
        }
    q = statistics.quantiles(ms, n=100, method="inclusive")
    return {
        "n": len(ms),
        "p50_ms": q[49],
        "p90_ms": q[89],
        "p99_ms": q[98],
        "max_ms": ms[-1],
        "mean_ms": statistics.fmean(ms),
    }


def run(seconds: float = 15.0, period: float = 0.05, rate: float = 100.0) -> dict[str, Any]:
    """Both paths in one run; their latencies (ms) and the ratios distarch / relay."""
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry as OdometryMsg
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    domain = 60 + os.getpid() % 40
    env = _ros_env(domain)
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION")})
    tmp = Path(tempfile.mkdtemp(prefix="distarch-ros2-lat-"))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(
        "bench", context=ctx, enable_rosout=False, start_parameter_services=False
    )
    sent: dict[int, float] = {}
    got: dict[str, dict[int, float]] = {"distarch": {}, "relay": {}}
    lock = threading.Lock()
    measuring = threading.Event()

    def receiver(path: str) -> Any:
        def on_twist(msg: Any) -> None:
            t = time.monotonic()
            k = round(msg.linear.x * 1000)
            if measuring.is_set():
                with lock:
                    got[path].setdefault(k, t)

        return on_twist

    node.create_subscription(Twist, "cmd_vel", receiver("distarch"), 100)
    node.create_subscription(Twist, "cmd_vel_relay", receiver("relay"), 100)
    pubs = [
        node.create_publisher(OdometryMsg, "odom", 10),
        node.create_publisher(OdometryMsg, "odom_relay", 10),
    ]
    counter = [0]

    def tick() -> None:
        counter[0] += 1
        k = counter[0] % 10_000 or 1  # x = 0 is the robot host's safe state
        msg = OdometryMsg()
        msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        msg.pose.pose.position.x = k / 1000
        msg.pose.pose.orientation.w = 1.0
        order = pubs if k % 2 else pubs[::-1]  # neither path is always published first
        with lock:
            sent[k] = time.monotonic()
        for p in order:
            p.publish(msg)

    node.create_timer(1.0 / rate, tick)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "bench.ros2_latency", "--relay"],
            cwd=ROOT,
            env=env,
            start_new_session=True,
        ),
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distarch.cli",
                "run",
                str(_deployment(tmp / "dep.yaml", period)),
                "--no-record",
            ],
            cwd=ROOT,
            env=env,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
        ),
    ]
    try:
        # Both paths deliver before the window opens (DDS discovery, distarch's start).
        measuring.set()
        end = time.monotonic() + 120
        while not all(got.values()):
            if time.monotonic() > end or any(p.poll() is not None for p in procs):
                raise SystemExit("a path never delivered (or its process ended)")
            time.sleep(0.1)
        with lock:
            for g in got.values():
                g.clear()
        t0 = time.monotonic()
        time.sleep(seconds)  # the measuring window: a duration, nothing to wait for
        measuring.clear()
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            p.wait(30)
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    out: dict[str, Any] = {"seconds": seconds, "period_s": period, "odom_rate_hz": rate}
    with lock:
        window = {k: t for k, t in sent.items() if t >= t0}
        for path, g in got.items():
            acted = [t - window[k] for k, t in g.items() if k in window]
            out[path] = _stats(acted)
            out[path + "_reaction"] = _stats(_reaction(window, g))
    for kind in ("", "_reaction"):
        d, r = out["distarch" + kind], out["relay" + kind]
        out[f"ratio{kind}_p50"] = d["p50_ms"] / r["p50_ms"]
        out[f"ratio{kind}_p99"] = d["p99_ms"] / r["p99_ms"]
    out["load_1min"] = os.getloadavg()[0]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--relay", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--period", type=float, default=0.05)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--out", help="write the figures (JSON) here")
    a = ap.parse_args()
    if a.relay:
        relay()
        return
    res = run(a.seconds, a.period, a.rate)
    for kind, what in (
        ("", "odometry acted on -> its Twist"),
        ("_reaction", "every odometry -> the first Twist of it or newer"),
    ):
        print(what)
        for path in ("distarch", "relay"):
            s = res[path + kind]
            print(
                f"  {path:9s} n={s['n']:5d}  p50 {s['p50_ms']:7.2f} ms  p90 {s['p90_ms']:7.2f}"
                f"  p99 {s['p99_ms']:7.2f}  max {s['max_ms']:7.2f}"
            )
        print(
            f"  ratio distarch/relay: p50 {res[f'ratio{kind}_p50']:.1f}x,"
            f" p99 {res[f'ratio{kind}_p99']:.1f}x"
        )
    print(
        f"(period {res['period_s']} s, odometry {res['odom_rate_hz']:g} Hz,"
        f" load {res['load_1min']:.1f})"
    )
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
