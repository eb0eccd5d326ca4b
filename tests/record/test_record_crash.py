"""A record survives its writer: killed mid-run (SIGKILL), or cut at any byte."""

from __future__ import annotations

import signal
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from distarch.record import RecordError, read_record, replay

from .helpers import record_corridor

WRITER = Path(__file__).with_name("_writer_proc.py")


def test_a_killed_writer_keeps_every_cycle_written(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    with subprocess.Popen(
        [sys.executable, str(WRITER), str(path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    ) as proc:
        try:
            assert proc.stdout is not None and proc.stderr is not None
            last = -1
            while last < 80:  # the writer prints each cycle once it is written
                line = proc.stdout.readline()
                assert line, proc.stderr.read()
                last = int(line)
            proc.send_signal(signal.SIGKILL)  # mid-run: it is writing the next cycles
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert proc.returncode == -signal.SIGKILL
    rec = read_record(path)
    assert not rec.complete and rec.end is None and not rec.finished
    cycles = [c.cycle for c in rec.cycles]
    # Every cycle reported written is there, in order, whole (each with both auctions).
    assert cycles == list(range(len(cycles)))
    assert len(cycles) > last
    assert all(set(c.auctions) == {"motor", "camera"} for c in rec.cycles)
    assert replay(rec) == []


def test_a_record_cut_at_any_byte_reads_a_prefix_of_its_cycles(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    record_corridor(full, max_cycles=12)
    data = full.read_bytes()
    want = read_record(full)
    cut = tmp_path / "cut.mcap"
    # Every byte near where the data section's records (but message indexes) start
    # and end; a sample in between and in the summary section.
    bounds, pos = [], 8
    while pos < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == 0x0F:  # data end: the summary section follows
            break
        if opcode != 0x07:
            bounds += [pos, pos + 9 + length]
        pos += 9 + length
    near = {b + d for b in bounds for d in range(-3, 4)}
    offsets = sorted(n for n in near | set(range(1, len(data), 211)) if 0 < n < len(data) - 8)
    seen = set()
    for n in offsets:
        cut.write_bytes(data[:n])
        try:
            rec = read_record(cut)
        except RecordError as e:
            # Only a record cut before its /meta message is not one.
            assert "not a distarch run record" in str(e), (n, e)
            assert not seen, f"cut at {n}: error after a readable prefix"
            continue
        seen.add(len(rec.cycles))
        assert rec.cycles == want.cycles[: len(rec.cycles)], n
        assert not rec.finished
    assert max(seen) >= 11  # all but the last cycle's chunk, at the latest cuts
    assert read_record(full).complete


@pytest.mark.parametrize("keep", [8, 20])
def test_a_record_cut_inside_its_header_is_an_error(tmp_path: Path, keep: int) -> None:
    full = tmp_path / "full.mcap"
    record_corridor(full, max_cycles=3)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[:keep])
    with pytest.raises(RecordError, match="not a distarch run record"):
        read_record(cut)
