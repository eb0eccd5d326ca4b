"""What the record's sub-commands do: ``plot``, ``report``, ``why``, ``replay``, ``summary``,
``experiments`` (their arguments are defined with every other command's in
:mod:`distarch.cli`, which calls these). Bad
input (a missing, empty or corrupt record; a cycle it does not hold) is a
:class:`~distarch.record.reader.RecordError`, which the CLI prints in one line
and turns into exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["experiments", "plot", "replay", "report", "summary", "why"]


def plot(args: argparse.Namespace) -> int:
    from .plot import plot_run
    from .reader import read_record

    record = read_record(args.record)
    out = Path(args.out) if args.out else Path(args.record).resolve().parent
    path, timeline = plot_run(record, out)
    print(f"path figure: {path}")
    print(f"timeline figure: {timeline}")
    return 0


def report(args: argparse.Namespace) -> int:
    from .reader import read_record
    from .report import write_report

    record = read_record(args.record)
    out = Path(args.out) if args.out else Path(args.record).with_suffix(".html")
    print(f"report: {write_report(record, out)}")
    return 0


def why(args: argparse.Namespace) -> int:
    from .reader import read_record
    from .why import why

    print(why(read_record(args.record), args.cycle, args.mutex))
    return 0


def replay(args: argparse.Namespace) -> int:
    from .reader import read_record
    from .replay import format_differences, replay

    record = read_record(args.record)
    diffs = replay(record)
    print(format_differences(record, diffs))
    return 1 if diffs else 0


def summary(args: argparse.Namespace) -> int:
    from .reader import read_record
    from .summary import format_summary, summarize

    print(format_summary(summarize(read_record(args.record))))
    return 0


def experiments(args: argparse.Namespace) -> int:
    from distarch.progress import Progress

    from .paper import regenerate

    # The progress on stderr: stdout is the results table, as before.
    with Progress(sys.stderr, enabled=not args.no_progress) as progress:
        text = regenerate(args.deploy, args.out, progress)
    print(text)
    return 0
