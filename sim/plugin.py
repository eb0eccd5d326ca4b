"""The simulator as a device set of distarch's registry (``distarch.plugins``).

Registered in distarch's ``pyproject.toml`` as the device set ``sim`` (entry point
group ``distarch.devices``), as any robot's drivers would be. A deployment's host
with ``simulator: true`` is this device set with the deployment's ``world`` and the
cycle's step as its params; ``distarch check`` calls :meth:`Simulator.check`, which
opens and checks the world file (line-numbered errors) without building it.
"""

from __future__ import annotations

from pathlib import Path

from distarch.devices import ACTUATOR_MUTEX
from sim.config import WorldConfig, load_world_config
from sim.deviceset import SimDeviceSet
from sim.world import World

__all__ = ["SIMULATOR", "Simulator"]


class Simulator:
    """``devices: sim``: ``world`` (the world file), ``step`` (the cycle's step, s)."""

    drives = tuple(ACTUATOR_MUTEX.values())
    """The mutexes whose actuators the simulated robot has (``distarch check`` refuses
    a simulator host that guards another)."""

    def __call__(self, *, world: str | Path, step: float | None = None) -> SimDeviceSet:
        return SimDeviceSet(World(self._config(world, step)))

    def check(self, *, world: str | Path, step: float | None = None) -> None:
        """Open and check the world file, and that ``step`` suits its physics step.

        Raises:
            WorldConfigError: every problem, with the world file's lines.
        """
        self._config(world, step)

    @staticmethod
    def _config(world: str | Path, step: float | None) -> WorldConfig:
        return load_world_config(world, cycle_step=step)


SIMULATOR = Simulator()
"""The registered device-set factory (stateless)."""
