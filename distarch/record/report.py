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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .reader import CycleRecord, Record
from .schema import MetaRecord
from .why import explain_cycle

__all__ = [
    "ReportModel",
    "activation_plot",
    "render_page",
    "report_data",
    "world_drawing",
    "write_report",
]

# Behaviors get colours from this palette in order of first appearance (matplotlib's
# tab10, so the page and the PNG figures read alike).
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)  # fmt: skip


def world_drawing(world: str | None) -> dict[str, Any] | None:
    """A world file's geometry for drawing, or ``None`` (no world file, or unreadable)."""
    if not world or not Path(world).is_file():
        return None
    try:
        from sim.config import load_world_config
    except ImportError:  # the simulator is not installed beside distarch
        return None
    try:
        cfg = load_world_config(world)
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


class ReportModel:
    """What the page draws, built one cycle at a time (the report's whole record, or the
    live page's cycles as they come): each cycle's entry, and the page's head (every
    mutex with the behaviors that bid there, their colours, the plotted mutex)."""

    def __init__(self, meta: MetaRecord) -> None:
        self.meta = meta
        self.entries: list[dict[str, Any]] = []
        self._bidders: dict[str, dict[str, None]] = {m: {} for m in meta.mutexes}
        self._auctioned: dict[str, None] = {}
        self._colours: dict[str, str] = {}
        self._world: dict[str, Any] | None = None
        self._world_read = False
        self.version = 0
        """Bumped whenever :meth:`head` would change (a mutex or a behavior first seen)."""

    def add(self, c: CycleRecord, *, keep: bool = True) -> dict[str, Any]:
        """Cycle ``c``'s entry (kept in :attr:`entries` unless ``keep`` is false)."""
        new = False
        for m, a in c.auctions.items():
            if m not in self._auctioned:
                self._auctioned[m] = None
                new = True
            bs = self._bidders.setdefault(m, {})
            for b in a.bids:
                if b.behavior not in bs:
                    bs[b.behavior] = None
                    new = True
        for m, cmd in c.applied.items():
            bs = self._bidders.setdefault(m, {})
            if cmd.behavior not in bs:
                bs[cmd.behavior] = None
                new = True
        if new:
            self.version += 1
            # Colours in order of first appearance, mutex by mutex.
            for bs in self._bidders.values():
                for name in bs:
                    if name not in self._colours:
                        self._colours[name] = PALETTE[len(self._colours) % len(PALETTE)]
        entry = {
            "cycle": c.cycle,
            "t": c.t,
            "pose": None if c.pose is None else [c.pose.x, c.pose.y, c.pose.yaw],
            "applied": {m: cmd.behavior for m, cmd in c.applied.items()},
            "awards": {m: _award(a) for m, a in c.auctions.items()},
            "events": [f"{e.goal} {e.event.value}" for e in c.events],
            "why": explain_cycle(self.meta.deployment, c),
        }
        if keep:
            self.entries.append(entry)
        return entry

    @property
    def mutexes(self) -> list[str]:
        """Mutexes with an auction, the file's order first (as :attr:`Record.mutexes`)."""
        order = dict.fromkeys(self.meta.mutexes)
        order.update(self._auctioned)
        return [m for m in order if m in self._auctioned]

    @property
    def plot_mutex(self) -> str | None:
        ms = self.mutexes
        return None if not ms else "motor" if "motor" in ms else ms[0]

    @property
    def world(self) -> dict[str, Any] | None:
        """The world's drawing (its file read once)."""
        if not self._world_read:
            self._world = world_drawing(self.meta.world)
            self._world_read = True
        return self._world

    def head(self) -> dict[str, Any]:
        """The page's data beside the cycles."""
        return {
            "deployment": self.meta.deployment,
            "world": self.world,
            "mutexes": {
                m: list(bs) for m, bs in self._bidders.items() if bs or m in self._auctioned
            },
            "colours": dict(self._colours),
            "plot_mutex": self.plot_mutex,
        }


def report_data(record: Record) -> dict[str, Any]:
    """Everything the page draws, as plain JSON-able data."""
    model = ReportModel(record.meta)
    for c in record.cycles:
        model.add(c)
    return {
        **model.head(),
        "complete": record.complete,
        "end": None if record.end is None else record.end.model_dump(mode="json"),
        "cycles": model.entries,
    }


def activation_plot(
    cycles: Sequence[CycleRecord], mutex: str | None, colours: dict[str, str]
) -> dict[str, Any]:
    """The activation levels at ``mutex`` over time, as an inline SVG (matplotlib), and
    where its axes lie (fractions of the figure, and the time span), so the page can
    draw its cursor over it."""
    if mutex is None or not cycles:
        return {"svg": "", "axes": None, "t": None}
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ts = [c.t for c in cycles]
    series: dict[str, list[float]] = {}
    for i, c in enumerate(cycles):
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


def render_page(data: dict[str, Any], plot_svg: str, title: str) -> str:
    """The page: ``data`` (see :func:`report_data`; with ``"live": true``, the page
    connects to ``/live`` on the server it came from for its cycles) and the plot."""
    # JSON inside <script>: "</" would end the element early, so it is escaped.
    blob = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    parts = {"TITLE": html.escape(title), "PLOT": plot_svg, "DATA": blob}
    # One pass: text put in (a behavior's name in the plot, say) is never re-substituted.
    template = (Path(__file__).parent / "report.html").read_text(encoding="utf-8")
    return re.sub(r"@(TITLE|PLOT|DATA)@", lambda m: parts[m.group(1)], template)


def write_report(record: Record, out: str | Path) -> Path:
    """Write the page for ``record`` to ``out``; returns its path."""
    data = report_data(record)
    plot = activation_plot(record.cycles, data["plot_mutex"], data["colours"])
    data["plot"] = {"axes": plot["axes"], "t": plot["t"]}
    page = render_page(data, plot["svg"], f"distarch report: {record.deployment}")
    path = Path(out)
    path.write_text(page, encoding="utf-8")
    return path
