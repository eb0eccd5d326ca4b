"""The paper's three experiments, rerun and tabulated: ``distarch experiments``.

Runs ``deploy/visit-two-targets.yaml`` (A), ``deploy/time-critical.yaml`` (B) and
``deploy/goal-discovery.yaml`` (C) with every host an OS process (``distarch run``),
records each, draws its path and timeline figures, and writes a results table
beside them (``results.md``) comparing the outcomes with what the paper reports.
The README's results section is this table and these figures.

While a run goes, its progress (:mod:`distarch.progress`: cycle, goals met) is read
from the lines the clock host prints through the launcher (a line every 50 cycles and
at each goal met, ``[sim] cycle   189  t=  18.90s  ...  met: visit_red``): nothing is
added to the runs for it.
"""

from __future__ import annotations

import contextlib
import queue
import re
import signal
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from distarch.progress import Progress

from .plot import plot_run
from .reader import read_record
from .replay import replay
from .summary import Summary, summarize

__all__ = ["EXPERIMENTS", "Experiment", "follow", "regenerate", "results_table"]


@dataclass(frozen=True)
class Experiment:
    """One of the paper's experiments, as a deployment."""

    key: str
    title: str
    deployment: str
    paper: str
    """What the paper reports (section IV)."""
    expected: tuple[str, ...]
    """The user goals in the order the paper says they are met."""


EXPERIMENTS = (
    Experiment(
        "A",
        "multiple conflicting goals",
        "visit-two-targets.yaml",
        "blue (closer) first, then red; some oscillation at the start, then it settles"
        " (Figs. 2, 3)",
        ("visit_blue", "visit_red"),
    ),
    Experiment(
        "B",
        "with a time constraint",
        "time-critical.yaml",
        "red (much smaller time to start) first, then blue; oscillation mid-way near equal"
        " distances (Figs. 4, 5)",
        ("visit_red", "visit_blue"),
    ),
    Experiment(
        "C",
        "dynamic re-planning",
        "goal-discovery.yaml",
        "meets the green object and faces it, then blue (now closer), then red; camera"
        " behaviors run beside (Figs. 6, 7)",
        ("face_green", "visit_blue", "visit_red"),
    ),
)


def _same_order(e: Experiment, s: Summary) -> bool:
    return tuple(m.goal for m in s.met)[: len(e.expected)] == e.expected


def _row(e: Experiment, s: Summary, differences: int, figures: str) -> str:
    order = ", ".join(f"{m.goal} {m.t:.1f} s" for m in s.met) or "none"
    ok = _same_order(e, s)
    switches = s.switches.get("motor", 0)
    path = "-" if s.path_length is None else f"{s.path_length:.1f} m"
    done = "-" if s.completion_time is None else f"{s.completion_time:.1f} s"
    return (
        f"| {e.key}. {e.title} | {order} | {switches} | {path} | {done} | {e.paper} |"
        f" {'yes' if ok else '**no**'} | {differences} | {figures} |"
    )


def results_table(rows: list[str]) -> str:
    """The markdown table of the experiments' outcomes."""
    head = (
        "| experiment | goals met, in order (simulated time) | motor ownership switches |"
        " path length | completion time | the paper reports | same order | replay"
        " differences | figures |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    return "\n".join([head, *rows])


_CYCLE = re.compile(r"^\[[^\]]+\] cycle\s+(\d+)\s+t=\s*([0-9.]+)s(.*)$")
_MET = re.compile(r"  met: ([^\s,]+(?:, [^\s,]+)*)")
_ENDED = re.compile(r"^\[[^\]]+\] run ended after (\d+) cycles")


def follow(line: str) -> tuple[int, float, tuple[str, ...]] | None:
    """``(cycle, t, goals met in it)`` from a line of ``distarch run``'s output: the
    clock host's cycle lines, and its ``run ended after N cycles`` (``t`` is then -1);
    ``None`` for any other line."""
    if m := _CYCLE.match(line):
        met = _MET.search(m[3])
        return int(m[1]), float(m[2]), tuple(met[1].split(", ")) if met else ()
    if m := _ENDED.match(line):
        return int(m[1]), -1.0, ()
    return None


def _read_lines(stream: IO[str], lines: queue.Queue[str | None]) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)


