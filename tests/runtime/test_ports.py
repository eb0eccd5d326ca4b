"""Ports for loopback peers: free, never handed out twice, clear of the kernel's
ephemeral range (where outgoing connections would take them)."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from distarch.runtime import ports


def test_ports_are_free_distinct_and_below_the_ephemeral_range() -> None:
    got = [ports.free_tcp_port() for _ in range(300)]
    assert len(set(got)) == len(got)
    pool = ports._pool()
    if pool is not None:  # Linux with room below the range: every port from there
        assert all(p in pool for p in got)
    for p in got[:20]:  # free a moment ago, and still bindable now
        with socket.socket() as s:
            s.bind((ports.LOOPBACK, p))


def test_a_listened_port_is_never_handed_out(monkeypatch: pytest.MonkeyPatch) -> None:
    with socket.socket() as s:
        s.bind((ports.LOOPBACK, 0))
        s.listen()
        taken = s.getsockname()[1]
        # A pool of that one port: it is tried and refused, and the kernel chooses.
        monkeypatch.setattr(ports, "_pool", lambda: range(taken, taken + 1))
        got = ports.free_tcp_port()
    assert got != taken


def test_without_the_range_file_the_kernel_chooses(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(ports, "_RANGE_FILE", tmp_path / "missing")
    assert ports._pool() is None
    p = ports.free_tcp_port()
    assert 0 < p < 65536 and p not in [ports.free_tcp_port() for _ in range(20)]


@pytest.mark.parametrize("text", ["", "x y", "20500 60999"])
def test_a_range_file_that_leaves_no_room_is_not_used(
    text: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    f = tmp_path / "range"
    f.write_text(text)
    monkeypatch.setattr(ports, "_RANGE_FILE", f)
    assert ports._pool() is None
