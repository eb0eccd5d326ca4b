"""The ``distarch`` command line.

Sub-commands import what they need when they run, so that ``import distarch.cli``
stays light and the pure core never pulls in the runtime.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["main"]


def _demo(args: argparse.Namespace) -> int:
    from .examples.corridor import main as corridor_main

    return corridor_main()


def _check(args: argparse.Namespace) -> int:
    from .runtime.deployment import load_deployment

    print(load_deployment(args.deployment).describe())
    return 0


def _host(args: argparse.Namespace) -> int:
    import json

    from .hosts.process import main as host_main

    endpoints = json.loads(args.endpoints) if args.endpoints else None
    return host_main(args.deployment, args.host, endpoints, args.record)


def _run(args: argparse.Namespace) -> int:
    from .hosts.launcher import main as launcher_main

    return launcher_main(args.deployment, args.record)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    p = argparse.ArgumentParser(
        prog="distarch",
        description="Behavior-based robot control with mutex auctions over Zenoh.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="run the in-process corridor example and print awards")
    demo.set_defaults(func=_demo)
    check = sub.add_parser("check", help="validate a deployment file and print its plan")
    check.add_argument("deployment")
    check.set_defaults(func=_check)
    run = sub.add_parser("run", help="launch every host of a deployment on this machine")
    run.add_argument("deployment")
    run.add_argument("--record", help="write each cycle's awards to this JSON-lines file")
    run.set_defaults(func=_run)
    host = sub.add_parser("host", help="run one host of a deployment")
    host.add_argument("deployment")
    host.add_argument("--host", required=True, help="the host's name in the file")
    host.add_argument("--endpoints", help=argparse.SUPPRESS)  # set by `distarch run`
    host.add_argument("--record", help="(clock host) write each cycle's awards as JSON lines")
    host.set_defaults(func=_host)
    _add_optional(sub, "distarch.record.commands")
    return p


def _add_optional(sub: argparse._SubParsersAction[argparse.ArgumentParser], module: str) -> None:
    """Let a sub-package add its own sub-commands (``add_commands(sub)``) if present."""
    import importlib

    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name != module and not module.startswith(str(e.name)):
            raise
        return
    mod.add_commands(sub)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``distarch`` console script."""
    args = build_parser().parse_args(argv)
    from .errors import DistarchError

    try:
        code: int = args.func(args)
    except DistarchError as e:  # a bad file or setting: the message says what to fix
        print(f"distarch {args.command}: {e}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":
    sys.exit(main())
