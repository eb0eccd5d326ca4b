"""The live view with real parts: every host an OS process over Zenoh on loopback
(multicast scouting off, free ports), the viewer an OS process of its own, and a
WebSocket client speaking the Foxglove protocol to it.

* ``distarch run --view``: the channels advertised are the record's (topics, schemas,
  encodings), every cycle arrives, in order, and each message is byte for byte the
  one the record holds; the awards are those of a run without a viewer;
* a viewer killed or frozen mid-run (a manual clock, so "mid-run" is a cycle number,
  not a race): the run goes on, and no award differs from a run that never had one.
"""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
from contextlib import AsyncExitStack
from pathlib import Path

import pytest

from distarch.record.channels import CHANNELS, channel_schemas

from .helpers import (
    FoxgloveClient,
    Lines,
    awards,
    port_of,
    record_messages,
    short_run,
    start_cli,
)

pytest.importorskip("foxglove")
pytest.importorskip("websocket")

CYCLES = 60
pytestmark = pytest.mark.timeout(300)


def test_run_view_serves_every_cycle_as_the_record_has_it(tmp_path: Path) -> None:
    dep = short_run(tmp_path, CYCLES)
    viewed, plain = tmp_path / "viewed.mcap", tmp_path / "plain.mcap"
    proc = start_cli("run", str(dep), "--view", "--view-port", "0", "--view-page-port", "0",
                     "--view-wait", "--record", str(viewed))  # fmt: skip
    out = Lines(proc.stdout)
    client = None
    try:
        port = port_of(out.until("view: ws://"))
        client = FoxgloveClient(port)
        # Every channel of a record, with the record's schema names and JSON Schemas.
        schemas = channel_schemas()
        assert set(client.channels) == set(CHANNELS)
        for topic, c in client.channels.items():
            assert (c["schemaName"], c["schema"].encode()) == schemas[topic]
            assert c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema"
        client.subscribe_all()  # the launcher starts the hosts once a client subscribed
        assert proc.wait(timeout=240) == 0, out.done()
        assert client.closed.wait(60)  # the launcher stopped the viewer after the run
    finally:
        if client is not None:
            client.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        out.done()
    # Every cycle, none twice (the clock waited for the viewer's subscriber; a cycle
    # the viewer missed live, on a busy machine, it filled in from the finished
    # record), and those that came live in order.
    assert sorted(client.cycles) == list(range(CYCLES)), "\n".join(out.all)
    filled = int(next(line for line in out.all if "filled in from the record" in line)
                 .split("view: ", 1)[1].split()[0])  # fmt: skip
    live = client.cycles[: CYCLES - filled]
    assert live == sorted(live)
    # The record's channels are those served.
    rec, rec_schemas = record_messages(viewed)
    for topic, (name, encoding, msg_encoding, data) in rec_schemas.items():
        c = client.channels[topic]
        assert (c["schemaName"], c["schemaEncoding"], c["encoding"]) == (
            name,
            encoding,
            msg_encoding,
        )
        assert c["schema"].encode() == data
    # Each message as the record has it, byte for byte (the clock sends what it wrote);
    # /meta and the world are built by the viewer from the file, /end only closes a record.
    got = client.by_topic()
    for topic in CHANNELS:
        if topic in ("/meta", "/end"):
            continue
        assert sorted(got.get(topic, [])) == sorted(rec.get(topic, [])), topic
    assert len(got["/scene/laser"]) == len(got["/tf"]) == CYCLES
    (meta,) = got["/meta"]
    (rec_meta,) = rec["/meta"]
    strip = lambda d: {k: v for k, v in json.loads(d).items() if k != "created"}  # noqa: E731
    assert strip(meta[1]) == strip(rec_meta[1])
    assert "view: a client subscribed" in "\n".join(out.all)
    # The same run without a viewer: the same awards, cycle by cycle.
    proc2 = start_cli("run", str(dep), "--record", str(plain))
    out2 = Lines(proc2.stdout)
    assert proc2.wait(timeout=240) == 0, out2.done()
    out2.done()
    assert awards(viewed) == awards(plain)
    assert len(awards(plain)) == CYCLES


