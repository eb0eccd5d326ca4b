"""Scaling sweep of the runtime's cycle: behaviors x processes x mutexes x split.

For every combination of ``--behaviors`` (10, 30, 100), ``--processes`` (2, 4, 8),
``--mutexes`` (1, 3) and mutexes on one host or split over hosts (the split
only where there are several mutexes), one stub deployment is run (see
bench/deployments.py) and its cycles/s, median and p99 latency, and process CPU
per cycle (all hosts summed: the per-cycle cost) are recorded. Writes JSON and a
PNG. Slow (a few minutes at the defaults); not run by the tests but in its
``--quick`` form.

    python -m bench.scaling --out scaling.json --plot scaling.png
    python -m bench.scaling --quick --out s.json --plot s.png      # 2 tiny runs
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from bench.runtime_cycle import figures_of, machine, run_runtime  # noqa: E402


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x]


def combos(
    behaviors: list[int], processes: list[int], mutexes: list[int]
) -> list[tuple[int, int, int, bool]]:
    """(behaviors, processes, mutexes, split) to run; split only with several mutexes."""
    out = []
    for b, p, m in itertools.product(behaviors, processes, mutexes):
        out.append((b, p, m, False))
        if m > 1:
            out.append((b, p, m, True))
    return out


def plot(doc: dict[str, Any], path: Path) -> None:
    """Cycles/s and CPU per cycle against behaviors, one line per arrangement."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.8))
    series: dict[str, list[dict[str, Any]]] = {}
    acts = {r.get("act", "after_award") for r in doc["results"]}
    for r in doc["results"]:
        if r.get("error"):
            continue
        label = f"{r['processes']}p {r['mutexes']}m" + (" split" if r["split"] else "")
        if len(acts) > 1 and r.get("act", "after_award") != "with_requests":
            continue  # the grid's mode only; the extra points are in the table
        series.setdefault(label, []).append(r)
    for label, rs in sorted(series.items()):
        rs.sort(key=lambda r: r["behaviors"])
        xs = [r["behaviors"] for r in rs]
        style = "--" if "split" in label else "-"
        a.plot(xs, [r["cycles_per_s"] for r in rs], style, marker="o", label=label)
        b.plot(xs, [r["cpu_us_per_cycle_total"] / 1000 for r in rs], style, marker="o", label=label)
    a.set_xlabel("behaviors")
    a.set_ylabel("cycles/s")
    a.set_title(
        "runtime cycle rate (lockstep, stub devices"
        + (", act with_requests)" if "with_requests" in acts else ")")
    )
    b.set_xlabel("behaviors")
    b.set_ylabel("CPU ms per cycle, all hosts")
    b.set_title(f"per-cycle cost ({doc['machine']['cpus']} CPUs)")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        if len({r["behaviors"] for r in doc["results"]}) > 1:
            ax.set_xscale("log")
    a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--behaviors", type=_ints, default=[10, 30, 100])
    p.add_argument("--processes", type=_ints, default=[2, 4, 8])
    p.add_argument("--mutexes", type=_ints, default=[1, 3])
    p.add_argument("--cycles", type=int, default=600)
    p.add_argument("--warmup", type=int, default=60)
    p.add_argument(
        "--act",
        choices=["after_award", "with_requests"],
        default="after_award",
        help="the deployments' cycle.act (with_requests: commands offered with the requests)",
    )
    p.add_argument(
        "--receive",
        choices=["loop", "channels"],
        default="loop",
        help="the hosts' zenoh.receive (default: loop, as in earlier runs; channels is"
        " what a lockstep host of distarch run takes unless its file says otherwise)",
    )
    p.add_argument("--quick", action="store_true", help="2 runs of 10 behaviors, 2 processes")
    p.add_argument("--out", type=Path)
    p.add_argument("--plot", type=Path)
    args = p.parse_args(argv)
    if args.quick:
        args.behaviors, args.processes, args.mutexes = [10], [2], [2]
        args.cycles = min(args.cycles, 200)
        args.warmup = min(args.warmup, 20)
    todo = combos(args.behaviors, args.processes, args.mutexes)
    results: list[dict[str, Any]] = []
    print(
        f"{'behav':>5} {'proc':>4} {'mutex':>5} {'split':>5} {'cycles/s':>9} {'median us':>10}"
        f" {'p99 us':>9} {'CPU us/cycle':>12}"
    )
    for b, procs, m, split in todo:
        row: dict[str, Any] = {
            "behaviors": b,
            "processes": procs,
            "mutexes": m,
            "split": split,
            "act": args.act,
            "receive": args.receive,
        }
        try:
            rt, _ = run_runtime(
                procs,
                m,
                b,
                args.cycles,
                args.warmup,
                split=split,
                act=args.act,
                receive=args.receive,
            )
            row.update(figures_of(rt, "stages", "messages"))
            print(
                f"{b:5d} {procs:4d} {m:5d} {split!s:>5} {rt['cycles_per_s']:9.0f}"
                f" {rt['median_us']:10.0f} {rt['p99_us']:9.0f}"
                f" {rt['cpu_us_per_cycle_total']:12.0f}",
                flush=True,
            )
        except RuntimeError as e:
            row["error"] = str(e)
            print(f"{b:5d} {procs:4d} {m:5d} {split!s:>5} ERROR {str(e).splitlines()[0]}")
        results.append(row)
    doc = {
        "bench": "runtime_scaling",
        "machine": machine(),
        "config": {"cycles": args.cycles, "warmup": args.warmup, "mode": "lockstep"},
        "results": results,
    }
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(doc, indent=2) + "\n")
    if args.plot:
        plot(doc, args.plot)
    return 1 if any(r.get("error") for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
