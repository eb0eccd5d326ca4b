"""A bare control cycle written directly on zenoh-python: the baseline for distarch.

One coordinator (this process) and N worker processes (default 3) on loopback.
Each cycle: the coordinator publishes a tick; every worker answers with a bid;
once all bids are in, the coordinator sends one award per worker; every worker
acknowledges. With ``all-to-all`` each worker, on its award, also publishes to
every other worker and acknowledges only once it has heard from all of them (the
shape of the mutex hosts' maxima exchange).

Variants (how samples reach the code that reacts to them):

- ``callback``: the logic runs inside Zenoh's callbacks (on Zenoh's threads);
- ``asyncio``: each sample is handed to the event loop with one
  ``call_soon_threadsafe``;
- ``asyncio-batch``: samples go to a deque, one ``call_soon_threadsafe`` per burst;
- ``transport``: the coordinator and workers use distarch's ``ZenohTransport``
  (asyncio, batched): the overhead of distarch's transport layer over the above;
- ``channel``: no Python on Zenoh's threads at all: each subscriber has a Zenoh FIFO
  channel and the process's main thread blocks on the one whose message comes next
  (a lockstep process knows which). The floor of a process that takes its messages
  in Python: one thread wake-up per delivery, no GIL handed between threads, no
  event-loop wake-up.

Prints cycles/s, median and p99 latency of a cycle (tick sent -> last ack), and
writes JSON with ``--out``. The bench starts and stops its worker processes
itself: workers exit when the coordinator's liveliness token goes, and are
killed if they have not exited shortly after. Every wait has a timeout.

    python bench/bare_cycle.py --quick
    python bench/bare_cycle.py --cycles 3000 --workers 3 --out bare.json
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import platform
import statistics
import struct
import subprocess
import sys
import threading
import time
from collections import defaultdict, deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import zenoh

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from distarch.runtime.ports import loopback_endpoint  # noqa: E402

VARIANTS = ("callback", "asyncio", "asyncio-batch", "transport", "channel")
CYCLE_TIMEOUT = 5.0  # seconds; a cycle this slow means something is broken
_U32 = struct.Struct("!I")
# The channel variant's wake-up for a thread blocked on a FIFO channel (which has no
# timeout): published to the process's own subscribers only. Not 4 bytes long, so never
# a cycle number.
_STOP = b"stop!"

Put = Callable[[str, bytes], None]


def _config(listen: list[str], connect: list[str]) -> zenoh.Config:
    c = zenoh.Config()
    for path, value in {
        "mode": "peer",
        "listen/endpoints": listen,
        "connect/endpoints": connect,
        "scouting/multicast/enabled": False,  # gossip (on by default) meshes the workers
        "scouting/delay": 0,
        "transport/link/tx/lease": 1000,
    }.items():
        c.insert_json5(path, json.dumps(value))
    return c


class Keys:
    """Key expressions of one bench run (a unique prefix per run)."""

    def __init__(self, prefix: str) -> None:
        self.p = prefix

    def tick(self) -> str:
        return f"{self.p}/tick"

    def bid(self, i: int | str) -> str:
        return f"{self.p}/bid/{i}"

    def award(self, i: int | str) -> str:
        return f"{self.p}/award/{i}"

    def peer(self, i: int | str) -> str:
        return f"{self.p}/peer/{i}"

    def ack(self, i: int | str) -> str:
        return f"{self.p}/ack/{i}"

    def alive(self, i: int | str) -> str:
        return f"{self.p}/alive/{i}"

    def ready(self, i: int | str) -> str:
        return f"{self.p}/ready/{i}"

    def coord(self) -> str:
        return f"{self.p}/coord"


# --- the cycle's logic, independent of how samples arrive ---------------------


class WorkerLogic:
    """One worker's side of the cycle."""

    def __init__(self, index: int, n: int, a2a: bool, k: Keys, put: Put) -> None:
        self.i, self.n, self.a2a, self.k, self.put = index, n, a2a, k, put
        self.awarded: set[int] = set()
        self.peers: defaultdict[int, int] = defaultdict(int)

    def on_tick(self, payload: bytes) -> None:
        self.put(self.k.bid(self.i), payload)

    def on_award(self, payload: bytes) -> None:
        (c,) = _U32.unpack(payload)
        if not self.a2a:
            self.put(self.k.ack(self.i), payload)
            return
        self.put(self.k.peer(self.i), payload)
        self.awarded.add(c)
        self._check(c, payload)

    def on_peer(self, payload: bytes) -> None:
        (c,) = _U32.unpack(payload)
        self.peers[c] += 1
        self._check(c, payload)

    def _check(self, c: int, payload: bytes) -> None:
        if c in self.awarded and self.peers[c] == self.n - 1:
            self.awarded.discard(c)
            del self.peers[c]
            self.put(self.k.ack(self.i), payload)


