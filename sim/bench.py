"""Micro-benchmarks of the simulator: ``python -m sim.bench [--world FILE] [--out FILE]``.

Prints, and writes as JSON, microseconds per:

* physics step (one :meth:`World.step` of ``physics.dt``, the robot driving an arc);
* 181-ray laser scan, per-ray ``Space.segment_query_first`` vs vectorised numpy;
* blobfinder update;

and the simulated-to-wall-clock speed of a whole in-process run: experiment C
(``deploy/goal-discovery.yaml``, every host's goals in one engine, step 0.1 s, until
its goals are met), engine, behaviors and world together
(:func:`distarch.inprocess.run_plan`): simulated seconds per wall-clock second.

The micro-benchmarks run on ``deploy/worlds/bench-20-walls.yaml`` (20 wall segments)
unless told otherwise (``--world``); the whole run on ``--deployment``. Numbers are
the best of several repeats (the least disturbed by the machine).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import random
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from distarch.devices import BLOBFINDER, POSITION2D, VelocityCommand
from sim.geometry import dist_point_polygon
from sim.world import World

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"
DEFAULT_WORLD = DEPLOY / "worlds" / "bench-20-walls.yaml"
DEFAULT_DEPLOYMENT = DEPLOY / "goal-discovery.yaml"


def _best_us(fn: Callable[[], object], number: int, repeat: int = 5) -> float:
    """Best over ``repeat`` runs of the mean time of ``number`` calls, in microseconds."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best * 1e6


def _free_poses(world: World, n: int) -> list[tuple[float, float, float]]:
    cfg = world.config
    polys = [p for _, p in cfg.obstacle_polygons()]
    rng = random.Random(0)
    out: list[tuple[float, float, float]] = []
    while len(out) < n:
        x, y = rng.uniform(0, cfg.arena.width), rng.uniform(0, cfg.arena.height)
        if all(dist_point_polygon((x, y), p) > 0.3 for p in polys):
            out.append((x, y, rng.uniform(-math.pi, math.pi)))
    return out


def whole_run(deployment: Path, repeat: int = 3) -> dict[str, Any]:
    """Run ``deployment`` in process ``repeat`` times; the figures of the fastest run."""
    from distarch.inprocess import run_plan
    from distarch.runtime.deployment import load_deployment

    best = None
    for _ in range(repeat):
        r = run_plan(load_deployment(deployment))
        if best is None or r.wall_s < best.wall_s:
            best = r
    assert best is not None
    return {
        "deployment": str(deployment),
        "cycles": best.cycles,
        "step_s": best.step,
        "finished": best.finished,
        "simulated_s": round(best.sim_s, 2),
        "wall_s": round(best.wall_s, 3),
        "sim_to_wall_speed": round(best.speed, 1),
        "ms_per_cycle": round(1000 * best.wall_s / best.cycles, 3),
    }


def run(world_path: Path, deployment: Path | None = DEFAULT_DEPLOYMENT) -> dict[str, Any]:
    """Run the benchmarks on the world at ``world_path`` and, unless ``deployment`` is
    ``None``, the whole in-process run of ``deployment``; return the figures."""
    world = World.from_file(world_path)
    world.apply(POSITION2D, VelocityCommand(0.4, 0.3))
    physics_us = _best_us(world.step, 200)

    poses = _free_poses(world, 64)
    it = iter(poses * 1000)

    def scan(method: str) -> Callable[[], object]:
        return lambda: world.laser_ranges(*next(it), method)  # type: ignore[arg-type]

    space_us = _best_us(scan("space"), 64)
    vector_us = _best_us(scan("vector"), 64)

    def blobs() -> object:
        world.teleport(*next(it))  # a new pose clears the per-step reading cache
        return world.read(BLOBFINDER)

    blob_us = _best_us(blobs, 64)
    cfg = world.config
    return {
        "world": str(world_path),
        "wall_segments": len(cfg.walls) + 4,
        "boxes": len(cfg.boxes),
        "objects": len(cfg.objects),
        "laser_rays": cfg.sensors.laser.rays,
        "physics_dt_s": cfg.physics.dt,
        "physics_substeps": cfg.physics.substeps,
        "us_per_physics_step": round(physics_us, 1),
        "us_per_laser_scan_per_ray_queries": round(space_us, 1),
        "us_per_laser_scan_vectorised": round(vector_us, 1),
        "laser_speedup": round(space_us / vector_us, 2),
        "us_per_blobfinder_update": round(blob_us, 1),
        "whole_run": None if deployment is None else whole_run(deployment),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(prog="python -m sim.bench", description=__doc__.split("\n")[0])
    parser.add_argument("--world", type=Path, default=DEFAULT_WORLD, help="world file")
    parser.add_argument("--deployment", type=Path, default=DEFAULT_DEPLOYMENT,
                        help="deployment for the whole-run speed (default: experiment C)")
    parser.add_argument("--out", type=Path, default=None, help="write the figures here (JSON)")
    args = parser.parse_args(argv)
    figures = run(args.world, args.deployment)
    text = json.dumps(figures, indent=2)
    sys.stdout.write(text + "\n")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