def _run(e: Experiment, n: int, cmd: list[str], max_cycles: int | None, progress: Progress) -> None:
    """Run experiment ``e`` (``distarch run``, ``cmd``), telling ``progress`` its cycles
    and goals met as the launcher prints them; :class:`RuntimeError` if it failed."""
    label = f"experiment {e.key} ({n}/{len(EXPERIMENTS)})"
    of = f"/{max_cycles}" if max_cycles is not None else ""
    met: list[str] = []

    def status(cycle: int) -> None:
        progress.status(
            label,
            f"cycle {cycle}{of}",
            f"goals met {len(met)}/{len(e.expected)}",
            done=cycle if max_cycles is not None else None,
            total=max_cycles,
        )

    progress.status(label, "starting the hosts")  # first: drawn under the event
    progress.event(
        f"experiment {e.key} ({e.title}): started, {e.deployment}"
        + (f", at most {max_cycles} cycles" if max_cycles is not None else "")
    )
    lines: queue.Queue[str | None] = queue.Queue()
    with (
        tempfile.TemporaryFile("w+") as err,
        subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True) as proc,
    ):
        assert proc.stdout is not None
        reader = threading.Thread(
            target=_read_lines, args=(proc.stdout, lines), name="experiments", daemon=True
        )
        reader.start()
        try:
            while True:
                try:
                    line = lines.get(timeout=progress.interval)
                except queue.Empty:
                    progress.tick()  # the elapsed time goes on between the host's lines
                    continue
                if line is None:
                    break
                seen = follow(line.rstrip("\n"))
                if seen is None:
                    continue
                cycle, t, goals = seen
                if t < 0:
                    progress.status(label, "run ended: stopping the hosts, drawing figures")
                    progress.event(
                        f"experiment {e.key}: run ended after {cycle} cycles, goals met"
                        f" {len(met)}/{len(e.expected)} ({progress.elapsed():.1f} s)"
                    )
                    continue
                new = [g for g in goals if g not in met]
                met += new
                status(cycle)  # before the events: the line drawn under them is current
                for g in new:
                    progress.event(
                        f"experiment {e.key}: {g} met at cycle {cycle} (t={t:.1f} s),"
                        f" goals met {met.index(g) + 1}/{len(e.expected)}"
                    )
            code = proc.wait()
        except BaseException:  # Ctrl-C (the launcher has it too), or a fault here
            with contextlib.suppress(OSError):
                proc.send_signal(signal.SIGINT)  # the launcher stops its hosts
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            raise
        finally:
            reader.join(timeout=5)
        if code != 0:
            err.seek(0)
            raise RuntimeError(f"experiment {e.key} failed:\n{err.read()[-2000:]}")
    progress.status(label, "replaying the record, drawing its figures")


def regenerate(
    deploy_dir: str | Path, out_dir: str | Path, progress: Progress | None = None
) -> str:
    """Run, record and plot the three experiments; write and return ``results.md``.

    ``progress``: where each run's progress goes (default: none)."""
    from distarch.runtime.deployment import load_deployment

    deploy = Path(deploy_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    progress = progress if progress is not None else Progress(sys.stderr, enabled=False)
    rows = []
    for n, e in enumerate(EXPERIMENTS, 1):
        d = out / e.key
        record_path = d / "run.mcap"
        max_cycles = load_deployment(deploy / e.deployment).layout().cycle.max_cycles
        cmd = [
            sys.executable,
            "-m",
            "distarch.cli",
            "run",
            str(deploy / e.deployment),
            "--record",
            str(record_path),
            "--out",
            str(d),
        ]
        _run(e, n, cmd, max_cycles, progress)
        record = read_record(record_path)
        path_png, timeline_png = plot_run(record, d)
        rel = [p.relative_to(out).as_posix() for p in (path_png, timeline_png)]
        summary, differences = summarize(record), len(replay(record))
        rows.append(_row(e, summary, differences, f"[path]({rel[0]}), [timeline]({rel[1]})"))
        took = progress.elapsed()
        progress.close()  # this experiment's status line is done with
        progress.event(
            f"experiment {e.key}: done, same order as the paper:"
            f" {'yes' if _same_order(e, summary) else 'no'}, {differences} replay differences"
            f" ({took:.1f} s)"
        )
    progress.close()
    text = (
        "Regenerate with `distarch experiments` (every host an OS process, lockstep,"
        " step 0.1 s).\n\n" + results_table(rows) + "\n"
    )
    (out / "results.md").write_text(text)
    return text