async def _manual_run(
    dep: Path, *, viewer: signal.Signals | None
) -> tuple[list[object], list[int]]:
    """Run ``dep`` with a manual clock (the clock in this process, the other hosts as
    processes); with ``viewer``, a viewer process watches until it gets that signal at
    cycle 20 (SIGKILL: it dies; SIGSTOP: it freezes, its link stays up until the lease
    ends). The awards of every cycle, and the cycles the viewer's client received."""
    from distarch.hosts.view_feed import ViewFeed
    from distarch.runtime.testing import start_deployment

    async with (
        start_deployment(dep, transport="zenoh", processes=True) as run,
        AsyncExitStack() as stack,
    ):
        seen: list[int] = []
        proc = None
        if viewer:
            clock = run.plan.clock
            feed = ViewFeed(run.plan, clock, run.clock.transport)
            run.clock.on_cycle = feed
            proc = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "distarch.cli", "view", str(run.path),
                "--connect", run.endpoints[clock], "--port", "0", "--page-port", "0",
                stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT,
            )  # fmt: skip
            assert proc.stdout is not None
            while b"view: ws://" not in (line := await proc.stdout.readline()):
                assert line, "the viewer ended before its server was up"
            client = await asyncio.to_thread(FoxgloveClient, port_of(line.decode()))
            stack.callback(client.close)
            client.subscribe_all()
            assert await feed.publisher.wait_matched(60), "the viewer never subscribed"
            await run.step(20)
            await asyncio.to_thread(client.wait_cycle, 19)
            proc.send_signal(viewer)
            if viewer is signal.SIGKILL:
                assert await proc.wait() == -signal.SIGKILL
                await asyncio.to_thread(client.closed.wait, 60)
            seen = list(client.cycles)
            await run.step(CYCLES - 20)
            assert feed.publisher.published >= 20
            if viewer is signal.SIGSTOP:
                proc.send_signal(signal.SIGCONT)
                proc.send_signal(signal.SIGKILL)
                await proc.wait()
        else:
            await run.step(CYCLES)
        out = [
            (
                r.cycle,
                {m: (a.winner, [b.activation for b in a.bids]) for m, a in r.auctions.items()},
            )
            for r in run.reports
        ]
    return out, seen


@pytest.mark.asyncio
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "frozen"])
async def test_a_viewer_killed_or_frozen_mid_run_changes_no_award(
    tmp_path: Path, how: signal.Signals
) -> None:
    dep = short_run(tmp_path, CYCLES, name="view-kill")
    viewed, seen = await _manual_run(dep, viewer=how)
    # The viewer saw cycle 19 (it was stopped only then), each cycle once and in order.
    # Not every cycle: on a busy machine the clock never waits for a viewer (its sender
    # thread drops the oldest when behind, and Zenoh drops on the link's low-priority
    # queue, congestion control DROP), and the viewer counts what it missed.
    assert 19 in seen and seen == sorted(set(seen))
    plain, _ = await _manual_run(dep, viewer=None)
    assert len(viewed) == len(plain) == CYCLES
    assert viewed == plain


def test_view_says_so_when_the_deployment_is_not_there(tmp_path: Path) -> None:
    from distarch.runtime.ports import free_tcp_port, loopback_endpoint

    dep = short_run(tmp_path, CYCLES, name="view-none")
    proc = start_cli("view", str(dep), "--connect", loopback_endpoint(free_tcp_port()),
                     "--port", "0", "--page-port", "0", "--timeout", "1")  # fmt: skip
    out = Lines(proc.stdout)
    assert proc.wait(timeout=60) == 1
    text = out.done()
    assert "view: ws://" in text and "not reachable" in text


def test_a_viewer_lowers_the_priority_of_every_thread_it_has() -> None:
    # In a process of its own: a niceness cannot be taken back without privileges.
    code = """
import os, threading
from distarch.view.main import lower_priority
go = threading.Event()
threads = [threading.Thread(target=go.wait, daemon=True) for _ in range(3)]
for t in threads:
    t.start()
want = max(7, os.nice(0))  # never a higher priority than the process had
lower_priority(7)
late = []
nice_of = lambda tid: os.getpriority(os.PRIO_PROCESS, tid)
t = threading.Thread(target=lambda: late.append(nice_of(threading.get_native_id())))
t.start()
t.join()
now = [nice_of(x.native_id) for x in (threading.main_thread(), *threads)]
print(now == [want] * 4, late == [want])
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True"]
