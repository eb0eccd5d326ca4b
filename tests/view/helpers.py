"""A Foxglove WebSocket client (websocket-client, subprotocol ``foxglove.sdk.v1``, the
SDK's name for ``foxglove.websocket.v1``) and the deployments the view tests run."""

from __future__ import annotations

import json
import queue
import struct
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
SUBPROTOCOL = "foxglove.sdk.v1"


def short_run(tmp: Path, cycles: int = 60, name: str = "view-a") -> Path:
    """Experiment A's deployment (simulator, three hosts), ``cycles`` cycles in lockstep
    whatever the goals do (the awards of two runs are then the same, cycle by cycle)."""
    src = ROOT / "deploy" / "visit-two-targets.yaml"
    data = yaml.safe_load(src.read_text())
    data["name"] = name
    data["world"] = str((src.parent / data["world"]).resolve())
    data["cycle"] = {**data["cycle"], "max_cycles": cycles, "until": "never"}
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


class Lines:
    """A process's output lines, read by a thread of their own (never blocking it)."""

    def __init__(self, stream: Any) -> None:
        self.all: list[str] = []
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream: Any) -> None:
        try:
            for line in stream:
                text = line.decode(errors="replace") if isinstance(line, bytes) else line
                self.all.append(text.rstrip("\n"))
                self._queue.put(text.rstrip("\n"))
        finally:
            stream.close()  # at the end of the output: no pipe left open
            self._queue.put(None)

    def done(self, timeout: float = 60.0) -> str:
        """Every line, once the output ended (the process is over)."""
        self._thread.join(timeout)
        return "\n".join(self.all)

    def until(self, prefix: str, timeout: float = 120.0) -> str:
        """The next line containing ``prefix`` (AssertionError at the output's end)."""
        while True:
            line = self._queue.get(timeout=timeout)
            if line is None:
                raise AssertionError(f"no line with {prefix!r}; output:\n" + "\n".join(self.all))
            if prefix in line:
                return line


def port_of(line: str) -> int:
    """The port in a ``view: ws://127.0.0.1:PORT ...`` line."""
    url = line.split("ws://", 1)[1].split()[0]
    return int(url.rsplit(":", 1)[1])


def start_cli(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "distarch.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        cwd=ROOT,
    )


class FoxgloveClient:
    """Connects, takes the advertised channels, subscribes to every one, and keeps every
    message it receives (topic, log time, data) until the server goes away."""

    def __init__(self, port: int, timeout: float = 120.0) -> None:
        import websocket

        self.ws = websocket.create_connection(
            f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], timeout=timeout
        )
        self.server: dict[str, Any] = {}
        self.channels: dict[str, dict[str, Any]] = {}
        while not self.channels:
            frame = self.ws.recv()
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "serverInfo":
                    self.server = op
                elif op["op"] == "advertise":
                    self.channels = {c["topic"]: c for c in op["channels"]}
        self.messages: list[tuple[str, int, bytes]] = []
        self.cycles: list[int] = []
        self._cycle = threading.Condition()
        self.closed = threading.Event()
        self._subs: dict[int, str] = {}

    def subscribe_all(self, last: str = "/cycle") -> None:
        """Subscribe to every channel in one request (``last`` last)."""
        topics = sorted(self.channels, key=lambda t: t == last)
        subs = []
        for i, topic in enumerate(topics):
            self._subs[i] = topic
            subs.append({"id": i, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        try:
            while True:
                frame = self.ws.recv()
                if not isinstance(frame, bytes) or not frame or frame[0] != 0x01:
                    continue  # JSON ops, time (0x02)
                sub, ns = struct.unpack_from("<IQ", frame, 1)
                topic, data = self._subs[sub], bytes(frame[13:])
                self.messages.append((topic, ns, data))
                if topic == "/cycle":
                    with self._cycle:
                        self.cycles.append(json.loads(data)["cycle"])
                        self._cycle.notify_all()
        except Exception:  # the server went away: done
            pass
        finally:
            self.close()  # our end too: no socket left to the garbage collector
            self.closed.set()
            with self._cycle:
                self._cycle.notify_all()

    def wait_cycle(self, n: int, timeout: float = 120.0) -> None:
        """Wait until cycle ``n``'s ``/cycle`` message came."""
        with self._cycle:
            ok = self._cycle.wait_for(
                lambda: n in self.cycles or self.closed.is_set(), timeout=timeout
            )
        assert ok and n in self.cycles, f"cycle {n} never came: {self.cycles[-5:]}"

    def by_topic(self) -> dict[str, list[tuple[int, bytes]]]:
        out: dict[str, list[tuple[int, bytes]]] = {}
        for topic, ns, data in self.messages:
            out.setdefault(topic, []).append((ns, data))
        return out

    def close(self) -> None:
        """Close the socket (again is fine; a server already gone is fine)."""
        try:
            self.ws.close(timeout=1)  # returns at once if the connection is known gone
        except Exception:  # the server went away first
            pass
        finally:
            self.ws.shutdown()  # the socket itself, in every case


def record_messages(path: Path) -> tuple[dict[str, list[tuple[int, bytes]]], dict[str, Any]]:
    """A record's messages by topic (log time, data), and its channels' schemas
    (topic -> (schema name, encoding, message encoding, data))."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        reader = make_reader(f)
        out: dict[str, list[tuple[int, bytes]]] = {}
        schemas: dict[str, Any] = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
        summary = reader.get_summary()
        assert summary is not None
        for c in summary.channels.values():
            s = summary.schemas[c.schema_id]
            schemas[c.topic] = (s.name, s.encoding, c.message_encoding, s.data)
    return out, schemas


def awards(path: Path) -> list[tuple[int, dict[str, tuple[str | None, list[float]]]]]:
    """Each cycle's awards in a record: mutex -> (winner, every bid's activation)."""
    from distarch.record import read_record

    rec = read_record(path)
    return [
        (c.cycle, {m: (a.winner, [b.activation for b in a.bids]) for m, a in c.auctions.items()})
        for c in rec.cycles
    ]
