"""Forged messages from an attacker on the network, against a real run.

The attacker (``_forger.py``) is a plain Zenoh session with msgpack that imports
nothing of distarch: it listens, reads the epochs and the cycle from the ticks, and
at cycle 4 sends the forgeries of issue 16's table. The deployment is the corridor
(four hosts, ``distarch run``, lockstep), its robot paced so that the run lasts a few
seconds. Each variant is run twice, without and with the attacker, and must come out
the same: the same awards and owners in every cycle (so nothing forged was applied),
the goals met in the same cycles, no host declared gone, every host ending cleanly;
and the record must count the refusals.

* unsecured, signed (``signing:`` with Ed25519 keys, no TLS): every forgery is refused,
  most for their signature;
* unsecured, unsigned: the forgeries that need no key to detect (a payload naming
  another host than its key, a tick of the wrong epoch or too far ahead, a flood for
  far-future cycles) are refused; what only a signature can tell (a message under a
  member's own key, name and epoch) is the reason signing exists;
* TLS with access control, the attacker holding a member's certificate and key and
  signing as that member: Zenoh drops its puts on other hosts' keys, and what it puts
  on its own keys naming another host is refused.
"""

from __future__ import annotations

import asyncio
import json
import os
import sys
from pathlib import Path
from typing import Any

import pytest

from distarch.record.reader import Record, read_record
from distarch.record.summary import summarize
from distarch.runtime.ports import free_tcp_port

from ..faults.fault_helpers import BEHAVIORS, corridor, figure, write_deployment

ROOT = Path(__file__).resolve().parents[2]
FORGER = Path(__file__).with_name("_forger.py")
TIMEOUT = 90.0

ALL = (
    "control_stdlib,stop_on_own_key,awards_on_own_key,awards_as_clock,commands_as_member,"
    "requests_zero,requests_no_unmet,tick_wrong_epoch,tick_far,flood_future"
)
KEYLESS = "control_stdlib,stop_on_own_key,awards_on_own_key,tick_wrong_epoch,tick_far,flood_future"


def spec(ep: str, **extra: Any) -> dict[str, Any]:
    out = corridor(
        name="forgery", devices={"type": f"{BEHAVIORS}:PacedCorridor", "params": {"pace": 0.04}}
    )
    for h in out["hosts"]:
        h["zenoh"] = {"listen": [ep]} if h["name"] == "robot" else {"connect": [ep]}
    out.update(extra)
    return out


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


async def _proc(*args: str) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        *args,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.STDOUT,
        env=_env(),
        cwd=ROOT,
    )


async def _done(proc: asyncio.subprocess.Process, what: str) -> tuple[int, str]:
    try:
        out, _ = await asyncio.wait_for(proc.communicate(), TIMEOUT)
    except TimeoutError:
        proc.kill()
        out, _ = await proc.communicate()
        pytest.fail(f"{what} did not end:\n{out.decode(errors='replace')}")
    assert proc.returncode is not None
    return proc.returncode, out.decode(errors="replace")


async def run(
    path: Path, record: Path, forger: list[str] | None = None
) -> tuple[Record, dict[str, Any] | None]:
    """``distarch run`` (and the forger beside it); the record and what was forged."""
    attack = None
    result = record.with_suffix(".forged.json")
    if forger is not None:
        attack = await _proc(sys.executable, str(FORGER), *forger, "--out", str(result))
    launcher = await _proc(
        sys.executable, "-m", "distarch.cli", "run", str(path), "--record", str(record)
    )
    code, out = await _done(launcher, "distarch run")
    assert code == 0, out
    sent = None
    if attack is not None:
        acode, aout = await _done(attack, "the forger")
        assert acode == 0, aout
        sent = json.loads(result.read_text())
    return read_record(record), sent


def outcome(rec: Record) -> list[tuple[int, dict[str, str | None], dict[str, str | None]]]:
    return [(c.cycle, dict(c.marker.winners), dict(c.marker.owners)) for c in rec.cycles]


def check_same(base: Record, attacked: Record) -> dict[str, int]:
    """The attacked run did exactly what the baseline did; its refusals by reason."""
    assert outcome(attacked) == outcome(base)
    s0, s1 = summarize(base), summarize(attacked)
    assert [(m.goal, m.cycle) for m in s1.met] == [(m.goal, m.cycle) for m in s0.met]
    assert [m.goal for m in s1.met] == ["visit_blue", "visit_red"]
    assert not any(c.gone for c in attacked.cycles), "a host was declared gone"
    assert attacked.end is not None and attacked.end.reason == "all goals met"
    assert not s0.refused, s0.refused
    return s1.refused


def by_host(rec: Record) -> dict[tuple[str, str], int]:
    out: dict[tuple[str, str], int] = {}
    for c in rec.cycles:
        for x in c.refused:
            out[(x.host, x.reason)] = out.get((x.host, x.reason), 0) + x.count
    return out


