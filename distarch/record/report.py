"""``distarch report``: one self-contained HTML page that plays a run record back.

The page needs no server and no network: the run's data, the script and the styles
are all inside it, so it opens from disk and can be attached to an e-mail. It shows

* the world (arena, walls, boxes, targets, objects; from the record's world file, when
  it can be read) with the robot's path and the robot at the chosen cycle;
* a cycle slider and a play button;
* the ownership timeline: one row per behavior that ever bid at a mutex, filled
  where its command was applied;
* the activation levels at the motor's auction (or the first mutex's) over time,
  drawn by matplotlib as an inline SVG (a well-kept plotting library distarch already
  uses for its PNG figures), with a cursor at the chosen cycle;
* for the chosen cycle, every auction's award (winner, margin over the runner-up) and
  the full explanation that ``distarch why`` prints.

The data is embedded as JSON; the page's own script only draws it. Bad input (a
missing or corrupt record) is a :class:`~distarch.record.reader.RecordError`.
"""

from __future__ import annotations

import html
import io
import json
import math
import re
from pathlib import Path
from typing import Any

from .reader import Record
from .why import why

__all__ = ["report_data", "write_report"]

# Behaviors get colours from this palette in order of first appearance (matplotlib's
# tab10, so the page and the PNG figures read alike).
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)  # fmt: skip


def _world(record: Record) -> dict[str, Any] | None:
    """The world's geometry for drawing, or ``None`` (no world file, or unreadable)."""
    if not record.meta.world or not Path(record.meta.world).is_file():
        return None
    try:
        from sim.config import load_world_config
    except ImportError:  # the simulator is not installed beside distarch
        return None
    try:
        cfg = load_world_config(record.meta.world)
    except Exception:  # a world file changed or broken since the run: draw no world
        return None
    return {
        "name": cfg.name,
        "width": cfg.arena.width,
        "height": cfg.arena.height,
        "obstacles": [
            [[float(x), float(y)] for x, y in poly]
            for label, poly in cfg.obstacle_polygons()
            if label != "arena wall"
        ],
        "targets": [
            {"name": t.name, "color": t.color, "x": t.x, "y": t.y, "r": t.radius}
            for t in cfg.targets
        ],
        "objects": [
            {"name": o.name, "color": o.color, "x": o.x, "y": o.y, "r": o.radius}
            for o in cfg.objects
        ],
    }


def _award(a: Any) -> dict[str, Any]:
    """An auction's award in short: winner, runner-up and margin, the rule."""
    ranked = sorted(a.bids, key=lambda b: -b.activation)
    out: dict[str, Any] = {"winner": a.winner, "reason": str(getattr(a.reason, "value", a.reason))}
    if len(ranked) >= 2 and a.winner is not None:
        out["runner_up"] = ranked[1].behavior
        out["margin"] = ranked[0].activation - ranked[1].activation
    return out


def _plot_mutex(record: Record) -> str | None:
    mutexes = record.mutexes
    if not mutexes:
        return None
    return "motor" if "motor" in mutexes else mutexes[0]


def report_data(record: Record) -> dict[str, Any]:
    """Everything the page draws, as plain JSON-able data."""
    cycles = []
    bidders: dict[str, dict[str, None]] = {m: {} for m in record.mutexes}
    for c in record.cycles:
        for m, a in c.auctions.items():
            bidders.setdefault(m, {}).update(dict.fromkeys(b.behavior for b in a.bids))
        for m, cmd in c.applied.items():
            bidders.setdefault(m, {})[cmd.behavior] = None
        cycles.append(
            {
                "cycle": c.cycle,
                "t": c.t,
                "pose": None if c.pose is None else [c.pose.x, c.pose.y, c.pose.yaw],
                "applied": {m: cmd.behavior for m, cmd in c.applied.items()},
                "awards": {m: _award(a) for m, a in c.auctions.items()},
                "events": [f"{e.goal} {e.event.value}" for e in c.events],
                "why": why(record, c.cycle),
            }
        )
    names: dict[str, None] = {}
    for bs in bidders.values():
        names.update(bs)
    colours = {b: PALETTE[i % len(PALETTE)] for i, b in enumerate(names)}
    return {
        "deployment": record.deployment,
        "complete": record.complete,
        "end": None if record.end is None else record.end.model_dump(mode="json"),
        "world": _world(record),
        "mutexes": {m: list(bs) for m, bs in bidders.items()},
        "colours": colours,
        "plot_mutex": _plot_mutex(record),
        "cycles": cycles,
    }


def _activation_svg(record: Record, mutex: str | None, colours: dict[str, str]) -> dict[str, Any]:
    """The activation levels at ``mutex`` over time, as an inline SVG, and where its
    axes lie (fractions of the figure), so the page can draw its cursor over it."""
    if mutex is None or not record.cycles:
        return {"svg": "", "axes": None}
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ts = [c.t for c in record.cycles]
    series: dict[str, list[float]] = {}
    for i, c in enumerate(record.cycles):
        a = c.auctions.get(mutex)
        for b in () if a is None else a.bids:
            series.setdefault(b.behavior, [math.nan] * len(ts))[i] = b.activation
    fig, ax = plt.subplots(figsize=(9, 2.6))
    try:
        for name, ys in series.items():
            ax.plot(ts, ys, lw=1.2, label=name, color=colours.get(name))
        t0, t1 = ts[0], ts[-1] if ts[-1] > ts[0] else ts[0] + 1.0
        ax.set_xlim(t0, t1)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"activation at {mutex}")
        if series:
            ax.legend(fontsize=7, loc="upper right", ncol=min(3, len(series)))
        fig.tight_layout()
        pos = ax.get_position()
        buf = io.StringIO()
        fig.savefig(buf, format="svg")
    finally:
        plt.close(fig)
    svg = buf.getvalue()
    svg = svg[svg.index("<svg") :]  # the XML prologue and doctype are not for inline use
    return {"svg": svg, "axes": [pos.x0, pos.y0, pos.x1, pos.y1], "t": [t0, t1]}


def write_report(record: Record, out: str | Path) -> Path:
    """Write the page for ``record`` to ``out``; returns its path."""
    data = report_data(record)
    plot = _activation_svg(record, data["plot_mutex"], data["colours"])
    data["plot"] = {"axes": plot["axes"], "t": plot.get("t")}
    # JSON inside <script>: "</" would end the element early, so it is escaped.
    blob = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    parts = {
        "TITLE": html.escape(f"distarch report: {record.deployment}"),
        "PLOT": plot["svg"],
        "DATA": blob,
    }
    # One pass: text put in (a behavior's name in the plot, say) is never re-substituted.
    template = (Path(__file__).parent / "report.html").read_text(encoding="utf-8")
    page = re.sub(r"@(TITLE|PLOT|DATA)@", lambda m: parts[m.group(1)], template)
    path = Path(out)
    path.write_text(page, encoding="utf-8")
    return path
