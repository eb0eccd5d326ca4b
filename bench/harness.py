"""Run a deployment's hosts as OS processes, instrumented, and measure its cycles.

The hosts are distarch's own :class:`~distarch.runtime.host.Host` over
:class:`~distarch.runtime.zenoh_transport.ZenohTransport`, as ``distarch run``
starts them (one process each, loopback full mesh), but each in this module's
driver (``python -m bench.harness HOST-ARGS``) instead of ``distarch host``: the
driver wraps the transport in :class:`TimedTransport`, which stamps every
publication and every delivery with ``time.perf_counter()`` (CLOCK_MONOTONIC on
Linux: one clock for every process of the machine), so that one cycle's
timeline can be put together across processes without touching the host.

Nothing here edits or patches the runtime; what is measured is what runs.
Every wait is bounded: hosts fail on their own after the deployment's
``phase_timeout``, and the parent kills every host it started past its deadline.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

import yaml  # noqa: E402

from distarch.runtime import keys  # noqa: E402
from distarch.runtime.ports import free_tcp_port, loopback_endpoint  # noqa: E402

__all__ = [
    "RuntimeRun",
    "TimedTransport",
    "analyse",
    "percentile",
    "run_deployment",
]

CYCLE_KINDS = frozenset({"tick", "sense", "requests", "awards", "commands", "done"})

# One event: (cycle, direction "in"/"out", kind, peer host, t, seconds spent, bytes)
Event = tuple[int, str, str, str, float, float, int]


def percentile(sorted_values: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0..1) of already sorted values, as bare_cycle computes p99."""
    if not sorted_values:
        return 0.0
    return sorted_values[min(len(sorted_values) - 1, int(len(sorted_values) * q))]


# --- the host side ---------------------------------------------------------------

THREADS_FROM = 100  # the default warmup: per-thread CPU is counted from this cycle on

#: ``"A:B"``: the host runs under callgrind (bench/instructions.py); at cycle A it
#: zeroes its counters and at cycle B it dumps them, so the dump holds cycles A..B
#: exactly, without start-up or shutdown.
CALLGRIND_WINDOW = os.environ.get("DISTARCH_BENCH_CALLGRIND", "")


def callgrind_mark(cycle: int) -> None:
    """At the window's cycles, have callgrind zero (first) or dump (last) this process's
    counters; blocking, so the mark falls exactly between two cycles (lockstep)."""
    if not CALLGRIND_WINDOW:
        return
    first, last = (int(x) for x in CALLGRIND_WINDOW.split(":"))
    if cycle not in (first, last):
        return
    flag = "-z" if cycle == first else "-d"
    subprocess.run(
        ["callgrind_control", flag, str(os.getpid())],
        check=True,
        capture_output=True,
        timeout=120,
    )


SWITCHES = "switches "  # the prefix of a thread group's context-switch count
SYSTEM = "sys "  # the prefix of a thread group's CPU in the kernel (part of its CPU)


def thread_cpu() -> dict[str, float]:
    """CPU seconds (user + system) of this process's threads, summed by thread name.

    Names lose their digits (Zenoh's ``rx-0``, ``rx-1`` are one group ``rx-``),
    and the main thread is ``main``. Each group's CPU in the kernel (a part of its
    CPU) is under ``SYSTEM + group``, its context switches (voluntary and not, a
    count) under ``SWITCHES + group``. Linux only (``/proc/self/task``); empty
    elsewhere.
    """
    out: dict[str, float] = defaultdict(float)
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return {}
    me = str(os.getpid())
    for tid in tasks:
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                stat = f.read()
            with open(f"/proc/self/task/{tid}/status") as f:
                status = f.read()
        except OSError:
            continue  # the thread ended meanwhile
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2 :].split()
        cpu = (int(fields[11]) + int(fields[12])) / tick  # utime, stime
        group = "main" if tid == me else re.sub(r"\d+", "", name)
        out[group] += cpu
        out[SYSTEM + group] += int(fields[12]) / tick
        # Context switches, counted (not seconds): each wake-up of a thread is one
        # voluntary switch; a preemption is a nonvoluntary one.
        for m in re.finditer(r"^(voluntary|nonvoluntary)_ctxt_switches:\s+(\d+)", status, re.M):
            out[SWITCHES + group] += int(m.group(2))
    return dict(out)


