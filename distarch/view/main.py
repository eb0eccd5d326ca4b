"""``distarch view DEPLOYMENT``: watch a running deployment in Foxglove or Lichtblick.

The process, in order: it starts the Foxglove WebSocket server and prints its address
(``view: ws://HOST:PORT``), sends the run's opening (``/meta`` and the world, built
from the deployment file as the record builds them), opens a Zenoh client session to
the deployment (waiting up to ``timeout`` seconds for it to listen), subscribes to the
clock's ``observe`` key and serves every cycle it receives, until SIGINT or SIGTERM.

Lines it prints, for people and for ``distarch run --view`` (which reads them):

* ``view: ws://HOST:PORT ...``: the server is up;
* ``view: page http://HOST:PORT/``: the live report page is served (unless ``--no-page``);
* ``view: a client subscribed``: the first subscription of a client, or the first page
  that connected (once);
* ``view: observing DEPLOYMENT (clock HOST) ...``: the Zenoh subscriber is declared;
* ``view: new run``: the clock's cycles began anew (the run was started again).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import datetime as _dt
import json
import os
import signal
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from distarch.record.channels import RecordChannels
from distarch.record.live import Observed, ObservedError, observed_in_record
from distarch.record.schema import MetaRecord
from distarch.record.writer import meta_from_plan
from distarch.runtime import signing
from distarch.runtime.operator import (
    OperatorCredentials,
    OperatorError,
    endpoints_file,
    find_endpoints,
    operator_settings,
)
from distarch.runtime.transport import TransportError
from distarch.runtime.trust import trust_of

from .observer import Observer
from .page import STOP_GRACE, LivePage
from .server import FoxgloveView

if TYPE_CHECKING:
    from distarch.runtime.deployment import Plan
    from distarch.runtime.zenoh_transport import ZenohSettings

__all__ = ["main", "run_view", "viewer_endpoints", "viewer_settings"]

DEFAULT_PORT = 8765
"""Foxglove's usual WebSocket port."""
DEFAULT_PAGE_PORT = 8766
"""The live report page's port (:mod:`.page`)."""
QUICK_STOP = 4.0
"""Seconds the page has to stop on a person's Ctrl-C."""
DRAIN_QUIET = 1.5
"""Seconds without a cycle after which a stopped viewer's drain ends."""
DRAIN_LIMIT = 20.0
"""The longest drain of a viewer stopped by SIGTERM (``distarch run`` gives it 60 s in
all: this, the fill-in from the record and the page's last plot)."""


def _say(text: str) -> None:
    print(f"view: {text}", flush=True)


def viewer_endpoints(
    plan: Plan, connect: Sequence[str] | None, endpoints: Mapping[str, str] | None = None
) -> tuple[str, ...]:
    """Where the viewer connects: ``connect`` if given; else the clock's endpoint
    (``endpoints``: host -> endpoint, from ``distarch run``, or the file ``distarch run``
    leaves for this deployment); else every endpoint known (:func:`find_endpoints`)."""
    if connect:
        return tuple(connect)
    known = dict(endpoints or {})
    if not known:
        path = endpoints_file(plan.name)
        try:
            data = json.loads(path.read_text()) if path.exists() else {}
        except (OSError, ValueError):
            data = {}
        if isinstance(data, dict):
            known = {str(k): str(v) for k, v in data.items()}
    if plan.clock in known:
        return (known[plan.clock],)
    if known:
        return tuple(known.values())
    return tuple(find_endpoints(plan))


def viewer_settings(
    plan: Plan,
    endpoints: tuple[str, ...],
    *,
    name: str | None = None,
    credentials: OperatorCredentials | None = None,
    timeout: float = 30.0,
) -> ZenohSettings:
    """The viewer's Zenoh session: a client of ``endpoints`` (over TLS with its own
    certificate when the deployment is secured: ``name`` is one of the file's
    ``observers``), trying again every 20-200 ms for ``timeout`` seconds, so that a
    viewer started before the deployment links to it as soon as it listens."""
    sec = plan.spec.zenoh.security
    if sec is not None and name not in sec.observers:
        listed = ", ".join(sec.observers) or "none"
        if name is None:
            raise OperatorError(
                f"this deployment is secured: give the viewer's name (--as NAME; the"
                f" file's observers: {listed})"
            )
        raise OperatorError(
            f"viewer {name!r} is not listed in the deployment's observers ({listed}):"
            " its subscription would be refused"
        )
    settings = operator_settings(
        plan, name or "viewer", endpoints, credentials or OperatorCredentials(), timeout
    )
    return dataclasses.replace(settings, connect_retry_ms=(20, 200))


