"""Figures of a run record, as the paper draws them.

* :func:`plot_path` -- the arena, its walls and targets, and the robot's path
  coloured by the behavior that owned the motor at each point (paper Figs. 2, 4, 6).
  The world comes from the record's ``/meta`` (``world``: the simulator's world
  file, drawn with :func:`sim.render.render_png`); a record without one (the
  corridor's stub devices) gets the path on plain axes.
* :func:`plot_timeline` -- for each behavior competing for the motor, when it owned
  the motor, and below its activation level over time; then one panel per other
  mutex (the camera's) with its owners (paper Figs. 3, 5, 7). Goals met are marked.

Matplotlib (Agg) and the simulator are imported only when a figure is drawn.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .reader import CycleRecord, Record
from .summary import summarize

__all__ = ["behavior_colors", "plot_path", "plot_run", "plot_timeline"]

_PALETTE = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
)
_NONE_COLOUR = "0.6"
_NONE = "(none)"
MOTOR = "motor"


def _motor(record: Record) -> str | None:
    ms = record.mutexes
    if MOTOR in ms:
        return MOTOR
    return ms[0] if ms else None


def _participants(record: Record, mutex: str) -> list[str]:
    """Behaviors that requested or owned ``mutex``, in order of first appearance."""
    out: dict[str, None] = {}
    for c in record.cycles:
        a = c.auctions.get(mutex)
        if a is not None:
            out.update(dict.fromkeys(b.behavior for b in a.bids))
        o = c.owner(mutex)
        if o is not None:
            out[o] = None
    return list(out)


def behavior_colors(record: Record) -> dict[str, str]:
    """One colour per behavior, the same in every figure of the record: behaviors
    of the motor first (in order of appearance), then the other mutexes'."""
    names: dict[str, None] = {}
    motor = _motor(record)
    for m in ([motor] if motor else []) + [m for m in record.mutexes if m != motor]:
        names.update(dict.fromkeys(_participants(record, m)))
    return {b: _PALETTE[i % len(_PALETTE)] for i, b in enumerate(names)}


def _segments(record: Record, mutex: str, who: str) -> list[tuple[float, float]]:
    """Time spans ``(start, width)`` over which ``who`` owned ``mutex``."""
    cycles = record.cycles
    step = _step(record)
    spans: list[tuple[float, float]] = []
    for i, c in enumerate(cycles):
        if c.owner(mutex) != who:
            continue
        end = cycles[i + 1].t if i + 1 < len(cycles) else c.t + step
        if spans and math.isclose(spans[-1][0] + spans[-1][1], c.t, abs_tol=1e-9):
            spans[-1] = (spans[-1][0], end - spans[-1][0])
        else:
            spans.append((c.t, end - c.t))
    return spans


