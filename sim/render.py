"""A PNG of a world: arena, walls, targets, objects, pucks, the robot and its path.

Matplotlib is imported here only (with the non-interactive Agg backend), so the world
itself runs without it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sim.world import World

__all__ = ["render_png"]

# Colours for owners without one in ``colors_by_owner``, in order of first appearance.
_PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
            "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
_NO_OWNER = "(none)"


def render_png(
    world: World,
    path: str | Path,
    trail: Sequence[Sequence[Any]] | None = None,
    colors_by_owner: Mapping[str, str] | None = None,
    *,
    title: str | None = None,
    dpi: int = 120,
) -> Path:
    """Draw ``world`` and the robot's path into a PNG at ``path``; return the path.

    Args:
        world: the world to draw (its current robot pose and puck positions).
        path: the PNG file to write.
        trail: the path to draw: points ``(t, x, y, yaw)`` or ``(t, x, y, yaw, owner)``,
            where ``owner`` (a ``str`` or ``None``) labels the segment that starts at the
            point, e.g. the behavior that owned the motor then. Default: the world's own
            :attr:`~sim.world.World.trail`, unlabelled.
        colors_by_owner: owner label -> matplotlib colour. Owners without one get
            colours from a fixed palette; a legend names them all.
        title: the figure's title (default: the world's name).
        dpi: resolution.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, Polygon

    cfg = world.config
    points: list[Sequence[Any]] = list(world.trail) if trail is None else list(trail)
    # 8 inches wide; as tall as the arena's shape asks, up to 32 inches (a 1 x 1000 m
    # arena would otherwise ask for a figure of a million pixels' height).
    fig, ax = plt.subplots(figsize=(8, min(8 * cfg.arena.height / cfg.arena.width, 32) + 0.5))
    try:
        ax.set_aspect("equal")
        t = cfg.arena.wall_thickness
        ax.set_xlim(-t, cfg.arena.width + t)
        ax.set_ylim(-t, cfg.arena.height + t)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(title if title is not None else (cfg.name or "world"))

        for _, poly in cfg.obstacle_polygons():
            ax.add_patch(Polygon(poly, closed=True, facecolor="0.25", edgecolor="0.1", lw=0.5))
        for target in cfg.targets:
            ax.add_patch(Circle((target.x, target.y), target.radius, facecolor=target.color,
                                alpha=0.35, edgecolor=target.color, lw=1.5))
            ax.annotate(target.name, (target.x, target.y), ha="center", va="center", fontsize=9)
        for obj in cfg.objects:
            ax.add_patch(Circle((obj.x, obj.y), obj.radius, facecolor=obj.color,
                                edgecolor="black", lw=0.8))
            ax.annotate(obj.name, (obj.x, obj.y + obj.radius + 0.08), ha="center", fontsize=8)
        for puck in cfg.pucks:
            px, py = world.puck_position(puck.name)
            ax.add_patch(Circle((px, py), puck.radius, facecolor=puck.color, edgecolor="black",
                                lw=0.5))

        _draw_trail(ax, points, colors_by_owner or {}, LineCollection)

        x, y, yaw = world.pose
        r = cfg.robot.radius
        ax.add_patch(Circle((x, y), r, facecolor="none", edgecolor="black", lw=1.5))
        ax.plot([x, x + r * math.cos(yaw)], [y, y + r * math.sin(yaw)], color="black", lw=1.5)
        start = cfg.robot
        ax.plot([start.x], [start.y], marker="x", color="black")

        out = Path(path)
        fig.savefig(out, dpi=dpi, bbox_inches="tight")
        return out
    finally:
        plt.close(fig)


def _draw_trail(ax: Any, points: list[Sequence[Any]], colors: Mapping[str, str],
                line_collection: Any) -> None:
    if len(points) < 2:
        return
    segments = []
    owners: list[str] = []
    for p, q in itertools.pairwise(points):
        segments.append([(float(p[1]), float(p[2])), (float(q[1]), float(q[2]))])
        owner = p[4] if len(p) > 4 else None
        owners.append(_NO_OWNER if owner is None else str(owner))
    labelled = any(len(p) > 4 for p in points)
    if not labelled:
        ax.add_collection(line_collection(segments, colors="tab:blue", linewidths=1.5))
        return
    palette: dict[str, str] = dict(colors)
    spare = iter(c for c in _PALETTE if c not in palette.values())
    for owner in owners:
        if owner not in palette:
            palette[owner] = "0.6" if owner == _NO_OWNER else next(spare, "0.4")
    ax.add_collection(line_collection(segments, colors=[palette[o] for o in owners],
                                      linewidths=2.0))
    # Legend proxies, one per owner, in order of first appearance.
    for owner in dict.fromkeys(owners):
        ax.plot([], [], color=palette[owner], lw=2.0, label=owner)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
