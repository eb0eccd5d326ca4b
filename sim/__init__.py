"""A headless, deterministic 2D world for the robot (pymunk), described in YAML.

* :class:`sim.world.World`: the simulator (``snapshot`` / ``apply`` / ``step``);
* :mod:`sim.config`: the world file's schema and its loader with line-numbered errors;
* :mod:`sim.render`: a PNG of the arena and the robot's path (matplotlib, optional);
* :mod:`sim.bench`: ``python -m sim.bench`` times physics, laser and blobfinder.
"""

from sim.config import WorldConfig, WorldConfigError, load_world_config, parse_world_config
from sim.world import Pose, TrailPoint, World

__all__ = [
    "Pose",
    "TrailPoint",
    "World",
    "WorldConfig",
    "WorldConfigError",
    "load_world_config",
    "parse_world_config",
]
