"""Replay re-runs every recorded auction through the core: a sound run gives no
difference, an edited record gives exactly the edited cycle."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from distarch.record import read_record, replay, summarize
from sim.loop import InProcessRun

from .helpers import CORRIDOR, cli, rewrite

USER = ["visit_red", "visit_blue"]


def test_a_distributed_run_replays_without_difference(corridor_run: tuple[Path, str]) -> None:
    out, _ = corridor_run
    rec = read_record(out / "run.mcap")
    assert rec.complete and len(rec.cycles) == CORRIDOR.cycles
    assert replay(rec) == []
    proc = cli("replay", str(out / "run.mcap"))
    assert proc.returncode == 0, proc.stderr
    n = CORRIDOR.cycles
    assert f"{2 * n} auctions in {n} cycles re-run; no difference" in proc.stdout


def test_an_in_process_simulator_run_replays_and_sums_up(sim_a: tuple[Path, InProcessRun]) -> None:
    path, run = sim_a
    rec = read_record(path)
    assert len(rec.cycles) == run.cycles
    assert replay(rec) == []
    s = summarize(rec)
    assert s.order == run.order(USER) == ["visit_blue", "visit_red"]
    assert [(m.goal, m.cycle, m.t) for m in s.met] == [
        (m.goal, m.cycle, m.t) for m in run.first_met(USER)
    ]
    assert s.switches["motor"] == run.switches("motor")
    assert s.completion_time == run.first_met(USER)[-1].t
    assert s.path_length is not None and 8.0 < s.path_length < 20.0


def _edit(cycle: int, mutex: str, change: Any) -> Any:
    def edit(topic: str, data: dict[str, Any]) -> dict[str, Any]:
        if topic == "/auction" and data["cycle"] == cycle and data["mutex"] == mutex:
            change(data)
        return data

    return edit


def test_an_edited_winner_is_reported_at_its_cycle_only(
    corridor_run: tuple[Path, str], tmp_path: Path
) -> None:
    src = corridor_run[0] / "run.mcap"
    assert read_record(src).auction(5, "motor").winner == "go_to_blue"
    edited = tmp_path / "edited.mcap"
    rewrite(src, edited, _edit(5, "motor", lambda d: d.update(winner="go_to_red")))
    diffs = replay(read_record(edited))
    assert [(d.cycle, d.mutex, d.what) for d in diffs] == [(5, "motor", "winner")]
    assert (diffs[0].recorded, diffs[0].replayed) == ("go_to_red", "go_to_blue")
    proc = cli("replay", str(edited))
    assert proc.returncode == 1
    assert "1 difference(s) in 1 cycle(s)" in proc.stdout
    assert "cycle 5 mutex motor: winner recorded 'go_to_red', replayed 'go_to_blue'" in proc.stdout


def test_an_edited_activation_or_counter_is_reported_at_its_cycle_only(
    corridor_run: tuple[Path, str], tmp_path: Path
) -> None:
    src = corridor_run[0] / "run.mcap"

    def activation(d: dict[str, Any]) -> None:
        d["requests"][0]["activation"] = 0.5

    def denial(d: dict[str, Any]) -> None:
        d["requests"][0]["counters"]["denial"]["count"] += 3

    for cycle, change, whats in ((7, activation, {"activation"}),
                                 (9, denial, {"activation", "denial"})):
        edited = tmp_path / f"edited-{cycle}.mcap"
        rewrite(src, edited, _edit(cycle, "motor", change))
        diffs = replay(read_record(edited))
        assert {d.cycle for d in diffs} == {cycle}
        assert {d.what for d in diffs} == whats
        assert {d.behavior for d in diffs} == {"go_to_red"}


def test_edited_maxima_are_reported(corridor_run: tuple[Path, str], tmp_path: Path) -> None:
    src = corridor_run[0] / "run.mcap"
    edited = tmp_path / "edited.mcap"
    rewrite(src, edited, _edit(3, "camera", lambda d: d["maxima"].update(distance_m=99.0)))
    diffs = replay(read_record(edited))
    assert [(d.cycle, d.mutex, d.what) for d in diffs] == [(3, "camera", "maxima")]
