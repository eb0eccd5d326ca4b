"""The simulated world as the runtime's device set (``distarch.runtime.layout.DeviceSet``).

Mutexes map to the actuators they guard through :data:`distarch.devices.ACTUATOR_MUTEX`
(``motor`` -> ``position2d``, ``camera`` -> ``camera``, ``gripper`` -> ``gripper``).
"""

from __future__ import annotations

from distarch.devices import ACTUATOR_MUTEX, COMMAND_TYPES, ActuatorCommand, safe_command
from sim.world import World

__all__ = ["SimDeviceSet"]


class SimDeviceSet:
    """A :class:`~sim.world.World` behind the ``readings / apply / idle / step`` protocol.

    ``apply(mutex, payload)`` sends the owner's command to the actuator the mutex
    guards; ``idle(mutex)`` (no owner this cycle) puts it in its safe state: the motor
    stops, the camera and the gripper hold where they are
    (:func:`distarch.devices.safe_command`).
    """

    def __init__(self, world: World) -> None:
        self.world = world
        self.device_of: dict[str, str] = {m: d for d, m in ACTUATOR_MUTEX.items()}
        """Mutex -> the actuator (device name) it guards."""

    @property
    def mutexes(self) -> tuple[str, ...]:
        """The mutexes whose actuators this device set drives."""
        return tuple(self.device_of)

    def _device(self, mutex: str) -> str:
        try:
            return self.device_of[mutex]
        except KeyError:
            raise KeyError(f"no actuator behind mutex {mutex!r} (mutexes: "
                           f"{', '.join(self.device_of)})") from None

    def readings(self) -> dict[str, object]:
        """Every device's reading now, by device name."""
        return dict(self.world.snapshot())

    def apply(self, mutex: str, payload: object) -> None:
        """Send ``payload`` to the actuator ``mutex`` guards.

        Raises:
            KeyError: unknown mutex.
            TypeError: ``payload`` is not a command for that actuator.
        """
        device = self._device(mutex)
        if not isinstance(payload, COMMAND_TYPES[device]):
            raise TypeError(f"mutex {mutex!r} ({device}) takes a "
                            f"{COMMAND_TYPES[device].__name__}, not a {type(payload).__name__}")
        command: ActuatorCommand = payload  # type: ignore[assignment]
        self.world.apply(device, command)

    def idle(self, mutex: str) -> None:
        """No owner for ``mutex`` this cycle: its actuator goes to its safe state."""
        device = self._device(mutex)
        self.world.apply(device, safe_command(device, self.world.read(device)))

    def step(self, dt: float) -> None:
        """Advance the world by ``dt`` seconds (a multiple of its physics step)."""
        self.world.step(dt)