class TimedTransport:
    """A transport that records when each message of a cycle leaves and arrives.

    Wraps a started transport; the host sees the same interface. Cycle numbers
    are counted from the ticks (published by the clock, received by the others):
    in lockstep no message of cycle ``n + 1`` exists before tick ``n + 1``.
    Handler time (``dur`` of an ``in`` event) is the host's ``_on_message``:
    decoding and validating the message.
    """

    def __init__(self, inner: Any, *, is_clock: bool) -> None:
        self.inner = inner
        self.is_clock = is_clock
        self.cycle = -1
        self.events: list[Event] = []
        self.samples: dict[str, str] = {}  # kind/host -> one payload, base64
        self.reports: list[tuple[int, float]] = []
        self.cpu: list[tuple[int, float]] = []  # (cycle, process CPU seconds at its tick)
        # (cycle, {thread group: CPU seconds}) at the start of the measured cycles and at the end
        self.threads: list[tuple[int, dict[str, float]]] = []
        self.counts: dict[str, int] = defaultdict(int)  # "out:kind" / "in:kind" -> messages
        self.publish_cpu = 0.0  # the caller's CPU seconds in publish, from THREADS_FROM on
        self._kinds: dict[str, tuple[str, str]] = {}

    def _kind(self, key: str) -> tuple[str, str]:
        k = self._kinds.get(key)
        if k is None:
            p = keys.parse(key)
            k = self._kinds[key] = (str(p.kind.value), p.host)
        return k

    def publish(self, key: str, payload: bytes, *, local: bool = True) -> None:
        kind, host = self._kind(key)
        self.counts[f"out:{kind}"] += 1
        if kind == "tick" and self.is_clock:
            self.cycle += 1
            self.cpu.append((self.cycle, time.process_time()))
            if self.cycle == THREADS_FROM:
                self.threads.append((self.cycle, thread_cpu()))
            callgrind_mark(self.cycle)
        t = time.perf_counter()
        c = time.thread_time()
        self.inner.publish(key, payload, local=local)
        if self.cycle >= THREADS_FROM:
            self.publish_cpu += time.thread_time() - c
        if kind in CYCLE_KINDS and self.cycle >= 0:
            self.events.append(
                (self.cycle, "out", kind, host, t, time.perf_counter() - t, len(payload))
            )
            sample = f"{kind}/{host}"
            if sample not in self.samples:  # one payload per kind and host, encoded once
                self.samples[sample] = base64.b64encode(payload).decode()

    def subscribe(self, keyexpr: str, handler: Callable[[str, bytes], object]) -> Any:
        def timed(key: str, payload: bytes) -> None:
            t = time.perf_counter()
            kind, host = self._kind(key)
            self.counts[f"in:{kind}"] += 1
            if kind == "tick" and not self.is_clock:
                self.cycle += 1
                self.cpu.append((self.cycle, time.process_time()))
                if self.cycle == THREADS_FROM:
                    self.threads.append((self.cycle, thread_cpu()))
                callgrind_mark(self.cycle)
            handler(key, payload)
            if kind in CYCLE_KINDS and self.cycle >= 0:
                self.events.append(
                    (self.cycle, "in", kind, host, t, time.perf_counter() - t, len(payload))
                )

        return self.inner.subscribe(keyexpr, timed)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


