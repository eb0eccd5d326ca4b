"""The live page's server on its own (no processes, no Zenoh): a recorded run's cycles
handed to it as a viewer receives them, read back by a WebSocket client and compared
with the entries ``distarch report`` builds from the same record."""

from __future__ import annotations

import asyncio
import json
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import pytest

from distarch.behaviors import visit_target_goal
from distarch.record.live import observed_in_record
from distarch.record.reader import read_record
from distarch.record.report import report_data
from sim.loop import run_in_process
from sim.world import World

from ..record.helpers import WORLDS, record_sim_run

websockets = pytest.importorskip("websockets")
from distarch.view.page import LivePage, _merge  # noqa: E402  (needs websockets)


@pytest.fixture(scope="module")
def record(tmp_path_factory: pytest.TempPathFactory) -> Path:
    world = WORLDS / "two-targets.yaml"
    goals = [visit_target_goal("red", 8.5, 2.0), visit_target_goal("blue", 5.0, 6.0)]
    run = run_in_process(World.from_file(world), goals, max_cycles=120)
    path = tmp_path_factory.mktemp("page") / "run.mcap"
    record_sim_run(path, run, world, "page-a")
    return path


def _get(url: str) -> str:
    with urllib.request.urlopen(url, timeout=30) as r:
        return str(r.read().decode())


async def _until(ws: Any, count: int, got: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Messages until ``got`` holds ``count`` cycles; the messages."""
    seen = []
    async with asyncio.timeout(60):
        while len(got) < count:
            m = json.loads(await ws.recv())
            seen.append(m)
            if m.get("reset"):
                got.clear()
            got.extend(m.get("cycles", []))
            if m.get("fill"):  # each in its place, as the page puts them
                got.extend(m["fill"])
                got.sort(key=lambda c: c["cycle"])
    return seen


@pytest.mark.asyncio
async def test_a_page_gets_the_run_so_far_then_each_cycle(record: Path) -> None:
    from websockets.asyncio.client import connect

    rec = read_record(record)
    want = report_data(rec)
    cycles = observed_in_record(record, "sim")
    assert [o.cycle for o in cycles] == [c.cycle for c in rec.cycles]
    page = LivePage(rec.meta, port=0, plot_every=0.01)
    await page.start()
    try:
        half = len(cycles) // 2
        for o in cycles[:half]:
            page.cycle(o)
        async with connect(f"ws://127.0.0.1:{page.port}/live") as ws:
            first = json.loads(await ws.recv())
            assert first["reset"] is True
            assert first["cycles"] == want["cycles"][:half]
            got = list(first["cycles"])
            for o in cycles[half:]:
                page.cycle(o)
            seen = await _until(ws, len(cycles), got)
            assert got == want["cycles"]
            # The head goes when it changes (a behavior first seen): the last one sent.
            head = [m["head"] for m in [first, *seen] if "head" in m][-1]
            assert head["mutexes"] == want["mutexes"] and head["colours"] == want["colours"]
            # A new run: the page starts again from nothing.
            page.new_run()
            async with asyncio.timeout(60):
                while not (m := json.loads(await ws.recv())).get("reset"):
                    pass
            assert m.get("cycles", []) == [] and m["head"]["deployment"] == rec.deployment
        # The page itself, and nothing else.
        html = await asyncio.to_thread(_get, page.url)
        assert '"live":true' in html and "@DATA@" not in html
        with pytest.raises(urllib.error.HTTPError) as e:
            await asyncio.to_thread(_get, page.url + "etc")
        e.value.close()
        assert e.value.code == 404
        assert page.pages == 1
    finally:
        await page.stop()


@pytest.mark.asyncio
async def test_cycles_filled_in_take_their_place(record: Path) -> None:
    from websockets.asyncio.client import connect

    rec = read_record(record)
    want = report_data(rec)
    cycles = observed_in_record(record, "sim")
    missed = cycles[10:25] + cycles[-5:]
    page = LivePage(rec.meta, port=0)
    await page.start()
    try:
        async with connect(f"ws://127.0.0.1:{page.port}/live") as ws:
            got: list[dict[str, Any]] = []
            await _until(ws, 0, got)
            for o in cycles:
                if o not in missed:
                    page.cycle(o)
            await _until(ws, len(cycles) - len(missed), got)
            page.fill(missed)
            seen = await _until(ws, len(cycles), got)
            assert got == want["cycles"]
            # Only the missed cycles went (not the whole run again), with the head.
            filled = [c for m in seen for c in m.get("fill", [])]
            assert [c["cycle"] for c in filled] == [o.cycle for o in missed]
            assert seen[-1]["head"]["colours"] == want["colours"]
    finally:
        await page.stop()


@pytest.mark.asyncio
async def test_a_page_that_does_not_read_is_let_go(record: Path) -> None:
    """Its queue fills (it reads nothing): it is closed, and the server goes on."""
    from websockets.asyncio.client import connect

    rec = read_record(record)
    cycles = observed_in_record(record, "sim")
    page = LivePage(rec.meta, port=0, max_queued=3)
    await page.start()
    try:
        async with connect(f"ws://127.0.0.1:{page.port}/live", max_size=None) as ws:
            # Hold the first message's send: the page is "busy" while cycles pile up.
            for o in cycles:
                page.cycle(o)
            async with asyncio.timeout(60):
                with pytest.raises(websockets.ConnectionClosed) as e:
                    while True:
                        await ws.recv()
            assert e.value.rcvd is not None and e.value.rcvd.code == 1013
        assert page._clients == {}
    finally:
        await page.stop()


def test_queued_messages_merge_in_order() -> None:
    a, b, c = {"cycle": 1}, {"cycle": 2}, {"cycle": 3}
    merged = _merge([{"head": 1, "cycles": [a]}, {"plot": "p"}, {"head": 2, "cycles": [b]}])
    assert merged == {"head": 2, "cycles": [a, b], "plot": "p"}
    # A reset drops what came before it.
    merged = _merge([{"cycles": [a]}, {"reset": True, "head": 3}, {"cycles": [c]}])
    assert merged == {"reset": True, "head": 3, "cycles": [c]}


@pytest.mark.asyncio
async def test_messages_it_cannot_read_are_counted_and_skipped(record: Path) -> None:
    """A cycle whose messages are junk (not JSON, the wrong shape, an auction that does
    not add up) is no crash: each such message is counted and left out, and the cycles
    that read go on as the record's page has them."""
    import dataclasses

    rec = read_record(record)
    want = report_data(rec)
    cycles = observed_in_record(record, "sim")
    page = LivePage(rec.meta, port=0)
    await page.start()
    try:
        first, bad, *rest = cycles
        page.cycle(first)
        junk = [
            (topic, ns, b"\xff not json" if i % 3 == 0 else b'{"cycle": "x"}' if i % 3 == 1
             else data.replace(b'"activation"', b'"activation_"'))
            for i, (topic, ns, data) in enumerate(bad.messages)
        ]  # fmt: skip
        page.cycle(dataclasses.replace(bad, messages=tuple(junk)))
        assert page.dropped > 0
        for o in rest:
            page.cycle(o)
        assert page._builder._pending == {}  # the unfinished cycle is not kept
        got = [e["cycle"] for e in page._entries]
        assert got[0] == first.cycle and got[-1] == cycles[-1].cycle
        kept = {e["cycle"]: e for e in page._entries}
        for e in want["cycles"]:
            if e["cycle"] != bad.cycle:
                assert kept[e["cycle"]] == e
    finally:
        await page.stop()
