"""The report page, served live by the viewer: ``http://HOST:PORT/`` and its ``/live``.

``distarch report RUN.mcap`` writes a page with the run's cycles inside it. The viewer
serves the same page (:func:`~distarch.record.report.render_page`) with no cycles and
``"live": true``; the page then opens a WebSocket to ``/live`` on the server it came
from and receives JSON messages::

    {"reset": true, "head": {...}, "cycles": [...], "plot": {...}}   # on connecting
    {"head": {...}, "cycles": [...]}                                  # as cycles come
    {"plot": {"svg": ..., "axes": [...], "t": [t0, t1]}}              # every few seconds
    {"head": {...}, "fill": [...]}             # cycles missed live, each in its place
    {"reset": true, "head": {...}}                                    # a new run began

``head`` and each cycle's entry are the report's own
(:class:`~distarch.record.report.ReportModel`), built from the very messages the
record gets, so the live page and the record's page show the same. The activation plot
is the report's matplotlib figure, drawn again in a worker thread at most every
``plot_every`` seconds while cycles come.

A page never holds the viewer: each page has a queue of its own; a page that lets
``max_queued`` messages pile up is closed (code 1013) and can be loaded again. The
server listens on the loopback by default and serves nothing but the page and ``/live``
(read only: what a page sends is ignored).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

from distarch.record.live import Observed
from distarch.record.reader import CycleRecord, RecordBuilder, parse_message
from distarch.record.report import ReportModel, activation_plot, render_page
from distarch.record.schema import TOPICS, MetaRecord

__all__ = ["LivePage"]

log = logging.getLogger(__name__)

_BYE = ""
"""Put in a page's queue: its sender ends (no message is empty)."""
STOP_GRACE = 20.0
"""Seconds a stopping page has for its last plot and queued messages (``distarch run``
gives the whole viewer 60 s to stop: its drain, then this)."""