async def _host_main(args: argparse.Namespace) -> int:
    import contextlib
    import signal

    from distarch.hosts.process import host_parts, settle_memory
    from distarch.runtime.deployment import load_deployment
    from distarch.runtime.host import CycleReport, Host
    from distarch.runtime.sessions import zenoh_settings
    from distarch.runtime.zenoh_transport import ZenohTransport

    plan = load_deployment(args.deployment)
    layout = plan.layout()
    parts = host_parts(plan, args.host)
    endpoints = json.loads(args.endpoints)
    # One host per process, as `distarch host` runs it (alone: its receive default).
    inner = ZenohTransport(zenoh_settings(plan, args.host, endpoints, alone=True), name=args.host)
    timed = TimedTransport(inner, is_clock=layout.clock == args.host)

    def on_cycle(r: CycleReport) -> None:
        timed.reports.append((r.cycle, time.perf_counter()))

    node = Host(layout, parts, timed, on_cycle=on_cycle if timed.is_clock else None)
    task = asyncio.current_task()
    if task is not None:
        asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, task.cancel)
    error: str | None = None
    await inner.start()
    settle_memory()  # as distarch host does
    prof = None
    if args.host in os.environ.get("DISTARCH_BENCH_CPROFILE", "").split(","):
        import cProfile  # a developer's look at one host: DISTARCH_BENCH_CPROFILE=dev,b0

        prof = cProfile.Profile()
        prof.enable()
    try:
        await node.run()
    except BaseException as e:
        error = f"{type(e).__name__}: {e}"
        raise
    finally:
        timed.threads.append((timed.cycle, {**thread_cpu(), "main in publish": timed.publish_cpu}))
        with contextlib.suppress(Exception):
            await inner.close()
        if prof is not None:
            prof.disable()
            prof.dump_stats(f"{args.timings}.prof")
        # Written even when the host fails: which messages it saw tells why.
        stats = node.statistics()
        ts = inner.statistics()
        doc = {
            "counts": dict(timed.counts),
            "transport": {
                k: getattr(ts, k)
                for k in ("published", "received", "delivered", "loop_wakeups", "dropped")
            },
            "host": args.host,
            "clock": timed.is_clock,
            "error": error,
            "last_cycle_seen": timed.cycle,
            "cycles": stats.cycles,
            "statistics": {
                "rejected_messages": dict(stats.rejected_messages),
                "stale_messages": stats.stale_messages,
                "rejected_commands": stats.rejected_commands,
                "faults": stats.faults,
            },
            "events": timed.events,
            "reports": timed.reports,
            "cpu": timed.cpu,
            "threads": timed.threads,
            "samples": timed.samples,
        }
        Path(args.timings).write_text(json.dumps(doc))
    return 0