def _verifier(plan: Plan) -> signing.Verifier | None:
    """The clock's public key, when the deployment signs its messages."""
    trust = trust_of(plan)
    if trust is None:
        return None
    clock = plan.clock
    key = signing.load_public_key(trust.path(trust.public_key, clock), clock, trust.root_ca)
    return signing.Verifier({clock: key})


async def run_view(
    plan: Plan,
    *,
    connect: Sequence[str] | None = None,
    endpoints: Mapping[str, str] | None = None,
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    page_port: int | None = DEFAULT_PAGE_PORT,
    history: int = 3000,
    timeout: float = 30.0,
    name: str | None = None,
    credentials: OperatorCredentials | None = None,
    stop: asyncio.Event | None = None,
    drain: Callable[[], float] | None = None,
    complete_from: str | Path | None = None,
    nice: int = 0,
) -> int:
    """Serve the deployment's live view (and, unless ``page_port`` is ``None``, the live
    report page) until ``stop`` is set (or the task is cancelled); the exit code.

    ``drain``, called once stopped: the seconds to go on taking the cycles still on
    their way (0: none) before closing; then, with ``complete_from`` (the run's record,
    finished by then: ``distarch run --view`` stops the viewer once every host has
    exited), the cycles missed live are filled in from it. ``nice``: the niceness every
    thread of the process takes once the viewer observes (after its start-up, which on
    a busy machine would otherwise wait behind every other process: see
    :func:`lower_priority`)."""
    from distarch.runtime.zenoh_transport import ZenohTransport

    reach = viewer_endpoints(plan, connect, endpoints)
    settings = viewer_settings(plan, reach, name=name, credentials=credentials, timeout=timeout)
    verifier = _verifier(plan)
    said = threading.Event()

    def subscribed(topic: str) -> None:
        if not said.is_set():
            said.set()
            _say("a client subscribed")

    view = FoxgloveView(host=host, port=port, history=history, on_subscribe=subscribed)
    page: LivePage | None = None
    try:
        from .layout import LAYOUT_FILE

        _say(
            f"ws://{host}:{view.port} (Foxglove or Lichtblick: open a Foxglove WebSocket"
            f" connection; a layout: {LAYOUT_FILE}, or `distarch view FILE --layout OUT`)"
        )
        created = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        meta = MetaRecord(deployment=plan.name, created=created, **meta_from_plan(plan))
        view.opening(RecordChannels(meta).opening())
        if page_port is not None:
            page = LivePage(
                meta, host=host, port=page_port, history=history,
                on_connect=lambda: subscribed("page"),
            )  # fmt: skip
            try:
                await page.start()
            except OSError as e:
                print(
                    f"distarch view: cannot serve the page at {host}:{page_port} ({e.strerror});"
                    " give --page-port (0: a free one) or --no-page",
                    file=sys.stderr,
                    flush=True,
                )
                page = None
                return 1
            _say(f"page {page.url} (the report page, live)")

        seen: set[int] = set()

        def on_cycle(o: Observed) -> None:
            seen.add(o.cycle)
            view.cycle(o.t, o.messages)
            if page is not None:
                page.cycle(o)

        def on_new_run() -> None:
            _say("new run")
            seen.clear()
            view.new_run()
            if page is not None:
                page.new_run()

        transport = ZenohTransport(settings, name="viewer")
        try:
            await transport.start()
        except (TransportError, TimeoutError) as e:
            print(
                f"distarch view: deployment {plan.name!r} not reachable at {', '.join(reach)}: {e}",
                file=sys.stderr,
                flush=True,
            )
            return 1
        try:
            observer = Observer(
                transport, plan.name, plan.clock, on_cycle, verifier=verifier,
                on_new_run=on_new_run,
            )  # fmt: skip
            _say(f"observing {plan.name} (clock {plan.clock}) at {', '.join(settings.connect)}")
            if nice:
                lower_priority(nice)
            try:
                await (stop or asyncio.Event()).wait()
                if drain is not None and (seconds := drain()) > 0:
                    # Stopped at the end of a run (distarch run's SIGTERM): below the
                    # hosts' priority, the viewer may be cycles behind; what the clock
                    # sent is still on its way. Taken until none has come for a while.
                    await observer.quiet(DRAIN_QUIET, limit=seconds)
            finally:
                observer.close()
                st = observer.statistics
                pages = "" if page is None else f", {page.pages} pages"
                _say(
                    f"{st.cycles} cycles received, {st.missed} missed, {st.refused} refused,"
                    f" {view.subscriptions} subscriptions{pages}"
                )
        finally:
            await transport.close()
        if complete_from is not None and drain is not None and drain() > 0:
            _fill_in(complete_from, plan.clock, seen, view, page)
    finally:
        if page is not None:
            # The run's end (distarch run's SIGTERM): the page's last plot and messages
            # are given time; a person's Ctrl-C: a few seconds.
            ended = drain is not None and drain() > 0
            await page.stop(STOP_GRACE if ended else QUICK_STOP)
        view.stop()
    return 0


