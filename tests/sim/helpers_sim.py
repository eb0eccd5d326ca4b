"""Small worlds for the simulator tests, built from YAML text."""

from __future__ import annotations

from sim.config import parse_world_config
from sim.world import World


def box_world(extra: str = "", width: float = 6.0, height: float = 4.0,
              robot: str = "{x: 2.0, y: 1.5, yaw_deg: 0}", sensors: str = "",
              seed: int = 0) -> World:
    """An empty ``width`` x ``height`` box, plus any YAML sections in ``extra``."""
    text = (f"name: box\nseed: {seed}\narena: {{width: {width}, height: {height}}}\n"
            f"robot: {robot}\n{extra}")
    if sensors:
        text += f"sensors:\n{sensors}"
    return World(parse_world_config(text))