class LivePage:
    """The live report page of one deployment (see the module's docstring)."""

    def __init__(
        self,
        meta: MetaRecord,
        *,
        host: str = "127.0.0.1",
        port: int = 8766,
        history: int = 3000,
        plot_every: float = 2.0,
        max_queued: int = 256,
        on_connect: Callable[[], None] | None = None,
    ) -> None:
        self.meta = meta
        self.host = host
        self._port = port
        self.history = history
        self.plot_every = plot_every
        self.max_queued = max_queued
        self._on_connect = on_connect
        self.pages = 0
        """Pages that connected to ``/live`` (in all)."""
        self.dropped = 0
        """Messages of a cycle the page could not read (counted, skipped)."""
        self._clients: dict[Any, asyncio.Queue[str]] = {}
        self._closing: set[asyncio.Future[None]] = set()
        self._server: Any = None
        self._plotter: asyncio.Task[None] | None = None
        self._plot: dict[str, Any] | None = None
        self._new = asyncio.Event()
        self._stopping = asyncio.Event()
        self._figure = threading.Lock()
        self._reset()

    def _reset(self) -> None:
        self._builder = RecordBuilder(keep=False)
        self._model = ReportModel(self.meta)
        self._cycles: deque[CycleRecord] = deque(maxlen=self.history)
        self._entries: deque[dict[str, Any]] = deque(maxlen=self.history)
        self._plot = None
        self._count = 0
        """Cycles received in this run."""
        self._plotted = 0
        """Cycles the last plot drew."""
        self._head_sent = 0
        """The model's version whose head the pages have."""

    @property
    def port(self) -> int:
        """The port listened on (the one chosen when 0 was asked for)."""
        if self._server is not None:
            return int(self._server.sockets[0].getsockname()[1])
        return self._port

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    async def start(self) -> None:
        """Listen (raises ``OSError`` when the port cannot be bound)."""
        from websockets.asyncio.server import serve

        self._server = await serve(
            self._serve, self.host, self._port, process_request=self._http, compression=None
        )
        # matplotlib's import and first figure take a second or more on a busy machine:
        # taken now, before any run is watched, not at the first plot.
        await asyncio.to_thread(_warm_matplotlib)
        self._plotter = asyncio.create_task(self._plots())

    async def stop(self, grace: float = STOP_GRACE) -> None:
        """Stop: the plot of every cycle received and what is queued go to the pages
        first (for up to ``grace`` seconds), then each connection is closed cleanly (a
        page keeps what it has). A plot being drawn is finished, not dropped: below
        the hosts' priority on a busy machine, one figure takes seconds."""
        self._stopping.set()
        self._new.set()

        async def last_words() -> None:
            if self._plotter is not None:
                await self._plotter
            if self._clients and self._plotted != self._count:
                await self._plot_now()
            await asyncio.gather(*(q.join() for q in self._clients.values()))

        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(last_words(), grace)
        if self._plotter is not None and not self._plotter.done():
            self._plotter.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._plotter
        for queue in self._clients.values():
            queue.put_nowait(_BYE)
        if self._server is not None:
            self._server.close()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.wait_closed(), 5)

    # -- what the observer hands on ----------------------------------------------------

    def cycle(self, observed: Observed) -> None:
        """File a cycle's messages; the cycle's entry goes to every page."""
        done: CycleRecord | None = None
        for topic, _ns, data in observed.messages:
            if topic not in TOPICS:
                continue  # the scene's channels (Foxglove's schemas): drawn from the rest
            try:
                got = self._builder.add(parse_message(topic, data))
            except ValueError as e:  # pydantic's ValidationError is one
                self.dropped += 1
                if self.dropped == 1:
                    log.warning("live page: a %s message it cannot read (%s)", topic, e)
                continue
            if got is not None:
                done = got
        if done is None:
            return
        self._cycles.append(done)
        self._count += 1
        entry = self._model.add(done, keep=False)
        self._entries.append(entry)
        self._new.set()
        message: dict[str, Any] = {"cycles": [entry]}
        if self._model.version != self._head_sent:  # a behavior or mutex first seen
            self._head_sent = self._model.version
            message["head"] = self._model.head()
        self._broadcast(message)

    def fill(self, missed: list[Observed]) -> None:
        """Cycles that did not come live (taken from the finished record): put in
        their place here, and sent to every page to put in its place there (a page
        keeps the cycles it has, older ones beyond the history too)."""
        by_cycle = {c.cycle: c for c in self._cycles}
        known = set(by_cycle)
        for o in missed:
            done = None
            for topic, _ns, data in o.messages:
                if topic in TOPICS:
                    with contextlib.suppress(ValueError):
                        done = self._builder.add(parse_message(topic, data)) or done
            if done is not None:
                by_cycle.setdefault(done.cycle, done)
        cycles = [by_cycle[n] for n in sorted(by_cycle)][-self.history :]
        count = self._count + len(cycles) - len(self._cycles)
        self._reset()
        self._count = count
        for c in cycles:
            self._cycles.append(c)
            self._entries.append(self._model.add(c, keep=False))
        self._new.set()
        # The head from the whole run in order (colours as the record's page has them).
        filled = [e for e in self._entries if e["cycle"] not in known]
        self._broadcast({"head": self._model.head(), "fill": filled})

    def new_run(self) -> None:
        """The clock's cycles began anew: pages start again from nothing."""
        self._reset()
        self._broadcast({"reset": True, "head": self._model.head()})

    # -- serving -----------------------------------------------------------------------

    def _page(self) -> str:
        data = {**self._model.head(), "live": True, "complete": False, "end": None}
        data["cycles"] = []
        data["plot"] = {"axes": None, "t": None}
        return render_page(data, "", f"distarch live: {self.meta.deployment}")

    def _http(self, connection: Any, request: Any) -> Any:
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        path = request.path.split("?", 1)[0]
        if path == "/live":
            return None  # on to the WebSocket handshake
        if path in ("/", "/index.html"):
            body = self._page().encode()
            headers = Headers(
                [
                    ("Content-Type", "text/html; charset=utf-8"),
                    ("Content-Length", str(len(body))),
                    ("Cache-Control", "no-store"),
                ]
            )
            return Response(200, "OK", headers, body)
        return connection.respond(404, "not found: the page is at /\n")

    async def _serve(self, connection: Any) -> None:
        queue: asyncio.Queue[str] = asyncio.Queue()
        first = {
            "reset": True,
            "head": self._model.head(),
            "cycles": list(self._entries),
        }
        if self._plot is not None:
            first["plot"] = self._plot
        queue.put_nowait(json.dumps(first, separators=(",", ":")))
        self._clients[connection] = queue
        self.pages += 1
        if self._on_connect is not None:
            self._on_connect()
        reader = asyncio.create_task(self._ignore(connection))
        try:
            while True:
                text = await queue.get()
                taken = 1
                # Whatever else has come meanwhile goes in the same message.
                batch = [text] if not queue.empty() else None
                while batch is not None and not queue.empty():
                    batch.append(queue.get_nowait())
                    taken += 1
                if text == _BYE or (batch is not None and _BYE in batch):
                    for _ in range(taken):
                        queue.task_done()
                    if connection not in self._clients:  # let go (not the server's stop)
                        await connection.close(1013, "the page fell behind")
                    return
                try:
                    if batch is not None:
                        merged = _merge([json.loads(t) for t in batch])
                        text = json.dumps(merged, separators=(",", ":"))
                    await connection.send(text)
                finally:
                    for _ in range(taken):
                        queue.task_done()
        except Exception:  # the page went away (closed, reloaded)
            pass
        finally:
            reader.cancel()
            self._clients.pop(connection, None)
            while not queue.empty():  # nobody waits on a queue that is not served
                queue.get_nowait()
                queue.task_done()

    @staticmethod
    async def _ignore(connection: Any) -> None:
        """Read (and drop) what a page sends, so that its close is noticed."""
        with contextlib.suppress(Exception):
            async for _ in connection:
                pass

    def _broadcast(self, message: dict[str, Any]) -> None:
        if not self._clients:
            return
        text = json.dumps(message, separators=(",", ":"))
        for connection, queue in list(self._clients.items()):
            if queue.qsize() >= self.max_queued:
                # A page that does not keep up is let go rather than waited for.
                self._clients.pop(connection, None)
                queue.put_nowait(_BYE)  # its sender ends (were it waiting for a message)
                task = asyncio.ensure_future(connection.close(1013, "the page fell behind"))
                self._closing.add(task)
                task.add_done_callback(self._closing.discard)
                continue
            queue.put_nowait(text)

    async def _plots(self) -> None:
        """The activation plot again, at most every ``plot_every`` s while cycles come."""
        while not self._stopping.is_set():
            await self._new.wait()
            self._new.clear()
            if self._stopping.is_set():
                return  # stop() draws the last one
            await self._plot_now()
            # Pacing (the figure costs the viewer CPU), cut short by stop().
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._stopping.wait(), self.plot_every)

    async def _plot_now(self) -> None:
        count, cycles, head = self._count, tuple(self._cycles), self._model.head()
        try:
            plot = await asyncio.to_thread(self._render, cycles, head)
        except Exception as e:  # a figure that fails is no reason to stop serving
            log.warning("live page: the activation plot failed (%s)", e)
            return
        self._plotted = count
        if plot["axes"] is not None:
            self._plot = plot
            self._broadcast({"plot": plot})

    def _render(self, cycles: tuple[CycleRecord, ...], head: dict[str, Any]) -> dict[str, Any]:
        with self._figure:  # pyplot is not thread-safe: one figure at a time
            return activation_plot(cycles, head["plot_mutex"], head["colours"])


def _warm_matplotlib() -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2, 1))
    ax.plot([0, 1], [0, 1])
    fig.savefig(io.StringIO(), format="svg")
    plt.close(fig)


def _merge(batch: list[dict[str, Any]]) -> dict[str, Any]:
    """Several queued messages as one: cycles appended in order, the last head and plot;
    a reset drops what came before it."""
    out: dict[str, Any] = {}
    for m in batch:
        if m.get("reset"):
            out = {"reset": True}
        if "head" in m:
            out["head"] = m["head"]
        if "cycles" in m:
            out.setdefault("cycles", []).extend(m["cycles"])
        if "fill" in m:
            out.setdefault("fill", []).extend(m["fill"])
        if "plot" in m:
            out["plot"] = m["plot"]
    return out
