"""The ``distarch`` command line.

Sub-commands import what they need when they run, so that ``import distarch.cli``
stays light and the pure core never pulls in the runtime.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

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


def _goal(args: argparse.Namespace) -> int:
    import yaml

    from .runtime.deployment import load_deployment
    from .runtime.operator import OperatorCredentials, OperatorError, goal_command
    from .runtime.transport import TransportError

    plan = load_deployment(args.deployment)
    spec = None
    if args.op == "add":
        text = Path(args.spec[1:]).read_text() if args.spec.startswith("@") else args.spec
        spec = yaml.safe_load(text)
        if not isinstance(spec, dict):
            print("distarch goal add: --spec must be a goal entry (a mapping)", file=sys.stderr)
            return 2
    try:
        reply = goal_command(
            plan,
            args.op,
            connect=args.connect,
            spec=spec,
            goal=getattr(args, "name", None),
            host=getattr(args, "host", None),
            cycle=getattr(args, "at_cycle", None),
            timeout=args.timeout,
            name=args.operator,
            credentials=OperatorCredentials(
                signing_key=args.signing_key,
                certificate=args.cert,
                private_key=args.tls_key,
                password=args.password,
            ),
        )
    except OperatorError as e:
        print(f"distarch goal {args.op}: {e}", file=sys.stderr)
        return 1
    except TransportError as e:
        print(
            f"distarch goal {args.op}: deployment {plan.name!r} not reachable: {e}", file=sys.stderr
        )
        return 1
    if args.op == "list":
        print(f"cycle {reply.cycle}: {reply.detail}")
        for g in reply.goals:
            print(f"  {g.goal:24s} {g.state:8s} on {g.host} (since cycle {g.cycle})")
    else:
        print(("ok: " if reply.ok else "refused: ") + reply.detail)
    return 0 if reply.ok else 1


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
    goal = sub.add_parser("goal", help="add, remove or list the goals of a running deployment")
    gsub = goal.add_subparsers(dest="op", required=True)
    for op, text in (("add", "add a goal"), ("remove", "remove a goal"), ("list", "list goals")):
        g = gsub.add_parser(op, help=text)
        g.add_argument("deployment")
        g.add_argument("--connect", action="append", help="a Zenoh endpoint of the deployment")
        g.add_argument("--timeout", type=float, default=10.0)
        g.add_argument(
            "--as",
            dest="operator",
            metavar="NAME",
            help="the operator's name (secured deployments: one of the file's operators)",
        )
        g.add_argument("--signing-key", help="the operator's signing key (default: the file's)")
        g.add_argument("--cert", help="the operator's TLS certificate (default: the file's)")
        g.add_argument("--tls-key", help="the operator's TLS private key (default: the file's)")
        g.add_argument("--password", help="a file with the operator's login password")
        if op == "add":
            g.add_argument(
                "--spec",
                required=True,
                help="the goal entry as YAML/JSON, or @FILE (as in a deployment)",
            )
            g.add_argument("--host", help="the behavior host to run it (default: the first)")
        if op == "remove":
            g.add_argument("name")
        if op != "list":
            g.add_argument("--at-cycle", type=int, help="the cycle it takes effect (default: next)")
    goal.set_defaults(func=_goal)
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
