"""The record's sub-commands: ``plot``, ``why``, ``replay``, ``summary``; and the
recording options of ``distarch run`` (``--out``, ``--no-record``).

``distarch.cli`` calls :func:`add_commands` when this package is installed. Bad
input (a missing, empty or corrupt record; a cycle it does not hold) is a
:class:`~distarch.record.reader.RecordError`, which the CLI prints in one line
and turns into exit code 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["add_commands"]


def _plot(args: argparse.Namespace) -> int:
    from .plot import plot_run
    from .reader import read_record

    record = read_record(args.record)
    out = Path(args.out) if args.out else Path(args.record).resolve().parent
    path, timeline = plot_run(record, out)
    print(f"path figure: {path}")
    print(f"timeline figure: {timeline}")
    return 0


def _why(args: argparse.Namespace) -> int:
    from .reader import read_record
    from .why import why

    print(why(read_record(args.record), args.cycle, args.mutex))
    return 0


def _replay(args: argparse.Namespace) -> int:
    from .reader import read_record
    from .replay import format_differences, replay

    record = read_record(args.record)
    diffs = replay(record)
    print(format_differences(record, diffs))
    return 1 if diffs else 0


def _summary(args: argparse.Namespace) -> int:
    from .reader import read_record
    from .summary import format_summary, summarize

    print(format_summary(summarize(read_record(args.record))))
    return 0


def _run(args: argparse.Namespace) -> int:
    from distarch.hosts.launcher import main as launcher_main

    return launcher_main(args.deployment, args.record, out=args.out, no_record=args.no_record)


def _experiments(args: argparse.Namespace) -> int:
    from .paper import regenerate

    print(regenerate(args.deploy, args.out))
    return 0


def add_commands(sub: Any) -> None:
    """Add ``plot``, ``why``, ``replay`` and ``summary``, and give ``run`` its
    recording options (``sub`` is the CLI's sub-parsers action)."""
    plot = sub.add_parser("plot", help="draw a run record's path and timeline figures (PNG)")
    plot.add_argument("record", help="a run record (.mcap)")
    plot.add_argument("--out", help="directory for the figures (default: beside the record)")
    plot.set_defaults(func=_plot)

    why = sub.add_parser("why", help="explain one cycle's award from a run record")
    why.add_argument("record", help="a run record (.mcap)")
    why.add_argument("--cycle", type=int, required=True, help="the cycle")
    why.add_argument("--mutex", help="one mutex (default: every mutex of the cycle)")
    why.set_defaults(func=_why)

    rep = sub.add_parser(
        "replay", help="re-run a record's auctions through the core; exit 1 on any difference"
    )
    rep.add_argument("record", help="a run record (.mcap)")
    rep.set_defaults(func=_replay)

    summ = sub.add_parser("summary", help="goals met (in order, with times), switches, path")
    summ.add_argument("record", help="a run record (.mcap)")
    summ.set_defaults(func=_summary)

    exp = sub.add_parser(
        "experiments",
        help="rerun the paper's experiments A, B, C as processes; figures and a results table",
    )
    exp.add_argument("--deploy", default="deploy", help="the deployments' directory")
    exp.add_argument("--out", default="docs/results", help="where records and figures go")
    exp.set_defaults(func=_experiments)

    run = sub.choices.get("run")
    if run is not None:
        for action in run._actions:
            if action.dest == "record":
                action.help = (
                    "write the run record (MCAP) here (default:"
                    " runs/<deployment>-<YYYYmmdd-HHMMSS>/run.mcap, or in --out)"
                )
        run.add_argument("--out", help="directory for the record and its figures")
        run.add_argument("--no-record", action="store_true", help="write no record and no figures")
        run.set_defaults(func=_run)
    host = sub.choices.get("host")
    if host is not None:
        for action in host._actions:
            if action.dest == "record":
                action.help = "(clock host) write the run record (MCAP) here"