def host_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of one instrumented host process."""
    p = argparse.ArgumentParser(description="one instrumented distarch host (bench)")
    p.add_argument("--deployment", required=True)
    p.add_argument("--host", required=True)
    p.add_argument("--endpoints", required=True)
    p.add_argument("--timings", required=True)
    args = p.parse_args(argv)
    try:
        from distarch.hosts.process import run_event_loop

        return run_event_loop(_host_main(args))
    except (KeyboardInterrupt, asyncio.CancelledError):
        return 130


# --- the parent side -------------------------------------------------------------


@dataclass
class RuntimeRun:
    """What the hosts of one run wrote, by host."""

    spec: dict[str, Any]
    hosts: dict[str, dict[str, Any]]
    wall_s: float
    profiles: dict[str, Path] = field(default_factory=dict)


def _py_spy() -> str | None:
    exe = Path(sys.executable).with_name("py-spy")
    return str(exe) if exe.exists() else shutil.which("py-spy")


def run_deployment(
    spec: dict[str, Any],
    *,
    timeout: float,
    workdir: Path | None = None,
    profile_hosts: Sequence[str] = (),
    profile_rate: int = 500,
    callgrind: str = "",
) -> RuntimeRun:
    """Run every host of ``spec`` (a deployment as data) to its cycle limit.

    ``profile_hosts``: run these hosts under ``py-spy record`` (raw collapsed
    stacks, non-blocking sampling); the files are in :attr:`RuntimeRun.profiles`.
    ``callgrind``: ``"A:B"``, every host under ``valgrind --tool=callgrind``, its
    counters zeroed at cycle A and dumped at cycle B (:func:`callgrind_mark`); the
    dumps (``<host>.callgrind.1``) are in :attr:`RuntimeRun.profiles`.
    Raises ``RuntimeError`` naming the host when one fails or the run outlasts
    ``timeout`` seconds (every host is then killed).
    """
    tmp = Path(workdir or tempfile.mkdtemp(prefix="distarch-bench-"))
    tmp.mkdir(parents=True, exist_ok=True)
    dep = tmp / f"{spec['name']}.yaml"
    dep.write_text(yaml.safe_dump(spec, sort_keys=False))
    names = [h["name"] for h in spec["hosts"]]
    endpoints = {h: loopback_endpoint(free_tcp_port()) for h in names}
    path = os.pathsep.join(x for x in (str(ROOT), os.environ.get("PYTHONPATH")) if x)
    env = {**os.environ, "PYTHONPATH": path}
    if callgrind:
        # The ROS 2 wheels' bootstrapper re-executes Python once with its library path:
        # that exec would leave valgrind behind (the process would run uninstrumented).
        env.update(DISTARCH_BENCH_CALLGRIND=callgrind, _ROS_WHEELS_BOOTSTRAP_COMPLETE="1")
    procs: dict[str, subprocess.Popen[bytes]] = {}
    logs: dict[str, Path] = {}
    profiles: dict[str, Path] = {}
    spy = _py_spy() if profile_hosts else None
    if profile_hosts and spy is None:
        raise RuntimeError("py-spy is not installed: pip install py-spy")
    t0 = time.perf_counter()
    try:
        for h in names:
            cmd = [
                sys.executable,
                "-m",
                "bench.harness",
                "--deployment",
                str(dep),
                "--host",
                h,
                "--endpoints",
                json.dumps(endpoints),
                "--timings",
                str(tmp / f"{h}.timings.json"),
            ]
            if h in profile_hosts and spy is not None:
                profiles[h] = tmp / f"{h}.pyspy.txt"
                cmd = [
                    spy,
                    "record",
                    "--nonblocking",
                    "--format",
                    "raw",
                    "--rate",
                    str(profile_rate),
                    "--output",
                    str(profiles[h]),
                    "--",
                    *cmd,
                ]
            if callgrind:
                out = tmp / f"{h}.callgrind"
                profiles[h] = out.with_name(out.name + ".1")  # the first dump: cycles A..B
                cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *cmd]
            logs[h] = tmp / f"{h}.log"
            with logs[h].open("wb") as log:
                procs[h] = subprocess.Popen(
                    cmd,
                    stdin=subprocess.DEVNULL,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    env=env,
                    cwd=ROOT,
                )
        deadline = time.monotonic() + timeout
        while True:
            codes = {h: p.poll() for h, p in procs.items()}
            bad = [h for h, c in codes.items() if c not in (None, 0)]
            if bad:
                h = bad[0]
                _stop(procs)  # the others write their timings as they go
                raise RuntimeError(
                    f"host {h} failed (exit code {codes[h]}):\n{_tail(logs[h])}"
                    + _last_seen(tmp, names)
                )
            if all(c == 0 for c in codes.values()):
                break
            if time.monotonic() > deadline:
                silent = [h for h, c in codes.items() if c is None]
                raise RuntimeError(
                    f"run of {spec['name']} outlasted {timeout:.0f} s; still running: {silent}"
                    + "".join(f"\n[{h}] {_tail(logs[h])}" for h in silent)
                )
            time.sleep(0.02)  # polling our own children; bounded by the deadline
    finally:
        _stop(procs)
    wall = time.perf_counter() - t0
    hosts = {h: json.loads((tmp / f"{h}.timings.json").read_text()) for h in names}
    return RuntimeRun(spec, hosts, wall, profiles)


def _last_seen(tmp: Path, names: Sequence[str]) -> str:
    """Per host that wrote its timings: the last cycle it saw and its last events."""
    out = []
    for h in names:
        f = tmp / f"{h}.timings.json"
        try:
            d = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        last = [e[:4] for e in d["events"][-4:]]
        out.append(f"\n  {h}: last cycle {d['last_cycle_seen']}, last events {last}")
    return "".join(out)


def _tail(path: Path, n: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return "(no output)"


def _stop(procs: dict[str, subprocess.Popen[bytes]], grace: float = 3.0) -> None:
    for p in procs.values():
        if p.poll() is None:
            p.terminate()
    deadline = time.monotonic() + grace
    for p in procs.values():
        try:
            p.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


# --- analysis --------------------------------------------------------------------


def _median(xs: Sequence[float]) -> float:
    return statistics.median(xs) if xs else 0.0


def analyse(run: RuntimeRun, warmup: int) -> dict[str, Any]:
    """Cycles/s, per-cycle latency, and where the cycle's time went.

    Latency of cycle ``n``: the clock's tick publication to the clock's cycle
    report (the same span as bare_cycle's tick sent -> last ack, plus the
    report). Throughput: measured cycles over the time from the first measured
    tick to the last measured report. ``stages``: medians (us) of the clock's
    milestones, which add up to the cycle period; ``behavior_hosts``: medians
    per behavior host of each hop and each computation.
    """
    clock_name = next(h for h, d in run.hosts.items() if d["clock"])
    clock = run.hosts[clock_name]
    by_host: dict[str, dict[int, list[Event]]] = {}
    for h, d in run.hosts.items():
        per: dict[int, list[Event]] = defaultdict(list)
        for e in d["events"]:
            per[e[0]].append(tuple(e))
        by_host[h] = per
    reports = {c: t for c, t in clock["reports"]}
    ticks = {
        c: e[4]
        for c, evs in by_host[clock_name].items()
        for e in evs
        if e[1] == "out" and e[2] == "tick"
    }
    measured = sorted(c for c in reports if c >= warmup and c in ticks)
    lat = sorted(reports[c] - ticks[c] for c in measured)
    total = reports[measured[-1]] - ticks[measured[0]] if measured else 0.0
    out: dict[str, Any] = {
        "cycles": len(measured),
        "warmup": warmup,
        "cycles_per_s": len(measured) / total if total > 0 else 0.0,
        "median_us": _median(lat) * 1e6,
        "p99_us": percentile(lat, 0.99) * 1e6,
        "mean_us": (statistics.fmean(lat) * 1e6) if lat else 0.0,
        "wall_s": run.wall_s,
        "clock": clock_name,
        "statistics": {h: d["statistics"] for h, d in run.hosts.items()},
    }
    out["stages"] = _clock_stages(by_host[clock_name], ticks, reports, measured)
    out["clock_loopback_us"] = _loopback(by_host[clock_name], clock_name, measured)
    out["behavior_hosts"] = {
        h: _behavior_stages(by_host[h], by_host[clock_name], clock_name, measured)
        for h, d in run.hosts.items()
        if not d["clock"] and _has_out(by_host[h], "requests")
    }
    out["messages"] = _message_table(run, by_host, measured)
    out["cpu_us_per_cycle"] = {h: _cpu_per_cycle(d["cpu"], measured) for h, d in run.hosts.items()}
    out["cpu_us_per_cycle_total"] = sum(out["cpu_us_per_cycle"].values())
    out["thread_cpu_us_per_cycle"] = {
        h: t for h, d in run.hosts.items() if (t := _threads_per_cycle(d.get("threads", [])))
    }
    return out


def _threads_per_cycle(snaps: list[list[Any]]) -> dict[str, float]:
    """CPU per cycle (us) of each thread group between the two snapshots of a host.

    The resolution is the kernel's clock tick (10 ms): over a thousand cycles
    that is a few us per cycle.
    """
    if len(snaps) < 2 or snaps[-1][0] <= snaps[0][0]:
        return {}
    (c0, a), (c1, b) = snaps[0], snaps[-1]
    n = c1 - c0
    return {
        g: round((b[g] - a.get(g, 0.0)) / n * (1 if g.startswith(SWITCHES) else 1e6), 1)
        for g in sorted(b)
    }


def _cpu_per_cycle(cpu: list[list[float]], measured: list[int]) -> float:
    """Process CPU time (every thread, Zenoh's included) per measured cycle, us."""
    at = {int(c): t for c, t in cpu}
    if not measured or measured[0] not in at or measured[-1] not in at:
        return 0.0
    n = measured[-1] - measured[0]
    return (at[measured[-1]] - at[measured[0]]) / n * 1e6 if n > 0 else 0.0


def _loopback(per: dict[int, list[Event]], me: str, measured: list[int]) -> dict[str, float]:
    """The clock's own publications coming back to it through Zenoh and the loop (us)."""
    gaps: dict[str, list[float]] = defaultdict(list)
    for c in measured:
        evs = per.get(c, [])
        for kind in ("tick", "awards"):
            o = [e[4] for e in evs if e[1] == "out" and e[2] == kind]
            i = [e[4] for e in evs if e[1] == "in" and e[2] == kind and e[3] == me]
            if o and i:
                gaps[kind].append(min(i) - min(o))
    return {k: _median(v) * 1e6 for k, v in gaps.items()}


def _has_out(per: dict[int, list[Event]], kind: str) -> bool:
    return any(e[1] == "out" and e[2] == kind for evs in per.values() for e in evs)


def _clock_stages(
    per: dict[int, list[Event]],
    ticks: dict[int, float],
    reports: dict[int, float],
    measured: list[int],
) -> dict[str, float]:
    """The clock's milestones in order, each as the median gap (us) from the previous."""
    names = [
        ("tick -> last requests in", "in", "requests"),
        ("-> awards out (auction, encode)", "out", "awards"),
        ("-> last commands in", "in", "commands"),
        ("-> last done in", "in", "done"),
    ]
    gaps: dict[str, list[float]] = defaultdict(list)
    for c in measured:
        evs = per.get(c, [])
        prev = ticks[c]
        for label, d, kind in names:
            ts = [e[4] for e in evs if e[1] == d and e[2] == kind]
            if not ts:
                continue
            t = max(ts)
            gaps[label].append(t - prev)
            prev = t
        gaps["-> cycle report (gate, apply, record)"].append(reports[c] - prev)
        if c + 1 in ticks:
            gaps["-> next tick out (step, readings, encode)"].append(ticks[c + 1] - reports[c])
    return {k: _median(v) * 1e6 for k, v in gaps.items()}


def _behavior_stages(
    mine: dict[int, list[Event]],
    clock: dict[int, list[Event]],
    clock_name: str,
    measured: list[int],
) -> dict[str, float]:
    """One behavior host: hops (clock -> it, it -> clock) and its own computations (us)."""

    def first(evs: list[Event], d: str, kind: str, peer: str | None = None) -> float | None:
        ts = [e[4] for e in evs if e[1] == d and e[2] == kind and (peer is None or e[3] == peer)]
        return min(ts) if ts else None

    def last(evs: list[Event], d: str, kind: str) -> float | None:
        ts = [e[4] for e in evs if e[1] == d and e[2] == kind]
        return max(ts) if ts else None

    gaps: dict[str, list[float]] = defaultdict(list)
    me = None
    for c in measured:
        b, k = mine.get(c, []), clock.get(c, [])
        tick_out = first(k, "out", "tick")
        tick_in = first(b, "in", "tick")
        req_out = first(b, "out", "requests")
        if me is None:
            me = next((e[3] for e in b if e[1] == "out"), None)
        req_in = first(k, "in", "requests", me)
        aw_out = last(k, "out", "awards")
        aw_in = last(b, "in", "awards")
        cmd_out = first(b, "out", "commands")
        cmd_in = first(k, "in", "commands", me)
        pairs = [
            ("hop tick (clock -> host)", tick_out, tick_in),
            ("goals + requests (evaluate, encode)", tick_in, req_out),
            ("hop requests (host -> clock)", req_out, req_in),
            ("wait for awards (other hosts, auction)", req_out, aw_in),
            ("hop awards (clock -> host)", aw_out, aw_in),
            ("act + commands (act, encode)", aw_in, cmd_out),
            ("hop commands (host -> clock)", cmd_out, cmd_in),
        ]
        for label, a, z in pairs:
            if a is not None and z is not None:
                gaps[label].append(z - a)
        for d, kind in (("in", "tick"), ("in", "awards")):
            durs = [e[5] for e in b if e[1] == d and e[2] == kind]
            if durs:
                gaps[f"decode {kind} (handler)"].append(sum(durs))
    return {k: _median(v) * 1e6 for k, v in gaps.items()}


def _message_table(
    run: RuntimeRun, by_host: dict[str, dict[int, list[Event]]], measured: list[int]
) -> dict[str, dict[str, float]]:
    """Per message kind: median size, handler time (decode) and publish time, per message."""
    size: dict[str, list[float]] = defaultdict(list)
    handle: dict[str, list[float]] = defaultdict(list)
    put: dict[str, list[float]] = defaultdict(list)
    want = set(measured)
    for per in by_host.values():
        for c, evs in per.items():
            if c not in want:
                continue
            for _, d, kind, _peer, _t, dur, nbytes in evs:
                if d == "out":
                    size[kind].append(nbytes)
                    put[kind].append(dur)
                else:
                    handle[kind].append(dur)
    per_cycle = max(1, len(measured))
    return {
        k: {
            "bytes": _median(size[k]),
            "sent_per_cycle": len(size[k]) / per_cycle,
            "delivered_per_cycle": len(handle[k]) / per_cycle,
            "publish_us": _median(put[k]) * 1e6,
            "handler_us": _median(handle[k]) * 1e6,
        }
        for k in sorted(size)
    }


def codec_costs(run: RuntimeRun, repeat: int = 300) -> dict[str, dict[str, float]]:
    """Decode (msgpack + pydantic validation) and encode (model_dump + msgpack) of one
    real message of each kind this run sent, in this process (us per message)."""
    import msgpack

    import bench.stubs  # noqa: F401  (registers the stub wire types)
    from distarch.runtime import messages as M

    out: dict[str, dict[str, float]] = {}
    for d in run.hosts.values():
        for name, b64 in sorted(d["samples"].items()):
            kind = name.split("/")[0]
            if kind in out:
                continue
            payload = base64.b64decode(b64)
            msg = M.decode(payload)
            t = time.perf_counter()
            for _ in range(repeat):
                M.decode(payload)
            dec = (time.perf_counter() - t) / repeat
            t = time.perf_counter()
            for _ in range(repeat):
                M.encode(msg)
            enc = (time.perf_counter() - t) / repeat
            t = time.perf_counter()
            for _ in range(repeat):
                msgpack.unpackb(payload, raw=False)
            unpack = (time.perf_counter() - t) / repeat
            out[kind] = {
                "bytes": len(payload),
                "decode_us": dec * 1e6,
                "of_which_msgpack_us": unpack * 1e6,
                "encode_us": enc * 1e6,
            }
    return out


def summarise_profile(path: Path, top: int = 25) -> dict[str, Any]:
    """Self and inclusive sample shares from py-spy's raw (collapsed) output.

    Each line is ``frame;frame;...;frame COUNT``, outermost first; a frame is
    ``function (file:line)``. Only the event loop's samples while the host runs
    count (start-up imports, the timings dump at exit and frameless native
    threads are skipped). Returns the functions with the most self samples
    and the inclusive share of a few groups that matter for the cycle.
    """
    selfc: dict[str, int] = defaultdict(int)
    total = skipped = 0
    stacks: list[tuple[str, int]] = []
    lines = path.read_text(errors="replace").splitlines() if path.exists() else []
    for line in lines:
        stack, _, n = line.rpartition(" ")
        if not n.isdigit():
            continue
        count = int(n)
        if not _in_cycles(stack):
            skipped += count
            continue
        total += count
        frames = [_short(f) for f in stack.split(";")]
        if frames and frames[-1].startswith("Runner.run ("):
            frames.append("<uvloop>")  # the native loop: its select and C callbacks
        if frames:
            selfc[frames[-1]] += count
        stacks.append((";".join(frames), count))
    groups = {
        "decode (messages.decode)": ("decode (distarch/runtime/messages.py",),
        "encode (messages.encode)": ("encode (distarch/runtime/messages.py",),
        "to/from wire conversions": (
            "request_to_msg",
            "request_from_msg",
            "auction_to_msg",
            "auction_from_msg",
            "command_to_msg",
            "command_from_msg",
            "readings_to_wire",
            "readings_from_wire",
            "event_to_msg",
            "fault_to_msg",
        ),
        "GoalSet.evaluate": ("evaluate (distarch/goals.py",),
        "GoalSet.requests": ("requests (distarch/running.py",),
        "GoalSet.act": ("act (distarch/running.py",),
        "MutexAuction.run": ("run (distarch/auction.py",),
        "zenoh publish (put)": ("publish (distarch/runtime/zenoh_transport.py",),
        "event loop select (idle wait)": ("select (selectors.py", "<uvloop>"),
        "waiting.gather": ("gather (distarch/runtime/waiting.py",),
        "Endpoint.on_message": ("on_message (distarch/runtime/endpoint.py",),
    }
    shares: dict[str, float] = {}
    for g, pats in groups.items():
        hit = sum(n for stack, n in stacks if any(p in stack for p in pats))
        shares[g] = hit / total if total else 0.0
    ranked = sorted(selfc.items(), key=lambda kv: -kv[1])[:top]
    return {
        "samples": total,
        "skipped_samples": skipped,
        "groups_inclusive": shares,
        "top_self": [{"frame": f, "share": c / total} for f, c in ranked] if total else [],
    }


def _in_cycles(stack: str) -> bool:
    # asyncio's loop is run_forever; uvloop's is native code under asyncio's Runner.run
    # (a sample that ends there is uvloop itself: its select, its C callbacks).
    if "run_forever" not in stack and "Runner.run (" not in stack:
        return False
    # The host's task: only inside Host.run; other loop callbacks (the transport's
    # drains, select) are the cycle's too.
    return "Host.run (" in stack or "_host_main (" not in stack


_STDLIB = f"python{sys.version_info.major}.{sys.version_info.minor}/"


def _short(frame: str) -> str:
    # "fn (/long/path/site-packages/pkg/mod.py:12)" -> "fn (pkg/mod.py)"
    name, _, loc = frame.partition(" (")
    loc = loc.rstrip(")")
    file = loc.rsplit(":", 1)[0]
    for marker in ("site-packages/", f"{ROOT}/", _STDLIB):
        if marker in file:
            file = file.split(marker, 1)[1]
    return f"{name} ({file})"


if __name__ == "__main__":
    sys.exit(host_main())
