"""Random spur worlds: walls that meet the arena's wall, and how often a go-to gets
round them. A check beside the generated families of :mod:`sim.generate`, which keep
every wall a metre off the arena's walls.

Each world: an arena of 8-16 x 6-12 m, a wall from the bottom or the top wall into the
room (30-85 % of its height), with a probability of 0.3 a second one from the other
wall 1.5-3 m further on; the robot on one side of the first wall, facing anywhere,
the target on the other. One go-to goal (``visit_target_goal``, with its smart-wander
prerequisite) in process, up to 1500 cycles (150 s)::

    python -m sim.spurs --worlds 60 --seed 1

prints how many worlds met the goal (a world whose robot or target fell inside a wall
is left out), and for each failure its index, the path driven and the number of walls
(``--show N`` prints world N's file).
"""

from __future__ import annotations

import argparse
import itertools
import math
import random

from distarch.behaviors import visit_target_goal

from .config import WorldConfigError, parse_world_config
from .loop import run_in_process
from .world import World


def spur_world(rng: random.Random) -> tuple[str, float, float]:
    """A world file's text, and its target's position."""
    w, h = rng.uniform(8, 16), rng.uniform(6, 12)
    wx = rng.uniform(0.35, 0.65) * w
    length = rng.uniform(0.3, 0.85) * h
    walls = [((wx, 0.0), (wx, length))] if rng.random() < 0.5 else [((wx, h), (wx, h - length))]
    if rng.random() < 0.3:
        wx2 = min(w - 1.0, wx + rng.uniform(1.5, 3.0))
        y0 = h if walls[0][0][1] == 0.0 else 0.0
        walls.append(((wx2, y0), (wx2, abs(y0 - rng.uniform(0.3, 0.6) * h))))
    rx, ry = rng.uniform(0.8, wx - 0.8), rng.uniform(0.8, h - 0.8)
    tx, ty = rng.uniform(wx + 0.8, w - 0.8), rng.uniform(0.8, h - 0.8)
    text = f"arena: {{width: {w:.2f}, height: {h:.2f}}}\nwalls:\n"
    for (a, b), (c, d) in walls:
        text += f"  - {{from: [{a:.2f}, {b:.2f}], to: [{c:.2f}, {d:.2f}]}}\n"
    text += f"targets:\n  - {{name: t, color: red, x: {tx:.2f}, y: {ty:.2f}}}\n"
    text += f"robot: {{x: {rx:.2f}, y: {ry:.2f}, yaw_deg: {rng.uniform(-180, 180):.1f}}}\n"
    return text, round(tx, 2), round(ty, 2)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--worlds", type=int, default=60)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--show", type=int, help="print this world's file and stop")
    a = p.parse_args(argv)
    rng = random.Random(a.seed)
    met, skipped, fails = 0, 0, []
    for i in range(a.worlds):
        text, tx, ty = spur_world(rng)
        if a.show is not None:
            if i == a.show:
                print(text, end="")
                return 0
            continue
        try:
            config = parse_world_config(text)
        except WorldConfigError:  # the target (or the robot) fell inside a wall
            skipped += 1
            continue
        run = run_in_process(World(config), [visit_target_goal("t", tx, ty)])
        if run.first_met(["visit_t"]):
            met += 1
            continue
        path = sum(math.hypot(p.x - q.x, p.y - q.y) for p, q in itertools.pairwise(run.trail))
        fails.append(f"{i} ({path:.1f} m, {text.count('from:')} walls)")
    tried = a.worlds - skipped
    print(f"seed {a.seed}: {met}/{tried} met ({skipped} drawn inside a wall, left out);"
          f" failures: {', '.join(fails) or 'none'}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
