"""Which way a host takes its messages (``zenoh.receive``) when the file says nothing:
Zenoh's channels for a lockstep host alone in its process, the loop's callbacks
wherever a block would stall someone else (hosts sharing a loop) and in realtime
(where the file may still choose channels)."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest
import yaml

from distarch.errors import ConfigError
from distarch.runtime.deployment import load_deployment
from distarch.runtime.host import Host
from distarch.runtime.protocol.device import Watchdog
from distarch.runtime.sessions import zenoh_settings
from distarch.runtime.waiting import wait_kind

ROOT = Path(__file__).resolve().parents[2]


def _plan(tmp_path: Path, **changes: Any) -> Any:
    spec = yaml.safe_load((ROOT / "deploy" / "corridor.yaml").read_text())
    for k, v in changes.items():
        if k == "host_zenoh":
            spec["hosts"][0]["zenoh"] = v
        else:
            spec[k] = v
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(spec))
    return load_deployment(path)


RT = {"mode": "realtime", "period": 0.1}


@pytest.mark.parametrize(
    ("changes", "alone", "robot", "nav"),
    [
        ({}, True, "channels", "channels"),  # distarch host: one host, lockstep
        ({}, False, "loop", "loop"),  # hosts sharing one event loop
        # Realtime keeps the loop unless the file says channels (measured: no clear
        # gain in latency there, bench/README.md).
        ({"cycle": RT}, True, "loop", "loop"),
        ({"cycle": RT}, False, "loop", "loop"),
        ({"cycle": RT, "zenoh": {"receive": "channels"}}, True, "channels", "channels"),
        ({"zenoh": {"receive": "loop"}}, True, "loop", "loop"),  # the file's word wins
        ({"zenoh": {"receive": "channels"}}, False, "channels", "channels"),
        ({"host_zenoh": {"receive": "loop"}}, True, "loop", "channels"),  # a host's own
        ({"cycle": RT, "host_zenoh": {"receive": "channels"}}, True, "channels", "loop"),
    ],
)
def test_receive_when_the_file_says_nothing(
    tmp_path: Path, changes: dict[str, Any], alone: bool, robot: str, nav: str
) -> None:
    plan = _plan(tmp_path, **changes)
    eps = {h: f"tcp/127.0.0.1:{7100 + i}" for i, h in enumerate(plan.host_names)}
    assert zenoh_settings(plan, "robot", eps, alone=alone).receive == robot
    assert zenoh_settings(plan, "nav", eps, alone=alone).receive == nav


def test_channels_in_realtime_need_the_host_alone_in_its_process(tmp_path: Path) -> None:
    # Hosts sharing one event loop would hold each other past their deadlines.
    plan = _plan(tmp_path, cycle=RT, zenoh={"receive": "channels"})
    eps = {h: f"tcp/127.0.0.1:{7100 + i}" for i, h in enumerate(plan.host_names)}
    with pytest.raises(ConfigError, match="alone in its"):
        zenoh_settings(plan, "nav", eps, alone=False)
    assert zenoh_settings(plan, "nav", eps, alone=True).receive == "channels"
    # The test harness's one host in the test's process shares its loop with no host.
    assert zenoh_settings(plan, "nav", eps, sharing=False).receive == "channels"
    with pytest.raises(ConfigError, match="alone in its"):
        zenoh_settings(plan, "nav", eps, alone=True, sharing=True)
    # Lockstep hosts sharing a loop may still choose it (they only slow each other).
    lock = _plan(tmp_path, zenoh={"receive": "channels"})
    assert zenoh_settings(lock, "nav", eps, alone=False).receive == "channels"


class _BlockingTransport:
    """What :func:`wait_kind` needs of a transport that blocks: the timeouts asked."""

    blocks = True

    def __init__(self) -> None:
        self.asked: list[float | None] = []

    def block(self, keyexpr: str, timeout: float | None) -> bool:
        self.asked.append(timeout)
        return True  # as if a message had been handed over


@pytest.mark.asyncio
@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
async def test_a_realtime_device_host_blocks_no_longer_than_its_watchdogs_look(
    tmp_path: Path, mode: str
) -> None:
    # A device host's watchdog (realtime) runs on the loop its blocks hold: a wait for
    # the tick (whose own timeout is the next ask-again, 0.1 s) is cut to the watchdog's
    # look; a behavior host, and any host in lockstep, keeps its timeout.
    plan = _plan(tmp_path, cycle=RT if mode == "realtime" else {"mode": "lockstep"})
    looks = []
    for name in ("robot", "nav"):
        t = _BlockingTransport()
        node = Host.from_plan(plan, name, t)
        await wait_kind(node.endpoint, "tick", asyncio.Event(), 0.1)
        await wait_kind(node.endpoint, "tick", asyncio.Event(), None)
        looks.append(t.asked)
    watchdog = Watchdog.of(plan.layout().cycle).check_every
    if mode == "realtime":
        assert watchdog < 0.1
        assert looks[0] == [watchdog, watchdog]  # robot: devices, so a watchdog
    else:
        assert looks[0] == [0.1, None]
    assert looks[1] == [0.1, None]  # nav: behaviors only