def _step(record: Record) -> float:
    ts = [c.t for c in record.cycles]
    gaps = sorted(b - a for a, b in itertools.pairwise(ts) if b > a)
    return gaps[len(gaps) // 2] if gaps else 1.0


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _title(record: Record, what: str) -> str:
    s = summarize(record)
    order = " -> ".join(f"{m.goal} ({m.t:.1f} s)" for m in s.met) or "no goal met"
    cut = "" if s.complete else " [record cut short]"
    return f"{record.deployment}: {what}{cut}\n{order}"


def plot_path(
    record: Record, out: str | Path, *, colors: Mapping[str, str] | None = None, dpi: int = 120
) -> Path:
    """The robot's path coloured by the motor's owner, over the world; returns ``out``."""
    colours = dict(colors or behavior_colors(record))
    motor = _motor(record)
    trail: list[tuple[float, float, float, float, str | None]] = [
        (c.t, c.pose.x, c.pose.y, c.pose.yaw, c.owner(motor) if motor else None)
        for c in record.cycles
        if c.pose is not None
    ]
    title = _title(record, "path, coloured by the motor's owner")
    world = _world(record)
    if world is not None:
        from sim.render import render_png

        if trail:
            world.teleport(trail[-1][1], trail[-1][2], trail[-1][3])
        colours.setdefault(_NONE, _NONE_COLOUR)
        return render_png(world, out, trail, colours, title=title, dpi=dpi)
    return _plain_path(trail, colours, out, title, dpi)


def _world(record: Record) -> Any:
    """The record's world, loaded with the simulator, or ``None``."""
    if not record.meta.world or not Path(record.meta.world).is_file():
        return None
    try:
        from sim.world import World
    except ImportError:  # the simulator is not installed: plain axes
        return None
    return World.from_file(record.meta.world)


def _plain_path(
    trail: list[tuple[float, float, float, float, str | None]],
    colours: Mapping[str, str],
    out: str | Path,
    title: str,
    dpi: int,
) -> Path:
    plt = _pyplot()
    from matplotlib.collections import LineCollection

    fig, ax = plt.subplots(figsize=(8, 4))
    try:
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        # A robot that never left a line (the corridor's 1-D position): x against time.
        one_d = len({p[2] for p in trail}) == 1 and len({p[3] for p in trail}) == 1
        if one_d:
            trail = [(t, x, t, yaw, o) for t, x, _, yaw, o in trail]
            ax.set_ylabel("time (s)")
        if len(trail) >= 2:
            segs = [[(p[1], p[2]), (q[1], q[2])] for p, q in itertools.pairwise(trail)]
            owners = [p[4] or _NONE for p in trail[:-1]]
            cols = [colours.get(o, _NONE_COLOUR) for o in owners]
            ax.add_collection(LineCollection(segs, colors=cols, linewidths=3))
            xs = [p[1] for p in trail]
            ys = [p[2] for p in trail]
            pad = 0.1 * max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
            ax.set_xlim(min(xs) - pad, max(xs) + pad)
            ax.set_ylim(min(ys) - pad, max(ys) + pad)
            ax.plot([xs[0]], [ys[0]], marker="x", color="black", label="start")
            ax.plot([xs[-1]], [ys[-1]], marker="o", color="black", label="end")
            for o in dict.fromkeys(owners):
                ax.plot([], [], color=colours.get(o, _NONE_COLOUR), lw=3, label=o)
            ax.legend(loc="best", fontsize=8)
        else:
            ax.text(0.5, 0.5, "no poses recorded", ha="center", transform=ax.transAxes)
        path = Path(out)
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
        return path
    finally:
        plt.close(fig)


def _owner_panel(
    ax: Any, record: Record, mutex: str, colours: Mapping[str, str], step: float
) -> None:
    who = _participants(record, mutex)
    for row, b in enumerate(who):
        spans = _segments(record, mutex, b)
        ax.broken_barh(spans, (row - 0.4, 0.8), facecolors=colours.get(b, _NONE_COLOUR))
    ax.set_yticks(range(len(who)))
    ax.set_yticklabels(who, fontsize=8)
    ax.set_ylim(-0.6, max(len(who), 1) - 0.4)
    ax.invert_yaxis()
    ax.set_ylabel(f"{mutex}\nowner", fontsize=9)
    ax.grid(axis="x", alpha=0.3)


def _activation_panel(ax: Any, record: Record, mutex: str, colours: Mapping[str, str]) -> None:
    bidders: dict[str, None] = {}
    for c in record.cycles:
        a = c.auctions.get(mutex)
        if a is not None:
            bidders.update(dict.fromkeys(b.behavior for b in a.bids))
    ts = [c.t for c in record.cycles]
    for b in bidders:
        ys = [_activation(c, mutex, b) for c in record.cycles]
        ax.plot(ts, ys, color=colours.get(b, _NONE_COLOUR), lw=1.4, label=b, drawstyle="steps-post")
    ax.set_ylabel(f"{mutex}\nactivation", fontsize=9)
    # A mutex that no behavior bid for in the whole run (its goals all met, or every
    # bid withdrawn) still gets its panel, empty.
    top = max(
        (b.activation for c in record.cycles for a in [c.auctions.get(mutex)] if a for b in a.bids),
        default=0.0,
    )
    ax.set_ylim(-0.02, max(0.05, top) * 1.08)
    ax.grid(alpha=0.3)
    if bidders:
        ax.legend(loc="upper right", fontsize=7, ncol=min(3, len(bidders)))


def _activation(c: CycleRecord, mutex: str, behavior: str) -> float:
    a = c.auctions.get(mutex)
    if a is None:
        return math.nan
    for b in a.bids:
        if b.behavior == behavior:
            return b.activation
    return math.nan  # not requesting: a gap in the line


def plot_timeline(
    record: Record, out: str | Path, *, colors: Mapping[str, str] | None = None, dpi: int = 120
) -> Path:
    """Owners and activation levels over time, per mutex; returns ``out``."""
    plt = _pyplot()
    colours = dict(colors or behavior_colors(record))
    motor = _motor(record)
    others = [m for m in record.mutexes if m != motor and _participants(record, m)]
    rows: list[tuple[str, str]] = []
    if motor is not None:
        rows += [("owners", motor), ("activation", motor)]
    rows += [("owners", m) for m in others]
    heights = [
        max(1.0, 0.35 * len(_participants(record, m)) + 0.4) if kind == "owners" else 2.2
        for kind, m in rows
    ] or [1.0]
    fig, axes = plt.subplots(
        len(heights),
        1,
        sharex=True,
        figsize=(10, 1.0 + sum(heights)),
        gridspec_kw={"height_ratios": heights},
        squeeze=False,
    )
    try:
        step = _step(record)
        axs = [a[0] for a in axes]
        for ax, (kind, m) in zip(axs, rows, strict=False):
            if kind == "owners":
                _owner_panel(ax, record, m, colours, step)
            else:
                _activation_panel(ax, record, m, colours)
        s = summarize(record)
        for ax in axs:
            for g in s.met:
                ax.axvline(g.t, color="black", lw=0.8, ls="--", alpha=0.6)
        for g in s.met:
            axs[0].annotate(
                f"{g.goal} met",
                (g.t, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(2, 2),
                textcoords="offset points",
                fontsize=7,
                rotation=0,
            )
        axs[0].set_title(_title(record, "timeline of execution"), fontsize=10, pad=14)
        axs[-1].set_xlabel("time (s)")
        if record.cycles:
            axs[-1].set_xlim(record.cycles[0].t, record.cycles[-1].t + step)
        fig.tight_layout()
        path = Path(out)
        fig.savefig(path, dpi=dpi)
        return path
    finally:
        plt.close(fig)


def plot_run(record: Record, out_dir: str | Path) -> tuple[Path, Path]:
    """Both figures into ``out_dir`` (``path.png``, ``timeline.png``), same colours."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    colours = behavior_colors(record)
    return (
        plot_path(record, d / "path.png", colors=colours),
        plot_timeline(record, d / "timeline.png", colors=colours),
    )