def lower_priority(nice: int) -> None:
    """Give every thread of this process niceness ``nice`` (never a higher priority).

    On Linux a niceness is a thread's, not the process's: Zenoh's threads, started
    with the session, are each set (from ``/proc/self/task``), and threads started
    later inherit their starter's. ``distarch run --view`` starts the viewer at the
    hosts' priority and has it call this once it observes: started below them, on a
    machine whose every core is busy, its start-up (a few CPU-seconds of imports and
    serving) took minutes, past the clock's wait for its subscriber."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:  # not Linux: the process's niceness (its threads share it)
        tids = [0]
    for tid in tids:
        with contextlib.suppress(OSError):
            now = os.getpriority(os.PRIO_PROCESS, tid)
            os.setpriority(os.PRIO_PROCESS, tid, max(now, nice))


def _fill_in(
    record: str | Path, clock: str, seen: set[int], view: FoxgloveView, page: LivePage | None
) -> None:
    """The cycles missed live (a viewer below the hosts' priority on a busy machine
    loses cycles: the clock never waits for it), from the finished record."""
    try:
        missed = [o for o in observed_in_record(record, clock) if o.cycle not in seen]
    except ObservedError as e:
        _say(f"no cycles filled in ({e})")
        return
    for o in missed:
        view.cycle(o.t, o.messages)
    if page is not None and missed:
        page.fill(missed)
    _say(f"{len(missed)} cycles missed live filled in from the record")


def main(
    deployment: str | Path,
    *,
    connect: Sequence[str] | None = None,
    endpoints: Mapping[str, str] | None = None,
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    page_port: int | None = DEFAULT_PAGE_PORT,
    history: int = 3000,
    timeout: float = 30.0,
    name: str | None = None,
    credentials: OperatorCredentials | None = None,
    complete_from: str | Path | None = None,
    nice: int = 0,
) -> int:
    """Blocking entry point of ``distarch view``: 0 when stopped by a signal."""
    from distarch.runtime.deployment import load_deployment

    plan = load_deployment(deployment)

    async def go() -> int:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        terminated = asyncio.Event()  # SIGTERM: distarch run's end of a run

        def on_sigterm() -> None:
            terminated.set()
            stop.set()

        loop.add_signal_handler(signal.SIGINT, stop.set)  # a person's Ctrl-C: at once
        loop.add_signal_handler(signal.SIGTERM, on_sigterm)  # show the run to its end
        return await run_view(
            plan,
            connect=connect,
            endpoints=endpoints,
            host=host,
            port=port,
            page_port=page_port,
            history=history,
            timeout=timeout,
            name=name,
            credentials=credentials,
            stop=stop,
            drain=lambda: DRAIN_LIMIT if terminated.is_set() else 0.0,
            complete_from=complete_from,
            nice=nice,
        )

    try:
        return asyncio.run(go())
    except OperatorError as e:
        print(f"distarch view: {e}", file=sys.stderr)
        return 1
