"""The paper's three experiments, rerun and tabulated: ``distarch experiments``.

Runs ``deploy/visit-two-targets.yaml`` (A), ``deploy/time-critical.yaml`` (B) and
``deploy/goal-discovery.yaml`` (C) with every host an OS process (``distarch run``),
records each, draws its path and timeline figures, and writes a results table
beside them (``results.md``) comparing the outcomes with what the paper reports.
The README's results section is this table and these figures.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from .plot import plot_run
from .reader import read_record
from .replay import replay
from .summary import Summary, summarize

__all__ = ["EXPERIMENTS", "Experiment", "regenerate", "results_table"]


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


def _row(e: Experiment, s: Summary, differences: int, figures: str) -> str:
    order = ", ".join(f"{m.goal} {m.t:.1f} s" for m in s.met) or "none"
    ok = tuple(m.goal for m in s.met)[: len(e.expected)] == e.expected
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


def regenerate(deploy_dir: str | Path, out_dir: str | Path) -> str:
    """Run, record and plot the three experiments; write and return ``results.md``."""
    deploy = Path(deploy_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for e in EXPERIMENTS:
        d = out / e.key
        record_path = d / "run.mcap"
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "distarch.cli",
                "run",
                str(deploy / e.deployment),
                "--record",
                str(record_path),
                "--out",
                str(d),
            ],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"experiment {e.key} failed:\n{proc.stderr[-2000:]}")
        record = read_record(record_path)
        path_png, timeline_png = plot_run(record, d)
        rel = [p.relative_to(out).as_posix() for p in (path_png, timeline_png)]
        rows.append(
            _row(
                e, summarize(record), len(replay(record)), f"[path]({rel[0]}), [timeline]({rel[1]})"
            )
        )
    text = (
        "Regenerate with `distarch experiments` (every host an OS process, lockstep,"
        " step 0.1 s).\n\n" + results_table(rows) + "\n"
    )
    (out / "results.md").write_text(text)
    return text
