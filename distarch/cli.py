"""The ``distarch`` command line: every command is defined here.

Sub-commands import what they need when they run, so that ``import distarch.cli``
stays light and the pure core never pulls in the runtime.

Exit codes (every command):

* 0: done (for ``replay``: no difference; for ``goal``: accepted);
* 1: the run failed, ``replay`` found differences, a goal change was refused or the
  deployment could not be reached;
* 2: bad input: a deployment, world, goal or record file that cannot be used, or bad
  arguments. One line per problem on stderr (``<file>:<line>: <key>: <message>``),
  never a traceback;
* 130: interrupted (Ctrl-C, SIGTERM);
* 141: standard output was closed early (``distarch summary RUN | head -3``): the
  command stops quietly, as a program killed by SIGPIPE would (128 + 13).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence
from typing import Any

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_PIPE", "build_parser", "main"]

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_PIPE = 141


# -- the commands -------------------------------------------------------------------------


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
    from .runtime.deployment import load_deployment

    # The file and the host's name are checked here, so that a bad file is exit code 2
    # (as for every command), before the host's process starts its session.
    load_deployment(args.deployment).host(args.host)
    try:
        endpoints = json.loads(args.endpoints) if args.endpoints else None
    except ValueError:
        print("distarch host: --endpoints must be a JSON object", file=sys.stderr)
        return EXIT_BAD_INPUT
    return host_main(args.deployment, args.host, endpoints, args.record, args.wait_viewer)


def _run(args: argparse.Namespace) -> int:
    from .hosts.forks import release
    from .hosts.launcher import prefork

    # The hosts' processes are forked first, before the file's plugins run any code here.
    forks = prefork(args.deployment)
    try:
        return _run_forked(args, forks)
    finally:
        release(forks)


def _run_forked(args: argparse.Namespace, forks: dict[str, Any]) -> int:
    from .hosts.launcher import main as launcher_main
    from .runtime.deployment import load_deployment

    load_deployment(args.deployment)  # a bad file: one line, exit code 2
    view = None
    if args.view:
        from .view.server import foxglove_available

        if not foxglove_available():
            print("distarch run --view: needs the Foxglove SDK: pip install 'distarch[view]'",
                  file=sys.stderr)  # fmt: skip
            return EXIT_BAD_INPUT
        view = {
            "port": args.view_port,
            "page_port": args.view_page_port,
            "wait_client": args.view_wait,
        }
    return launcher_main(
        args.deployment, args.record, out=args.out, no_record=args.no_record, view=view,
        forks=forks,
    )  # fmt: skip


def _view(args: argparse.Namespace) -> int:
    import json

    from .runtime.operator import OperatorCredentials
    from .view.main import main as view_main

    if args.layout:
        from .runtime.deployment import load_deployment
        from .view.layout import write_layout

        print(f"layout: {write_layout([load_deployment(args.deployment)], args.layout)}")
        return 0

    try:
        endpoints = json.loads(args.endpoints) if args.endpoints else None
    except ValueError:
        print("distarch view: --endpoints must be a JSON object", file=sys.stderr)
        return EXIT_BAD_INPUT
    return view_main(
        args.deployment,
        connect=args.connect,
        endpoints=endpoints,
        host=args.bind,
        port=args.port,
        page_port=None if args.no_page else args.page_port,
        complete_from=args.complete_from,
        nice=args.nice,
        history=args.history,
        timeout=args.timeout,
        name=args.observer,
        credentials=OperatorCredentials(
            certificate=args.cert, private_key=args.tls_key, password=args.password
        ),
    )


def _goal(args: argparse.Namespace) -> int:
    from .runtime.deployment import load_deployment
    from .runtime.operator import OperatorCredentials, OperatorError, goal_command
    from .runtime.transport import TransportError
    from .yamlfile import load_yaml, parse_yaml

    at = getattr(args, "at_cycle", None)
    if at is not None and at < 0:
        print(f"distarch goal {args.op}: --at-cycle must be 0 or more, not {at}", file=sys.stderr)
        return EXIT_BAD_INPUT
    plan = load_deployment(args.deployment)
    spec = None
    if args.op == "add":
        if args.spec.startswith("@"):
            spec = load_yaml(args.spec[1:], what="goal file")
        else:
            spec = parse_yaml(args.spec, "--spec", what="goal entry")
        if not isinstance(spec, dict):
            print("distarch goal add: --spec must be a goal entry (a mapping)", file=sys.stderr)
            return EXIT_BAD_INPUT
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
        return EXIT_FAILED
    except TransportError as e:
        print(
            f"distarch goal {args.op}: deployment {plan.name!r} not reachable: {e}", file=sys.stderr
        )
        return EXIT_FAILED
    if args.op == "list":
        print(f"cycle {reply.cycle}: {reply.detail}")
        for g in reply.goals:
            print(f"  {g.goal:24s} {g.state:8s} on {g.host} (since cycle {g.cycle})")
    else:
        print(("ok: " if reply.ok else "refused: ") + reply.detail)
    return 0 if reply.ok else EXIT_FAILED


def _record_command(name: str) -> Any:
    """The handler ``name`` of :mod:`distarch.record.commands`, imported when it runs."""

    def run(args: argparse.Namespace) -> int:
        from .record import commands

        code: int = getattr(commands, name)(args)
        return code

    return run


# -- the parser ---------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    p = argparse.ArgumentParser(
        prog="distarch",
        description="Behavior-based robot control with mutex auctions over Zenoh.",
        epilog="exit codes: 0 done, 1 failed/refused/differences, 2 bad input,"
        " 130 interrupted, 141 output closed",
    )
    sub = p.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="run the in-process corridor example and print awards")
    demo.set_defaults(func=_demo)

    check = sub.add_parser(
        "check", help="validate a deployment file (and its world) and print its plan"
    )
    check.add_argument("deployment")
    check.set_defaults(func=_check)

    run = sub.add_parser("run", help="launch every host of a deployment on this machine")
    run.add_argument("deployment")
    run.add_argument(
        "--record",
        help="write the run record (MCAP) here (default:"
        " runs/<deployment>-<YYYYmmdd-HHMMSS>/run.mcap, or in --out)",
    )
    run.add_argument("--out", help="directory for the record and its figures")
    run.add_argument("--no-record", action="store_true", help="write no record and no figures")
    run.add_argument(
        "--view",
        action="store_true",
        help="also serve the live view on a Foxglove WebSocket (as `distarch view`)",
    )
    run.add_argument(
        "--view-port", type=int, default=8765, help="the live view's port (0: a free one)"
    )
    run.add_argument(
        "--view-page-port",
        type=int,
        default=8766,
        help="the live report page's port (0: a free one; as `distarch view --page-port`)",
    )
    run.add_argument(
        "--view-wait",
        action="store_true",
        help="start the run once a client (Foxglove, or the page) has connected to the live view",
    )
    run.set_defaults(func=_run)

    host = sub.add_parser("host", help="run one host of a deployment")
    host.add_argument("deployment")
    host.add_argument("--host", required=True, help="the host's name in the file")
    host.add_argument("--endpoints", help=argparse.SUPPRESS)  # set by `distarch run`
    host.add_argument("--record", help="(clock host) write the run record (MCAP) here")
    host.add_argument("--wait-viewer", type=float, help=argparse.SUPPRESS)  # `run --view`
    host.set_defaults(func=_host)

    view = sub.add_parser(
        "view",
        help="serve a running deployment's live view on a Foxglove WebSocket (an observer:"
        " it takes no part in the cycles)",
    )
    view.add_argument("deployment")
    view.add_argument("--connect", action="append", help="a Zenoh endpoint of the deployment")
    view.add_argument("--port", type=int, default=8765, help="the WebSocket's port (0: free)")
    view.add_argument(
        "--page-port", type=int, default=8766, help="the live report page's port (0: free)"
    )
    view.add_argument("--no-page", action="store_true", help="serve no live report page")
    view.add_argument(
        "--host", dest="bind", default="127.0.0.1", help="the address the WebSocket binds"
    )
    view.add_argument(
        "--history", type=int, default=3000, help="cycles a client that connects late is sent"
    )
    view.add_argument(
        "--timeout", type=float, default=30.0, help="seconds to wait for the deployment"
    )
    view.add_argument(
        "--as", dest="observer", metavar="NAME", help="the viewer's name (secured: an observer)"
    )
    view.add_argument("--cert", help="the viewer's TLS certificate (default: the file's)")
    view.add_argument("--tls-key", help="the viewer's TLS private key (default: the file's)")
    view.add_argument("--password", help="a file with the viewer's login password")
    view.add_argument(
        "--layout",
        metavar="OUT.json",
        help="write a Foxglove/Lichtblick layout for this deployment to OUT.json and exit",
    )
    view.add_argument("--endpoints", help=argparse.SUPPRESS)  # set by `distarch run --view`
    view.add_argument("--complete-from", help=argparse.SUPPRESS)  # the run's record, ditto
    view.add_argument("--nice", type=int, default=0, help=argparse.SUPPRESS)  # ditto
    view.set_defaults(func=_view)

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
                help="the goal entry as YAML/JSON, or @FILE (as in a deployment; registered"
                " types only)",
            )
            g.add_argument("--host", help="the behavior host to run it (default: the first)")
        if op == "remove":
            g.add_argument("name")
        if op != "list":
            g.add_argument("--at-cycle", type=int, help="the cycle it takes effect (default: next)")
    goal.set_defaults(func=_goal)

    plot = sub.add_parser("plot", help="draw a run record's path and timeline figures (PNG)")
    plot.add_argument("record", help="a run record (.mcap)")
    plot.add_argument("--out", help="directory for the figures (default: beside the record)")
    plot.set_defaults(func=_record_command("plot"))

    report = sub.add_parser(
        "report", help="write a run record as one HTML page that plays it back (no server)"
    )
    report.add_argument("record", help="a run record (.mcap)")
    report.add_argument("--out", help="the HTML file (default: the record's name with .html)")
    report.set_defaults(func=_record_command("report"))

    why = sub.add_parser("why", help="explain one cycle's award from a run record")
    why.add_argument("record", help="a run record (.mcap)")
    why.add_argument("--cycle", type=int, required=True, help="the cycle")
    why.add_argument("--mutex", help="one mutex (default: every mutex of the cycle)")
    why.set_defaults(func=_record_command("why"))

    rep = sub.add_parser(
        "replay", help="re-run a record's auctions through the core; exit 1 on any difference"
    )
    rep.add_argument("record", help="a run record (.mcap)")
    rep.set_defaults(func=_record_command("replay"))

    summ = sub.add_parser("summary", help="goals met (in order, with times), switches, path")
    summ.add_argument("record", help="a run record (.mcap)")
    summ.set_defaults(func=_record_command("summary"))

    exp = sub.add_parser(
        "experiments",
        help="rerun the paper's experiments A, B, C as processes; figures and a results table",
    )
    exp.add_argument("--deploy", default="deploy", help="the deployments' directory")
    exp.add_argument("--out", default="docs/results", help="where records and figures go")
    exp.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress on stderr (default: a status line on a terminal, a line per"
        " experiment started, goal met and run done elsewhere)",
    )
    exp.set_defaults(func=_record_command("experiments"))
    return p


# -- the entry point ----------------------------------------------------------------------


def _stdout_closed() -> int:
    """Standard output's reader went away: send what is left to /dev/null (so that the
    interpreter's last flush does not fail again) and end quietly."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass
    return EXIT_PIPE


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``distarch`` console script."""
    from .errors import DistarchError

    try:
        args = build_parser().parse_args(argv)
        try:
            code: int = args.func(args)
        except DistarchError as e:  # a bad file or setting: the message says what to fix
            print(f"distarch {args.command}: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        return _stdout_closed()
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


def _exit(code: int) -> None:
    """Leave with ``code``; skipping the interpreter's teardown if a Zenoh session was
    abandoned (its runtime, still running, can abort the process in that teardown and
    turn a clean exit code into SIGABRT)."""
    zt = sys.modules.get("distarch.runtime.zenoh_transport")
    if zt is not None and zt.abandoned_sessions():
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    _exit(main())