def record_figures(fault: str, refused: dict[str, int], which: str) -> None:
    test = f"test_forgery::{which}"
    # (nothing applied, no cycle changed, no host gone: asserted by each test)
    text = ", ".join(f"{k} {n}" for k, n in sorted(refused.items()))
    figure(fault, "refused, summed over hosts", sum(refused.values()), f"({text})", test)


def forger_args(ep: str, attacks: str, marker: Path, *more: str) -> list[str]:
    return ["--connect", ep, "--dep", "forgery", "--at-cycle", "4", "--attacks", attacks,
            "--marker", str(marker), *more]  # fmt: skip


@pytest.mark.asyncio
async def test_signed_run_refuses_every_forgery(tmp_path: Path) -> None:
    from distarch.runtime.signing import generate_key

    keydir = tmp_path / "keys"
    keydir.mkdir()
    for h in ("robot", "nav", "nav2", "vision"):
        generate_key(keydir / f"{h}.key", keydir / f"{h}.pub")
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    signing = {"private_key": "keys/{host}.key", "public_key": "keys/{host}.pub"}
    path = write_deployment(tmp_path, spec(ep, signing=signing))
    base, _ = await run(path, tmp_path / "base.mcap")
    marker = tmp_path / "PWNED"
    attacked, sent = await run(path, tmp_path / "attacked.mcap", forger_args(ep, ALL, marker))
    assert sent is not None and set(sent["sent"]) == set(ALL.split(","))
    refused = check_same(base, attacked)
    assert not marker.exists()
    hosts = by_host(attacked)
    # Every forgery that reached a host was refused for its signature (the attacker has
    # no key), or, on a key whose host may not send that kind at all, for that.
    assert set(refused) <= {"signature", "role"}, refused
    # The robot (clock, mutexes, devices) saw the flood and every forged request/award/
    # command for it: 150 + 3 + 3 + 3*3 + 3 + 2*3 at least.
    assert hosts[("robot", "signature")] >= 150 + 3 + 3 + 9 + 3 + 6, hosts
    assert hosts[("robot", "role")] >= 2, hosts  # control on nav's key; its own tick
    assert hosts[("nav", "signature")] >= 2, hosts  # the forged ticks
    record_figures("forged messages, signed run (Ed25519, no TLS)", refused, "signed")


@pytest.mark.asyncio
async def test_unsigned_run_refuses_what_needs_no_key(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    path = write_deployment(tmp_path, spec(ep))
    base, _ = await run(path, tmp_path / "base.mcap")
    marker = tmp_path / "PWNED"
    attacked, sent = await run(path, tmp_path / "attacked.mcap", forger_args(ep, KEYLESS, marker))
    assert sent is not None
    refused = check_same(base, attacked)
    assert not marker.exists()
    hosts = by_host(attacked)
    assert hosts[("robot", "sender")] >= 4, hosts  # stop and awards on nav's request key
    assert hosts[("nav2", "sender")] >= 1, hosts  # a stop on nav's hello key, heard by all
    assert hosts[("nav", "role")] >= 1, hosts  # ... which nav knows it never sent
    assert hosts[("nav", "epoch")] >= 1, hosts  # the tick of another epoch
    assert hosts[("nav", "tick")] >= 1, hosts  # the tick a billion cycles ahead
    assert hosts[("robot", "future")] == 150, hosts  # the flood: refused, none kept
    assert {"sender", "epoch", "tick", "future", "role"} >= set(refused), refused
    record_figures("forged messages, unsigned run (what needs no key)", refused, "unsigned")


@pytest.mark.asyncio
async def test_a_member_cannot_speak_for_another_host(tmp_path: Path, certs: Path) -> None:
    import shutil

    shutil.copytree(certs, tmp_path / "certs")
    ep = f"tls/127.0.0.1:{free_tcp_port()}"
    security = {"root_ca": "certs/ca.pem", "certificate": "certs/{host}.pem",
                "private_key": "certs/{host}.key"}  # fmt: skip
    dep = spec(ep, zenoh={"security": security})
    for h in dep["hosts"]:
        if h["name"] != "robot":
            h["zenoh"]["mode"] = "client"
    path = write_deployment(tmp_path, dep)
    base, _ = await run(path, tmp_path / "base.mcap")
    marker = tmp_path / "PWNED"
    c = tmp_path / "certs"
    tls = f"{c / 'ca.pem'},{c / 'nav.pem'},{c / 'nav.key'}"
    args = forger_args(ep, ALL, marker, "--tls", tls, "--own", "nav", "--sign", str(c / "nav.key"))
    attacked, sent = await run(path, tmp_path / "attacked.mcap", args)
    assert sent is not None
    refused = check_same(base, attacked)
    assert not marker.exists()
    hosts = by_host(attacked)
    # Signed with nav's own key, so the signature holds: what it says of the clock
    # (a stop, awards) on nav's request key is refused because the key names nav.
    assert hosts[("robot", "sender")] >= 4, hosts
    assert set(refused) <= {"sender", "role", "signature"}, refused
    record_figures("forged messages, TLS + ACL, a member's certificate and key", refused, "member")