class CoordLogic:
    """The coordinator's side: tick, collect bids, award, collect acks."""

    def __init__(self, n: int, cycles: int, k: Keys, put: Put, on_done: Callable[[], None]):
        self.n, self.cycles, self.k, self.put, self.on_done = n, cycles, k, put, on_done
        self.cycle = -1
        self.bids = self.acks = 0
        self.t0 = 0.0
        self.latencies: list[float] = []
        # CPU of all the cycle's processes (this one and the workers), read when the
        # first measured cycle starts and when the last ends (see cpu_of).
        self.probe: Callable[[], float] | None = None
        self.measure_from = 0
        self.cpu_at: list[float] = []

    def start_cycle(self) -> None:
        self.cycle += 1
        if self.probe is not None and self.cycle == self.measure_from:
            self.cpu_at.append(self.probe())
        self.bids = self.acks = 0
        self.t0 = time.perf_counter()
        self.put(self.k.tick(), _U32.pack(self.cycle))

    def on_bid(self, payload: bytes) -> None:
        if _U32.unpack(payload)[0] != self.cycle:
            return
        self.bids += 1
        if self.bids == self.n:
            for i in range(self.n):
                self.put(self.k.award(i), payload)

    def on_ack(self, payload: bytes) -> None:
        if _U32.unpack(payload)[0] != self.cycle:
            return
        self.acks += 1
        if self.acks == self.n:
            self.latencies.append(time.perf_counter() - self.t0)
            if self.cycle + 1 < self.cycles:
                self.start_cycle()
            else:
                if self.probe is not None:
                    self.cpu_at.append(self.probe())
                self.on_done()


# --- bridges: how a Zenoh sample reaches the logic ----------------------------


class LoopBridge:
    """Hands samples to the loop: one call_soon_threadsafe each, or one per burst."""

    def __init__(self, loop: asyncio.AbstractEventLoop, batch: bool) -> None:
        self.loop, self.batch = loop, batch
        self.q: deque[tuple[Callable[[bytes], None], bytes]] = deque()
        self.pending = False

    def callback(self, fn: Callable[[bytes], None]) -> zenoh.handlers.Callback[zenoh.Sample]:
        loop = self.loop

        def one(sample: zenoh.Sample) -> None:
            with contextlib.suppress(RuntimeError):  # loop closed: shutting down
                loop.call_soon_threadsafe(fn, sample.payload.to_bytes())

        def batched(sample: zenoh.Sample) -> None:
            self.q.append((fn, sample.payload.to_bytes()))
            if not self.pending:
                self.pending = True
                with contextlib.suppress(RuntimeError):
                    loop.call_soon_threadsafe(self.drain)

        return zenoh.handlers.Callback(batched if self.batch else one, indirect=False)

    def drain(self) -> None:
        self.pending = False
        q = self.q
        while q:
            fn, payload = q.popleft()
            fn(payload)


def _locked(lock: threading.Lock, fn: Callable[[bytes], None]) -> Callable[[zenoh.Sample], None]:
    # Zenoh may run callbacks of different links on different threads.
    def cb(sample: zenoh.Sample) -> None:
        with lock:
            fn(sample.payload.to_bytes())

    return cb


# --- worker process -------------------------------------------------------------


def _put_fn(session: zenoh.Session) -> Put:
    pubs: dict[str, zenoh.Publisher] = {}

    def put(key: str, payload: bytes) -> None:
        pub = pubs.get(key)
        if pub is None:
            pub = pubs[key] = session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK
            )
        pub.put(payload)

    return put


