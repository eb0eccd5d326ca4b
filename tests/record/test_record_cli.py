"""``distarch run`` records and draws; ``plot``, ``why``, ``summary``; bad input."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from distarch.cli import build_parser
from distarch.hosts.launcher import record_path
from distarch.record import plot_run, read_record, why
from sim.loop import InProcessRun

from .helpers import CORRIDOR, DEPLOY, cli, record_corridor

PNG = b"\x89PNG\r\n\x1a\n"


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data.startswith(PNG), path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_run_records_and_draws_and_says_where(corridor_run: tuple[Path, str]) -> None:
    out, stdout = corridor_run
    assert f"record: {out / 'run.mcap'}" in stdout
    assert f"figures: {out / 'path.png'}" in stdout
    assert str(out / "timeline.png") in stdout
    for name in ("path.png", "timeline.png"):
        w, h = _png_size(out / name)
        assert w > 500 and h > 300


def test_where_a_run_is_recorded(tmp_path: Path) -> None:
    rec, figs = record_path("corridor", None, None)
    assert re.fullmatch(r"corridor-\d{8}-\d{6}", rec.parent.name), rec
    assert rec.name == "run.mcap" and rec.parent.parent.name == "runs" and figs == rec.parent
    assert record_path("c", None, tmp_path) == (tmp_path / "run.mcap", tmp_path)
    assert record_path("c", tmp_path / "x.mcap", None) == (tmp_path / "x.mcap", tmp_path)
    assert record_path("c", tmp_path / "x.mcap", tmp_path / "f") == (
        tmp_path / "x.mcap",
        tmp_path / "f",
    )
    args = build_parser().parse_args(["run", "d.yaml", "--no-record", "--out", "o"])
    assert args.no_record and args.out == "o"


def test_plot_draws_the_papers_two_figures(
    sim_a: tuple[Path, InProcessRun], tmp_path: Path
) -> None:
    path, _ = sim_a
    figs = plot_run(read_record(path), tmp_path / "figs")
    assert [p.name for p in figs] == ["path.png", "timeline.png"]
    for p in figs:
        w, h = _png_size(p)
        assert w > 600 and h > 400
        assert p.stat().st_size > 20_000  # a world, a path, bars: not an empty canvas


def test_plot_command(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    record_corridor(path)
    proc = cli("plot", str(path), "--out", str(tmp_path / "figs"))
    assert proc.returncode == 0, proc.stderr
    assert f"path figure: {tmp_path / 'figs' / 'path.png'}" in proc.stdout
    assert (tmp_path / "figs" / "timeline.png").is_file()


def test_why_prints_every_number(corridor_run: tuple[Path, str]) -> None:
    record = corridor_run[0] / "run.mcap"
    proc = cli("why", str(record), "--cycle", "5", "--mutex", "motor")
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    for want in (
        "cycle 5, mutex 'motor'",
        "maxima: distance_m=6.25",
        "go_to_red: activation 0.025000",
        "distance_m = 6.25 / max 6.25 -> ratio 1.000000, term 0.000000",
        "counter denial = 5 (scalar 100, res 100) -> term 0.050000",
        "go_to_blue: activation 0.360000",
        "distance_m = 1.75 / max 6.25 -> ratio 0.280000, term 0.720000",
        "winner: go_to_blue (highest activation)",
        "margin over go_to_red: 0.335000",
        "applied: go_to_blue's command",
    ):
        assert want in text, want
    every = cli("why", str(record), "--cycle", "12")
    assert "mutex 'camera'" in every.stdout and "goal events: visit_blue met" in every.stdout


def test_why_names_a_delegation(sim_a: tuple[Path, InProcessRun]) -> None:
    rec = read_record(sim_a[0])
    c = next(c for c in rec.cycles if c.owner("motor") == "smart_wander_blue")
    text = why(rec, c.cycle, "motor")
    assert "winner: go_to_blue" in text
    assert "applied: smart_wander_blue's command, by delegation from go_to_blue" in text


def test_summary_command(corridor_run: tuple[Path, str]) -> None:
    proc = cli("summary", str(corridor_run[0] / "run.mcap"))
    assert proc.returncode == 0, proc.stderr
    c = CORRIDOR
    for want in (
        f"{c.cycles} cycles",
        f"1. visit_blue at t = {c.blue * c.dt:.2f} s (cycle {c.blue})",
        f"2. visit_red at t = {c.red * c.dt:.2f} s (cycle {c.red})",
        "ownership switches: motor 1",
        f"path length: {c.path_m:.2f} m",
        f"completion time: {c.red * c.dt:.2f} s",
    ):
        assert want in proc.stdout, want


def _bad(tmp: Path, kind: str) -> Path:
    good = tmp / "good.mcap"
    record_corridor(good, max_cycles=5)
    data = bytearray(good.read_bytes())
    p = tmp / f"{kind}.mcap"
    if kind == "missing":
        return p
    if kind == "directory":
        p.mkdir()
        return p
    if kind == "empty":
        p.write_bytes(b"")
    elif kind == "not-mcap":
        p.write_text("cycle,t\n0,0.0\n")
    elif kind == "header-only":
        p.write_bytes(bytes(data[:40]))
    elif kind == "corrupt-chunk":
        i = data.index(b"\x06", 300)  # the first chunk after the header and metadata
        data[i + 200] ^= 0xFF  # inside its compressed records: the CRC fails
        p.write_bytes(bytes(data))
    return p


@pytest.mark.parametrize(
    ("kind", "command", "says"),
    [
        ("missing", ["summary"], "no such file"),
        ("directory", ["replay"], "is a directory"),
        ("empty", ["plot"], "empty file"),
        ("not-mcap", ["replay"], "not an MCAP file"),
        ("header-only", ["summary"], "not a distarch run record"),
        ("corrupt-chunk", ["why", "--cycle", "1"], "corrupt MCAP data"),
        ("good", ["why", "--cycle", "99"], "no cycle 99 in the record (cycles 0..4)"),
    ],
)
def test_bad_input_is_one_clean_line(
    tmp_path: Path, kind: str, command: list[str], says: str
) -> None:
    path = _bad(tmp_path, kind) if kind != "good" else tmp_path / "good.mcap"
    if kind == "good":
        record_corridor(path, max_cycles=5)
    proc = cli(command[0], str(path), *command[1:])
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr + proc.stdout
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"distarch {command[0]}: "), proc.stderr
    assert says in lines[0]


def test_a_record_path_that_is_not_mcap_is_refused(tmp_path: Path) -> None:
    proc = cli("run", str(DEPLOY / "corridor.yaml"), "--record", str(tmp_path / "run.jsonl"))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "give a path ending in .mcap" in proc.stderr


def test_plot_draws_a_mutex_no_behavior_ever_bid_for(tmp_path: Path) -> None:
    # The corridor's engine runs with a third mutex ("gripper") that no goal needs: its
    # timeline panel is empty. It used to stop the figures: max() of no activations.
    from distarch.engine import Engine
    from distarch.examples.corridor import Corridor
    from distarch.record import RunRecorder

    from .helpers import corridor_goals

    path = tmp_path / "run.mcap"
    mutexes = ["motor", "camera", "gripper"]
    engine = Engine(corridor_goals(), mutexes=mutexes)
    world = Corridor()
    with RunRecorder(path, deployment="corridor", meta={"mutexes": mutexes}) as rec:
        for n in range(20):
            snap = world.snapshot(n)
            result = engine.step(snap)
            rec.record_engine_cycle(result, snap.readings)
            world.apply_result(result)
    record = read_record(path)
    assert all(not c.auctions["gripper"].bids for c in record.cycles if "gripper" in c.auctions)
    figs = plot_run(record, tmp_path / "figs")
    assert [p.name for p in figs] == ["path.png", "timeline.png"]
    for p in figs:
        assert _png_size(p)[0] > 500


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (
            ["run", str(DEPLOY / "corridor.yaml"), "--record", "/proc/nope/run.mcap"],
            "cannot write the record in /proc/nope",
        ),
        (
            ["goal", "add", str(DEPLOY / "corridor.yaml"), "--at-cycle", "-5", "--spec", "x"],
            "--at-cycle must be 0 or more",
        ),
    ],
    ids=["record under /proc", "a negative cycle"],
)
def test_a_bad_argument_is_one_line_and_exit_code_2(args: list[str], says: str) -> None:
    proc = cli(*args)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.count("\n") == 1 and says in proc.stderr, proc.stderr
