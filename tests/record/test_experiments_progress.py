"""``distarch experiments`` follows each run's cycles and goals met in the lines the
clock host prints through the launcher (distarch.record.paper.follow), and tells them
to distarch.progress as they come."""

from __future__ import annotations

import io
import sys

import pytest

from distarch.goals import GoalEvent, GoalEventKind
from distarch.hosts.process import _progress
from distarch.progress import Progress
from distarch.record.paper import EXPERIMENTS, _run, follow
from distarch.runtime.reports import CycleReport


def _report(cycle: int, events: tuple[GoalEvent, ...] = ()) -> CycleReport:
    return CycleReport(
        cycle=cycle,
        t=cycle * 0.1,
        readings={},
        auctions={},
        events=events,
        applied={},
        applied_elsewhere={"motor": "go_to_blue", "camera": "swivel"},
        rejected=(),
        faults=(),
        missed={},
        tick_wall=0.0,
    )


def _printed(capsys: pytest.CaptureFixture[str], report: CycleReport) -> str:
    """The line the clock host prints for ``report``, as the launcher passes it on."""
    _progress(report, 50, frozenset({"visit_red", "visit_blue", "face_green"}))
    (line,) = capsys.readouterr().out.splitlines()
    return f"[sim] {line}"


def test_follow_reads_the_clock_hosts_own_lines(capsys: pytest.CaptureFixture[str]) -> None:
    def met(goal: str, cycle: int) -> GoalEvent:
        return GoalEvent(cycle, cycle * 0.1, goal, GoalEventKind.MET)

    assert follow(_printed(capsys, _report(50))) == (50, 5.0, ())
    line = _printed(capsys, _report(189, (met("visit_red", 189),)))
    assert follow(line) == (189, 18.9, ("visit_red",))
    both = (met("visit_red", 7), met("face_green", 7), met("clear", 7))  # clear: a sub-goal
    added = GoalEvent(7, 0.7, "face_green", GoalEventKind.ADDED)
    line = _printed(capsys, _report(7, (*both, added)))
    assert "added: face_green" in line
    assert follow(line) == (7, 0.7, ("visit_red", "face_green"))
    assert follow("[sim] run ended after 323 cycles (t=32.20s)") == (323, -1.0, ())
    for other in (
        "[sim]   goal visit_red met at cycle 189, t=18.90s",
        "record: /tmp/x/run.mcap",
        "[robot] WARNING cycle 3 late",
        "",
    ):
        assert follow(other) is None, other


FAKE_LAUNCHER = r"""
import sys
for line in [
    "[sim] cycle     0  t=   0.00s  camera->swivel  motor->go_to_blue",
    "[sim] cycle    50  t=   5.00s  camera->swivel  motor->go_to_blue",
    "[sim] cycle   118  t=  11.80s  camera->swivel  motor->go_to_red  met: visit_blue",
    "[sim] cycle   251  t=  25.10s  camera->swivel  motor->-  met: visit_red",
    "[sim] run ended after 252 cycles (t=25.10s)",
    "[sim]   goal visit_blue met at cycle 118, t=11.80s",
    "record: run.mcap",
]:
    print(line, flush=True)
print("[sim] some warning", file=sys.stderr)
sys.exit(int(sys.argv[1]))
"""


def test_a_run_is_told_as_plain_lines_on_a_pipe() -> None:
    out = io.StringIO()
    progress = Progress(out)
    _run(EXPERIMENTS[0], 1, [sys.executable, "-c", FAKE_LAUNCHER, "0"], 900, progress)
    progress.close()
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert lines[0] == (
        "experiment A (multiple conflicting goals): started, visit-two-targets.yaml,"
        " at most 900 cycles"
    )
    assert lines[1:3] == [
        "experiment A: visit_blue met at cycle 118 (t=11.8 s), goals met 1/2",
        "experiment A: visit_red met at cycle 251 (t=25.1 s), goals met 2/2",
    ]
    assert lines[3].startswith("experiment A: run ended after 252 cycles, goals met 2/2 (")
    assert len(lines) == 4


def test_on_a_terminal_the_status_line_follows_the_cycles() -> None:
    class TTY(io.StringIO):
        def isatty(self) -> bool:
            return True

    out = TTY()
    ticks = iter(range(10_000))
    progress = Progress(out, clock=lambda: float(next(ticks)), columns=200)  # no throttle
    progress.status("the experiment before", "replaying")
    _run(EXPERIMENTS[0], 1, [sys.executable, "-c", FAKE_LAUNCHER, "0"], 900, progress)
    drawn = [s for s in out.getvalue().split("\r") if s.startswith("experiment A (1/3)  ")]
    fields = [s.split("  [")[0].removeprefix("experiment A (1/3)  ") for s in drawn]
    assert fields[0].startswith("starting the hosts")
    for want in (
        "cycle 0/900  goals met 0/2",
        "cycle 50/900  goals met 0/2",
        "cycle 118/900  goals met 1/2",
        "cycle 251/900  goals met 2/2",
        "replaying the record, drawing its figures",
    ):
        assert any(f.startswith(want) for f in fields), (want, fields)
    # The line drawn under an event is never older than the event.
    after_start = out.getvalue().split("at most 900 cycles\n", 1)[1]
    assert after_start.startswith("\rexperiment A (1/3)  starting the hosts")
    screen_after_met = out.getvalue().split("goals met 1/2\n", 1)[1]
    assert screen_after_met.lstrip("\r").startswith("experiment A (1/3)  cycle 118/900")


def test_a_failed_run_says_what_its_launcher_said() -> None:
    with pytest.raises(RuntimeError, match=r"experiment A failed:\n\[sim\] some warning"):
        _run(
            EXPERIMENTS[0],
            1,
            [sys.executable, "-c", FAKE_LAUNCHER, "1"],
            900,
            Progress(io.StringIO(), enabled=False),
        )