def _wait_tokens_then_ready(
    session: zenoh.Session, k: Keys, n: int, index: int, on_gone: Callable[[], None]
) -> None:
    """Declare 'ready' once all workers' 'alive' tokens are seen; watch the coordinator."""
    seen: set[str] = set()
    lock = threading.Lock()
    state: dict[str, Any] = {}

    def on_alive(sample: zenoh.Sample) -> None:
        with lock:
            if sample.kind == zenoh.SampleKind.PUT:
                seen.add(str(sample.key_expr))
            if len(seen) == n and "ready" not in state:
                state["ready"] = session.liveliness().declare_token(k.ready(index))

    def on_coord(sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            on_gone()

    lv = session.liveliness()
    state["w1"] = lv.declare_subscriber(
        k.alive("*"), zenoh.handlers.Callback(on_alive, indirect=False), history=True
    )
    state["w2"] = lv.declare_subscriber(
        k.coord(), zenoh.handlers.Callback(on_coord, indirect=False), history=True
    )
    state["alive"] = lv.declare_token(k.alive(index))  # after every data subscriber
    _KEEP.append(state)


_KEEP: list[Any] = []  # keeps Zenoh entities referenced for the worker's life


def worker_main(args: argparse.Namespace) -> None:
    """Entry point of a worker process."""
    k = Keys(args.prefix)
    if args.variant == "transport":
        asyncio.run(_transport_worker(args, k))
        return
    session = zenoh.open(_config([args.listen], [args.coord]))
    gone = threading.Event()
    try:
        remote = zenoh.Locality.REMOTE
        if args.variant == "channel":
            _channel_worker(args, k, session)
        elif args.variant == "callback":
            logic = WorkerLogic(args.index, args.workers, args.a2a, k, _put_fn(session))
            lock = threading.Lock()
            cb = {
                "tick": _locked(lock, logic.on_tick),
                "award": _locked(lock, logic.on_award),
                "peer": _locked(lock, logic.on_peer),
            }
            subs = [
                session.declare_subscriber(
                    k.tick(), zenoh.handlers.Callback(cb["tick"], indirect=False)
                ),
                session.declare_subscriber(
                    k.award(args.index), zenoh.handlers.Callback(cb["award"], indirect=False)
                ),
                session.declare_subscriber(
                    k.peer("*"),
                    zenoh.handlers.Callback(cb["peer"], indirect=False),
                    allowed_origin=remote,
                ),
            ]
            _KEEP.append(subs)
            _wait_tokens_then_ready(session, k, args.workers, args.index, gone.set)
            gone.wait(args.max_life)
        else:
            asyncio.run(_async_worker(args, k, session))
    finally:
        session.close()


def _wake(session: zenoh.Session, keys: list[str]) -> None:
    """Wake this process's threads blocked on the channels of *keys* (channel variant)."""
    for key in keys:
        session.put(key, _STOP, allowed_destination=zenoh.Locality.SESSION_LOCAL)


def _channel_worker(args: argparse.Namespace, k: Keys, session: zenoh.Session) -> None:
    fifo = zenoh.handlers.FifoChannel
    tick = session.declare_subscriber(k.tick(), fifo(64))
    award = session.declare_subscriber(k.award(args.index), fifo(64))
    peer = session.declare_subscriber(k.peer("*"), fifo(64), allowed_origin=zenoh.Locality.REMOTE)
    put = _put_fn(session)
    mine = [k.tick(), k.award(args.index)]
    # The coordinator gone (it closed, or died) or the worker's time up: stop the loop.
    _wait_tokens_then_ready(session, k, args.workers, args.index, lambda: _wake(session, mine))
    timer = threading.Timer(args.max_life, _wake, (session, mine))
    timer.daemon = True
    timer.start()
    while True:
        payload = tick.recv().payload.to_bytes()
        if payload == _STOP:
            break
        put(k.bid(args.index), payload)
        payload = award.recv().payload.to_bytes()
        if payload == _STOP:
            break
        if args.a2a:
            put(k.peer(args.index), payload)
            for _ in range(args.workers - 1):
                peer.recv()
        put(k.ack(args.index), payload)
    timer.cancel()
    for sub in (tick, award, peer):
        sub.undeclare()


async def _async_worker(args: argparse.Namespace, k: Keys, session: zenoh.Session) -> None:
    loop = asyncio.get_running_loop()
    bridge = LoopBridge(loop, batch=args.variant == "asyncio-batch")
    logic = WorkerLogic(args.index, args.workers, args.a2a, k, _put_fn(session))
    gone = asyncio.Event()
    subs = [
        session.declare_subscriber(k.tick(), bridge.callback(logic.on_tick)),
        session.declare_subscriber(k.award(args.index), bridge.callback(logic.on_award)),
        session.declare_subscriber(
            k.peer("*"), bridge.callback(logic.on_peer), allowed_origin=zenoh.Locality.REMOTE
        ),
    ]
    _KEEP.append(subs)

    def on_gone() -> None:
        loop.call_soon_threadsafe(gone.set)

    _wait_tokens_then_ready(session, k, args.workers, args.index, on_gone)
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(gone.wait(), args.max_life)


async def _transport_worker(args: argparse.Namespace, k: Keys) -> None:
    from distarch.runtime.zenoh_transport import ZenohSettings, ZenohTransport

    t = ZenohTransport(ZenohSettings(listen=(args.listen,), connect=(args.coord,)), name="w")
    await t.start()
    try:
        logic = WorkerLogic(args.index, args.workers, args.a2a, k, t.publish)
        me = k.peer(args.index)
        t.subscribe(k.tick(), lambda key, p: logic.on_tick(p))
        t.subscribe(k.award(args.index), lambda key, p: logic.on_award(p))

        # The transport delivers own publications (as Zenoh does): skip ours.
        def on_peer(key: str, payload: bytes) -> None:
            if key != me:
                logic.on_peer(payload)

        t.subscribe(k.peer("*"), on_peer)
        gone = asyncio.Event()
        seen: set[str] = set()
        ready: list[Any] = []

        def on_alive(key: str, alive: bool) -> None:
            if alive:
                seen.add(key)
            if len(seen) == args.workers and not ready:
                ready.append(t.declare_token(k.ready(args.index)))

        t.watch_liveliness(k.alive("*"), on_alive)

        def on_coord(key: str, alive: bool) -> None:
            if not alive:
                gone.set()

        t.watch_liveliness(k.coord(), on_coord)
        t.declare_token(k.alive(args.index))
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(gone.wait(), args.max_life)
    finally:
        await t.close()


# --- coordinator ------------------------------------------------------------------


@dataclass
class Result:
    """One variant's figures."""

    variant: str
    all_to_all: bool
    workers: int
    cycles: int
    cycles_per_s: float
    median_us: float
    p99_us: float
    setup_s: float
    cpu_us_per_cycle_total: float | None = None
    """CPU (user + system, all threads) of the coordinator and every worker per
    measured cycle, as the runtime's figure of the same name."""
    error: str | None = None


def _cpu_s(pid: int) -> float:
    """CPU seconds (user + system, all threads) of process ``pid`` so far (Linux)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_of(logic: CoordLogic, procs: list[subprocess.Popen[bytes]], warmup: int) -> None:
    """Have ``logic`` read the CPU of this process and ``procs`` over its measured
    cycles (nothing where /proc is not there)."""
    if not os.path.exists(f"/proc/{os.getpid()}/stat"):
        return
    pids = [os.getpid()]

    def probe() -> float:
        return sum(_cpu_s(p) for p in [*pids, *(q.pid for q in procs)])

    logic.probe = probe
    logic.measure_from = warmup


def _with_cpu(res: Result, logic: CoordLogic) -> Result:
    if len(logic.cpu_at) == 2 and res.cycles:
        res.cpu_us_per_cycle_total = (logic.cpu_at[1] - logic.cpu_at[0]) / res.cycles * 1e6
    return res


def _spawn_workers(
    variant: str, n: int, a2a: bool, prefix: str, coord_ep: str
) -> list[subprocess.Popen[bytes]]:
    procs = []
    for i in range(n):
        cmd = [
            sys.executable,
            str(Path(__file__).resolve()),
            "--role",
            "worker",
            "--variant",
            variant,
            "--index",
            str(i),
            "--workers",
            str(n),
            "--prefix",
            prefix,
            "--coord",
            coord_ep,
            "--listen",
            loopback_endpoint(),
        ]
        if a2a:
            cmd.append("--a2a")
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        procs.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL, env=env))
    return procs


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    deadline = time.monotonic() + 3.0
    for p in procs:
        try:
            p.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _summary(
    variant: str, a2a: bool, n: int, lat: list[float], total: float, setup: float
) -> Result:
    lat = sorted(lat)
    return Result(
        variant=variant,
        all_to_all=a2a,
        workers=n,
        cycles=len(lat),
        cycles_per_s=len(lat) / total if total > 0 else 0.0,
        median_us=statistics.median(lat) * 1e6,
        p99_us=lat[min(len(lat) - 1, int(len(lat) * 0.99))] * 1e6,
        setup_s=setup,
    )


def run_variant(variant: str, n: int, a2a: bool, cycles: int, warmup: int) -> Result:
    """Start N workers, run *warmup* + *cycles* cycles, stop everything."""
    prefix = f"bench/{os.getpid()}/{time.monotonic_ns()}"
    k = Keys(prefix)
    ep = loopback_endpoint()
    t_setup = time.perf_counter()
    if variant == "transport":
        return asyncio.run(_transport_coord(k, ep, n, a2a, cycles, warmup, t_setup))
    session = zenoh.open(_config([ep], []))
    procs: list[subprocess.Popen[bytes]] = []
    try:
        coord_token = session.liveliness().declare_token(k.coord())
        ready: set[str] = set()
        all_ready = threading.Event()

        def on_ready(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                ready.add(str(sample.key_expr))
                if len(ready) == n:
                    all_ready.set()

        watch = session.liveliness().declare_subscriber(
            k.ready("*"), zenoh.handlers.Callback(on_ready, indirect=False), history=True
        )
        if variant == "callback":
            res = _callback_coord(session, k, n, a2a, cycles, warmup, t_setup, procs, all_ready, ep)
        elif variant == "channel":
            res = _channel_coord(session, k, n, a2a, cycles, warmup, t_setup, procs, all_ready, ep)
        else:
            res = asyncio.run(
                _async_coord(
                    session, k, n, a2a, cycles, warmup, t_setup, procs, all_ready, ep, variant
                )
            )
        watch.undeclare()
        coord_token.undeclare()
        return res
    finally:
        session.close()  # workers see the coordinator's token go and exit
        _stop(procs)


def _callback_coord(
    session: zenoh.Session,
    k: Keys,
    n: int,
    a2a: bool,
    cycles: int,
    warmup: int,
    t_setup: float,
    procs: list[subprocess.Popen[bytes]],
    all_ready: threading.Event,
    ep: str,
) -> Result:
    done = threading.Event()
    logic = CoordLogic(n, warmup + cycles, k, _put_fn(session), done.set)
    lock = threading.Lock()
    subs = [
        session.declare_subscriber(
            k.bid("*"), zenoh.handlers.Callback(_locked(lock, logic.on_bid), indirect=False)
        ),
        session.declare_subscriber(
            k.ack("*"), zenoh.handlers.Callback(_locked(lock, logic.on_ack), indirect=False)
        ),
    ]
    procs.extend(_spawn_workers("callback", n, a2a, k.p, ep))
    cpu_of(logic, procs, warmup)
    if not all_ready.wait(10.0):
        raise TimeoutError("workers not ready within 10 s")
    setup = time.perf_counter() - t_setup
    t0 = time.perf_counter()
    with lock:
        logic.start_cycle()
    # Bounded wait: give up if a whole CYCLE_TIMEOUT passes without progress.
    last = -1
    while not done.wait(CYCLE_TIMEOUT):
        if logic.cycle == last:
            raise TimeoutError(f"stuck at cycle {logic.cycle}")
        last = logic.cycle
    total = time.perf_counter() - t0
    for s in subs:
        s.undeclare()
    return _with_cpu(_measured("callback", a2a, n, logic.latencies, warmup, total, setup), logic)


def _channel_coord(
    session: zenoh.Session,
    k: Keys,
    n: int,
    a2a: bool,
    cycles: int,
    warmup: int,
    t_setup: float,
    procs: list[subprocess.Popen[bytes]],
    all_ready: threading.Event,
    ep: str,
) -> Result:
    fifo = zenoh.handlers.FifoChannel
    bids = session.declare_subscriber(k.bid("*"), fifo(64))
    acks = session.declare_subscriber(k.ack("*"), fifo(64))
    done = threading.Event()
    logic = CoordLogic(n, warmup + cycles, k, _put_fn(session), done.set)
    procs.extend(_spawn_workers("channel", n, a2a, k.p, ep))
    cpu_of(logic, procs, warmup)
    if not all_ready.wait(10.0):
        raise TimeoutError("workers not ready within 10 s")

    # A watchdog: no progress for CYCLE_TIMEOUT wakes the main thread, which gives up.
    def watch() -> None:
        last = -2
        while not done.wait(CYCLE_TIMEOUT):
            if logic.cycle == last:
                _wake(session, [k.bid("stuck"), k.ack("stuck")])
                return
            last = logic.cycle

    def take(
        sub: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]], on: Callable[[bytes], None]
    ) -> None:
        payload = sub.recv().payload.to_bytes()
        if payload == _STOP:
            raise TimeoutError(f"stuck at cycle {logic.cycle}")
        on(payload)

    watchdog = threading.Thread(target=watch, daemon=True)
    watchdog.start()
    setup = time.perf_counter() - t_setup
    t0 = time.perf_counter()
    try:
        logic.start_cycle()
        while not done.is_set():
            c = logic.cycle
            while logic.bids < n:  # the n-th bid sends the awards
                take(bids, logic.on_bid)
            while logic.cycle == c and not done.is_set():  # the n-th ack ticks the next
                take(acks, logic.on_ack)
    finally:
        done.set()
        watchdog.join()
        bids.undeclare()
        acks.undeclare()
    total = time.perf_counter() - t0
    return _with_cpu(_measured("channel", a2a, n, logic.latencies, warmup, total, setup), logic)


def _measured(
    variant: str, a2a: bool, n: int, lat: list[float], warmup: int, total: float, setup: float
) -> Result:
    measured = lat[warmup:]
    # Throughput over the measured cycles only: subtract the warm-up's share.
    total_measured = total - sum(lat[:warmup])
    return _summary(variant, a2a, n, measured, total_measured, setup)


async def _wait_cycles(done: asyncio.Future[None], logic: CoordLogic) -> None:
    last = -1
    while True:
        try:
            await asyncio.wait_for(asyncio.shield(done), CYCLE_TIMEOUT)
            return
        except TimeoutError:
            if logic.cycle == last:
                raise TimeoutError(f"stuck at cycle {logic.cycle}") from None
            last = logic.cycle


async def _async_coord(
    session: zenoh.Session,
    k: Keys,
    n: int,
    a2a: bool,
    cycles: int,
    warmup: int,
    t_setup: float,
    procs: list[subprocess.Popen[bytes]],
    all_ready: threading.Event,
    ep: str,
    variant: str,
) -> Result:
    loop = asyncio.get_running_loop()
    bridge = LoopBridge(loop, batch=variant == "asyncio-batch")
    done: asyncio.Future[None] = loop.create_future()
    logic = CoordLogic(n, warmup + cycles, k, _put_fn(session), lambda: done.set_result(None))
    subs = [
        session.declare_subscriber(k.bid("*"), bridge.callback(logic.on_bid)),
        session.declare_subscriber(k.ack("*"), bridge.callback(logic.on_ack)),
    ]
    procs.extend(_spawn_workers(variant, n, a2a, k.p, ep))
    cpu_of(logic, procs, warmup)
    if not await asyncio.to_thread(all_ready.wait, 10.0):
        raise TimeoutError("workers not ready within 10 s")
    setup = time.perf_counter() - t_setup
    t0 = time.perf_counter()
    logic.start_cycle()
    await _wait_cycles(done, logic)
    total = time.perf_counter() - t0
    for s in subs:
        s.undeclare()
    return _with_cpu(_measured(variant, a2a, n, logic.latencies, warmup, total, setup), logic)


async def _transport_coord(
    k: Keys, ep: str, n: int, a2a: bool, cycles: int, warmup: int, t_setup: float
) -> Result:
    from distarch.runtime.transport import wait_for_tokens
    from distarch.runtime.zenoh_transport import ZenohSettings, ZenohTransport

    t = ZenohTransport(ZenohSettings(listen=(ep,)), name="coord")
    await t.start()
    procs: list[subprocess.Popen[bytes]] = []
    try:
        loop = asyncio.get_running_loop()
        done: asyncio.Future[None] = loop.create_future()
        logic = CoordLogic(n, warmup + cycles, k, t.publish, lambda: done.set_result(None))
        t.subscribe(k.bid("*"), lambda key, p: logic.on_bid(p))
        t.subscribe(k.ack("*"), lambda key, p: logic.on_ack(p))
        t.declare_token(k.coord())
        procs.extend(_spawn_workers("transport", n, a2a, k.p, ep))
        cpu_of(logic, procs, warmup)
        await wait_for_tokens(t, k.ready("*"), [k.ready(i) for i in range(n)], 10.0)
        setup = time.perf_counter() - t_setup
        t0 = time.perf_counter()
        logic.start_cycle()
        await _wait_cycles(done, logic)
        total = time.perf_counter() - t0
        res = _measured("transport", a2a, n, logic.latencies, warmup, total, setup)
        return _with_cpu(res, logic)
    finally:
        await t.close()
        await asyncio.to_thread(_stop, procs)


def main() -> None:
    """Parse arguments; run as coordinator (default) or as a worker."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--role", choices=["coordinator", "worker"], default="coordinator")
    p.add_argument("--workers", type=int, default=3)
    p.add_argument("--cycles", type=int, default=2000)
    p.add_argument("--warmup", type=int, default=100)
    p.add_argument("--quick", action="store_true", help="300 cycles, 30 warm-up")
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--all-to-all", choices=["both", "on", "off"], default="both")
    p.add_argument("--out", type=Path)
    # worker-only
    p.add_argument("--variant", choices=VARIANTS)
    p.add_argument("--index", type=int)
    p.add_argument("--prefix")
    p.add_argument("--coord")
    p.add_argument("--listen")
    p.add_argument("--a2a", action="store_true")
    p.add_argument("--max-life", type=float, default=120.0)
    args = p.parse_args()
    if args.role == "worker":
        worker_main(args)
        return
    if args.quick:
        args.cycles, args.warmup = 300, 30
    variants = [v for v in args.variants.split(",") if v]
    for v in variants:
        if v not in VARIANTS:
            p.error(f"unknown variant {v!r}; choose among {', '.join(VARIANTS)}")
    a2a_opts = {"both": [False, True], "on": [True], "off": [False]}[args.all_to_all]
    results: list[Result] = []
    print(
        f"{'variant':15} {'a2a':>4} {'cycles/s':>9} {'median us':>10} {'p99 us':>8} {'setup s':>8}"
    )
    for a2a in a2a_opts:
        for v in variants:
            try:
                r = run_variant(v, args.workers, a2a, args.cycles, args.warmup)
            except TimeoutError as e:
                r = Result(v, a2a, args.workers, 0, 0.0, 0.0, 0.0, 0.0, error=str(e))
            results.append(r)
            if r.error:
                print(f"{v:15} {a2a!s:>4} ERROR {r.error}")
            else:
                print(
                    f"{v:15} {a2a!s:>4} {r.cycles_per_s:9.0f} {r.median_us:10.0f} "
                    f"{r.p99_us:8.0f} {r.setup_s:8.3f}"
                )
    if args.out:
        doc = {
            "bench": "bare_cycle",
            "zenoh": getattr(zenoh, "__version__", "?"),
            "python": platform.python_version(),
            "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
            "workers": args.workers,
            "cycles": args.cycles,
            "warmup": args.warmup,
            "results": [asdict(r) for r in results],
        }
        args.out.write_text(json.dumps(doc, indent=2) + "\n")
    if any(r.error for r in results):
        sys.exit(1)


if __name__ == "__main__":
    main()
