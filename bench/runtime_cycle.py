"""The runtime's cycle beside the bare messaging cycle, measured in the same run.

Runtime: a deployment of stub devices (bench/stubs.py, no physics) over
``--processes`` OS processes (default 4: one device/mutex/clock host ``dev`` and
3 behavior hosts), ``--mutexes`` mutexes (3) and ``--behaviors`` behaviors (10),
lockstep, each host distarch's own ``Host`` over ``ZenohTransport`` in the
instrumented driver of bench/harness.py. Latency of a cycle: the clock's tick
publication to its cycle report.

Bare: bench/bare_cycle.py's cycle (coordinator tick, each worker bids, the
coordinator awards, each worker acks) with as many processes (``--processes - 1``
workers), in its ``callback`` and ``asyncio`` variants and, for reference, its
``transport`` variant (distarch's ZenohTransport, no host logic) and its ``channel``
variant (each process's main thread blocked on Zenoh's FIFO channels: no Python on
Zenoh's threads, the floor of a process that takes its messages in Python).

The headline figure is runtime cycles/s over bare asyncio cycles/s (issue 4's
target: at least 0.70). Each round runs every variant once, in turn; the summary
takes the median over rounds.

    python -m bench.runtime_cycle --quick --out runtime.json
    python -m bench.runtime_cycle --cycles 3000 --rounds 3 --out runtime.json --plot runtime.png
    python -m bench.runtime_cycle --quick --profile --out runtime.json   # + py-spy profile
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import sys
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from bench import bare_cycle  # noqa: E402
from bench.deployments import stub_deployment  # noqa: E402
from bench.harness import (  # noqa: E402
    SWITCHES,
    SYSTEM,
    analyse,
    codec_costs,
    run_deployment,
    summarise_profile,
)

BARE_VARIANTS = ("callback", "asyncio", "transport", "channel")
# The runtime in both act modes (cycle.act): the paper's order (tick, requests,
# awards, commands: 4 hops like the bare cycle) and commands offered with the
# requests (tick, requests: 2 hops).
# With --receive channels|both, each also with zenoh.receive: channels (the hosts take
# their messages on their own thread, blocking on Zenoh's channels).
RUNTIME_VARIANTS = ("runtime", "offered", "channels", "offered_channels")
RUNTIME_ACT = {
    "runtime": "after_award",
    "offered": "with_requests",
    "channels": "after_award",
    "offered_channels": "with_requests",
}
RUNTIME_RECEIVE = {
    "runtime": "loop",
    "offered": "loop",
    "channels": "channels",
    "offered_channels": "channels",
}
RUNTIME_LABELS = {
    "runtime": "runtime",
    "offered": "runtime offered",
    "channels": "runtime channels",
    "offered_channels": "offered channels",
}
# Each channels variant against its loop twin of the same round.
CHANNEL_TWINS = (("channels", "runtime"), ("offered_channels", "offered"))
TARGET = 0.70  # issue 4: the runtime at >= 70 % of the bare (asyncio) cycle's rate


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    try:
        zv = metadata.version("eclipse-zenoh")
    except metadata.PackageNotFoundError:
        zv = "?"
    return {
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "zenoh": zv,
        # Other work on the machine skews every figure; the same run keeps the ratio fair.
        "loadavg_1min": os.getloadavg()[0],
    }


def run_runtime(
    processes: int,
    mutexes: int,
    behaviors: int,
    cycles: int,
    warmup: int,
    *,
    split: bool = False,
    act: str = "after_award",
    profile_hosts: tuple[str, ...] = (),
    workdir: Path | None = None,
    attempts: int = 2,
    receive: str = "loop",
) -> tuple[dict[str, Any], Any]:
    """One runtime run: the analysis (see ``bench.harness.analyse``) and the raw run.

    ``act``: the deployment's ``cycle.act`` (``after_award``, the paper's order;
    ``with_requests``, commands offered with the requests). ``receive``: the
    deployment's ``zenoh.receive`` (``loop`` or ``channels``).
    """
    spec = stub_deployment(
        processes=processes,
        mutexes=mutexes,
        behaviors=behaviors,
        split=split,
        cycles=warmup + cycles,
        cycle={"act": act},
    )
    spec["zenoh"] = {**spec.get("zenoh", {}), "receive": receive}
    # Generous: start-up, plus 50 ms a cycle (10x slower than measured here).
    timeout = 60.0 + 0.05 * (warmup + cycles) * (3 if profile_hosts else 1)
    failures: list[str] = []
    for _attempt in range(attempts):
        try:
            run = run_deployment(
                spec, timeout=timeout, workdir=workdir, profile_hosts=profile_hosts
            )
            break
        except RuntimeError as e:  # a host failed or the run stalled: note it, retry
            failures.append(str(e))
            print(
                f"runtime run failed, {'retrying' if _attempt + 1 < attempts else 'giving up'}:"
                f" {str(e).splitlines()[0]}",
                file=sys.stderr,
            )
    else:
        raise RuntimeError(f"runtime run failed {attempts} times:\n" + "\n".join(failures))
    res = analyse(run, warmup)
    res["failed_attempts"] = failures
    res.update(processes=processes, mutexes=mutexes, behaviors=behaviors, split=split, act=act)
    return res, run


#: The figures of a runtime run that the benchmarks keep (the analysis has more).
RUN_FIGURES = (
    "cycles",
    "cycles_per_s",
    "median_us",
    "p99_us",
    "cpu_us_per_cycle",
    "cpu_us_per_cycle_total",
    "thread_cpu_us_per_cycle",
    "failed_attempts",
)


def figures_of(rt: dict[str, Any], *extra: str) -> dict[str, Any]:
    """:data:`RUN_FIGURES` (and ``extra`` keys) of an analysed runtime run."""
    return {k: rt[k] for k in (*RUN_FIGURES, *extra)}


def run_bare(variant: str, workers: int, cycles: int, warmup: int) -> dict[str, Any]:
    """One bare_cycle variant (all-to-all off); errors are reported, not raised."""
    try:
        r = bare_cycle.run_variant(variant, workers, False, cycles, warmup)
    except TimeoutError as e:
        r = bare_cycle.Result(variant, False, workers, 0, 0.0, 0.0, 0.0, 0.0, error=str(e))
    return asdict(r)


def _med(xs: list[float]) -> float:
    return statistics.median(xs) if xs else 0.0


def summarise(rounds: list[dict[str, Any]]) -> dict[str, Any]:
    """Medians over rounds and the headline ratios."""
    out: dict[str, Any] = {}
    for name in RUNTIME_VARIANTS:
        rt = [r[name] for r in rounds if name in r]
        if rt:
            out[f"{name}_cycles_per_s"] = _med([r["cycles_per_s"] for r in rt])
            out[f"{name}_median_us"] = _med([r["median_us"] for r in rt])
            out[f"{name}_p99_us"] = _med([r["p99_us"] for r in rt])
            out[f"{name}_cpu_us_per_cycle_total"] = _med([r["cpu_us_per_cycle_total"] for r in rt])
    for ch, loop in CHANNEL_TWINS:
        pairs = [(r[ch], r[loop]) for r in rounds if ch in r and loop in r]
        if pairs and all(b["cpu_us_per_cycle_total"] for _, b in pairs):
            out[f"{ch}_over_loop_cpu"] = _med(
                [a["cpu_us_per_cycle_total"] / b["cpu_us_per_cycle_total"] for a, b in pairs]
            )
            out[f"{ch}_over_loop_rate"] = _med(
                [a["cycles_per_s"] / b["cycles_per_s"] for a, b in pairs]
            )
    for v in BARE_VARIANTS:
        got = [r["bare"][v] for r in rounds if v in r["bare"] and not r["bare"][v]["error"]]
        if not got:
            continue
        out[f"bare_{v}_cycles_per_s"] = _med([g["cycles_per_s"] for g in got])
        out[f"bare_{v}_median_us"] = _med([g["median_us"] for g in got])
        out[f"bare_{v}_p99_us"] = _med([g["p99_us"] for g in got])
    for v in BARE_VARIANTS:
        base = out.get(f"bare_{v}_cycles_per_s")
        if base:
            if "runtime_cycles_per_s" in out:
                out[f"ratio_vs_{v}"] = out["runtime_cycles_per_s"] / base
            if "offered_cycles_per_s" in out:
                out[f"offered_ratio_vs_{v}"] = out["offered_cycles_per_s"] / base
    out["target_ratio_vs_asyncio"] = TARGET
    out["meets_target"] = out.get("ratio_vs_asyncio", 0.0) >= TARGET
    out["offered_meets_target"] = out.get("offered_ratio_vs_asyncio", 0.0) >= TARGET
    return out


def print_table(rounds: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    print(f"{'round':>5} {'variant':18} {'cycles/s':>9} {'median us':>10} {'p99 us':>9}")
    for i, r in enumerate(rounds):
        for v, b in r["bare"].items():
            if b["error"]:
                print(f"{i:5d} {'bare ' + v:18} ERROR {b['error']}")
            else:
                print(
                    f"{i:5d} {'bare ' + v:18} {b['cycles_per_s']:9.0f} {b['median_us']:10.0f}"
                    f" {b['p99_us']:9.0f}"
                )
        for name in RUNTIME_VARIANTS:
            if name not in r:
                continue
            rt = r[name]
            print(
                f"{i:5d} {RUNTIME_LABELS[name]:18} {rt['cycles_per_s']:9.0f}"
                f" {rt['median_us']:10.0f} {rt['p99_us']:9.0f}"
            )
    print()
    for prefix, name in (("", "runtime"), ("offered_", "offered")):
        for v in BARE_VARIANTS:
            if f"{prefix}ratio_vs_{v}" in summary:
                print(
                    f"{RUNTIME_LABELS[name]:18} / bare {v:10}"
                    f" {summary[f'{prefix}ratio_vs_{v}']:6.1%}"
                )
    for ch, loop in CHANNEL_TWINS:
        if f"{ch}_over_loop_cpu" in summary:
            print(
                f"{RUNTIME_LABELS[ch]:18} / {RUNTIME_LABELS[loop]}: CPU per cycle"
                f" {summary[f'{ch}_over_loop_cpu']:.2f}x, cycles/s"
                f" {summary[f'{ch}_over_loop_rate']:.2f}x (medians of the rounds' ratios)"
            )
    for prefix, name in (("", "runtime"), ("offered_", "offered")):
        if f"{prefix}ratio_vs_asyncio" in summary:
            print(
                f"issue 4 target: {RUNTIME_LABELS[name]} >= {TARGET:.0%} of bare asyncio:"
                f" {'met' if summary[f'{prefix}meets_target'] else 'NOT met'}"
            )


def print_breakdown(rt: dict[str, Any], codec: dict[str, Any]) -> None:
    print("\nwhere a runtime cycle goes (clock host milestones, medians, us):")
    for k, v in rt["stages"].items():
        print(f"  {k:46} {v:8.0f}")
    print("per behavior host (medians, us):")
    names = list(next(iter(rt["behavior_hosts"].values()), {}))
    hosts = list(rt["behavior_hosts"])
    print(f"  {'':46}" + "".join(f"{h:>9}" for h in hosts))
    for k in names:
        vals = "".join(f"{rt['behavior_hosts'][h].get(k, 0.0):9.0f}" for h in hosts)
        print(f"  {k:46}{vals}")
    print("messages (median bytes; per message: publish call, host handler = decode, us):")
    for k, m in rt["messages"].items():
        print(
            f"  {k:10} {m['bytes']:7.0f} B  x{m['sent_per_cycle']:.0f} sent"
            f" x{m['delivered_per_cycle']:.0f} delivered/cycle  publish {m['publish_us']:5.0f}"
            f"  handler {m['handler_us']:5.0f}"
        )
    cpu = rt["cpu_us_per_cycle"]
    print(
        "process CPU per cycle (all threads, us): "
        + "  ".join(f"{h} {v:.0f}" for h, v in cpu.items())
        + f"  total {rt['cpu_us_per_cycle_total']:.0f}"
        f" on {os.cpu_count()} CPUs"
    )
    for h, groups in rt.get("thread_cpu_us_per_cycle", {}).items():
        cpu_of = {
            g: v
            for g, v in groups.items()
            if not g.startswith(SWITCHES) and not g.startswith(SYSTEM)
        }
        system = {g[len(SYSTEM) :]: v for g, v in groups.items() if g.startswith(SYSTEM)}
        top = sorted(cpu_of.items(), key=lambda kv: -kv[1])
        switches = {g[len(SWITCHES) :]: v for g, v in groups.items() if g.startswith(SWITCHES)}
        print(
            f"  {h} by thread: "
            + "  ".join(f"{g} {v:.0f}" for g, v in top if v >= 1)
            + ";  of it in the kernel: "
            + "  ".join(f"{g} {v:.0f}" for g, v in sorted(system.items()) if v >= 1)
            + ";  switches/cycle: "
            + "  ".join(f"{g} {v:.1f}" for g, v in sorted(switches.items()) if v >= 0.05)
        )
    print("codec, one real message each, in this process (us):")
    for k, c in codec.items():
        print(
            f"  {k:10} {c['bytes']:6d} B  decode {c['decode_us']:6.1f}"
            f" (msgpack {c['of_which_msgpack_us']:5.1f})  encode {c['encode_us']:6.1f}"
        )


def plot(doc: dict[str, Any], path: Path) -> None:
    """Cycles/s of every variant, and the runtime cycle's clock milestones."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = doc["summary"]
    labels = [f"bare {v}" for v in BARE_VARIANTS if f"bare_{v}_cycles_per_s" in s]
    values = [s[f"bare_{v}_cycles_per_s"] for v in BARE_VARIANTS if f"bare_{v}_cycles_per_s" in s]
    nbare = len(values)
    for name in RUNTIME_VARIANTS:
        if f"{name}_cycles_per_s" in s:
            labels.append(RUNTIME_LABELS[name])
            values.append(s[f"{name}_cycles_per_s"])
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
    a.bar(labels, values, color=["#888"] * nbare + ["#c33", "#e83"][: len(values) - nbare])
    a.set_ylabel("cycles/s")
    cfg = doc["config"]
    a.set_title(
        f"{cfg['processes']} processes, {cfg['mutexes']} mutexes, {cfg['behaviors']} behaviors"
    )
    for i, v in enumerate(values):
        a.text(i, v, f"{v:.0f}", ha="center", va="bottom")
    last = doc["rounds"][-1]
    stages = last.get("runtime", last.get("offered", {}))["stages"]
    left = 0.0
    for k, v in stages.items():
        b.barh([0], [v], left=left, label=k)
        left += v
    b.set_yticks([])
    b.set_xlabel("us (medians of the clock host's milestones)")
    b.set_title("one runtime cycle")
    b.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cycles", type=int, default=None, help="measured cycles per variant")
    p.add_argument("--warmup", type=int, default=None)
    p.add_argument("--rounds", type=int, default=None)
    p.add_argument("--quick", action="store_true", help="1 round of 1000 cycles (under a minute)")
    p.add_argument("--processes", type=int, default=4)
    p.add_argument("--mutexes", type=int, default=3)
    p.add_argument("--behaviors", type=int, default=10)
    p.add_argument("--split", action="store_true", help="spread the mutexes over hosts")
    p.add_argument(
        "--act",
        choices=("both", "after_award", "with_requests"),
        default="both",
        help="which act modes of the runtime to run (default: both)",
    )
    p.add_argument(
        "--receive",
        choices=("both", "loop", "channels"),
        default="loop",
        help="the hosts' zenoh.receive: loop (default), channels, or both side by side",
    )
    p.add_argument("--out", type=Path, help="write JSON here")
    p.add_argument("--plot", type=Path, help="write a PNG here")
    p.add_argument(
        "--profile",
        action="store_true",
        help="one more runtime run with py-spy on the clock host and b0",
    )
    p.add_argument("--profile-dir", type=Path, help="keep py-spy's raw stacks here")
    args = p.parse_args(argv)
    quick_cycles, quick_warmup, quick_rounds = 1000, 100, 1
    cycles = args.cycles or (quick_cycles if args.quick else 3000)
    warmup = args.warmup if args.warmup is not None else (quick_warmup if args.quick else 200)
    rounds_n = args.rounds or (quick_rounds if args.quick else 3)
    workers = args.processes - 1

    rounds: list[dict[str, Any]] = []
    codec: dict[str, Any] = {}
    for i in range(rounds_n):
        bare = {v: run_bare(v, workers, cycles, warmup) for v in BARE_VARIANTS}
        rnd: dict[str, Any] = {"bare": bare}
        for name in RUNTIME_VARIANTS:
            if args.act not in ("both", RUNTIME_ACT[name]):
                continue
            if args.receive not in ("both", RUNTIME_RECEIVE[name]):
                continue
            rt, run = run_runtime(
                args.processes,
                args.mutexes,
                args.behaviors,
                cycles,
                warmup,
                split=args.split,
                act=RUNTIME_ACT[name],
                receive=RUNTIME_RECEIVE[name],
            )
            if i == 0 and name == "runtime":
                codec = codec_costs(run)
            rnd[name] = rt
        rounds.append(rnd)
    summary = summarise(rounds)
    doc: dict[str, Any] = {
        "bench": "runtime_cycle",
        "machine": machine(),
        "config": {
            "processes": args.processes,
            "mutexes": args.mutexes,
            "behaviors": args.behaviors,
            "split": args.split,
            "cycles": cycles,
            "warmup": warmup,
            "rounds": rounds_n,
            "mode": "lockstep",
            "receive": args.receive,
        },
        "summary": summary,
        "rounds": rounds,
        "codec": codec,
    }
    if args.profile:
        rt, run = run_runtime(
            args.processes,
            args.mutexes,
            args.behaviors,
            cycles,
            warmup,
            split=args.split,
            act="with_requests" if args.act == "with_requests" else "after_award",
            profile_hosts=("dev", "b0"),
            receive="channels" if args.receive == "channels" else "loop",
        )
        doc["profile"] = {
            "note": "py-spy record --nonblocking --rate 500, whole process; its own run",
            "runtime": {k: rt[k] for k in ("cycles_per_s", "median_us", "p99_us")},
            "hosts": {h: summarise_profile(f) for h, f in run.profiles.items()},
        }
        if args.profile_dir:
            args.profile_dir.mkdir(parents=True, exist_ok=True)
            for h, f in run.profiles.items():
                if f.exists():
                    shutil.copy(f, args.profile_dir / f"{h}.pyspy.txt")

    print_table(rounds, summary)
    for name in RUNTIME_VARIANTS:
        if name in rounds[-1]:
            print(f"\n== {RUNTIME_LABELS[name]} (act: {RUNTIME_ACT[name]}) ==")
            print_breakdown(rounds[-1][name], codec if name == "runtime" else {})
    if "profile" in doc:
        for h, prof in doc["profile"]["hosts"].items():
            print(f"\npy-spy, host {h} ({prof['samples']} samples, inclusive shares):")
            for g, share in prof["groups_inclusive"].items():
                print(f"  {g:34} {share:6.1%}")
            print("  top self:")
            for t in prof["top_self"][:12]:
                print(f"    {t['share']:6.1%} {t['frame']}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(doc, indent=2) + "\n")
    if args.plot:
        plot(doc, args.plot)
    errors = [b for r in rounds for b in r["bare"].values() if b["error"]]
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
