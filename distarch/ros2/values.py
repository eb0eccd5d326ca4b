"""The value types of distarch[ros2] that travel between hosts (pure, no ROS).

Registered with the codec when this module is imported: the deployment loader imports
it (through the device set ``ros2``) in every host of a file that names it.
"""

from __future__ import annotations

from dataclasses import dataclass

from distarch.runtime.codec import register

__all__ = ["VelocityInput"]


@dataclass(frozen=True, slots=True)
class VelocityInput:
    """The newest message of a velocity topic that is not distarch's (a joystick, Nav2).

    A reading of the device set ``ros2``, named as the deployment names the input.

    Attributes:
        v: forward speed asked for, m/s (``linear.x``).
        w: turn rate asked for, rad/s (``angular.z``).
        age: seconds between its arrival and the snapshot of the cycle.
        count: messages received on the topic so far.
    """

    v: float
    w: float
    age: float
    count: int


register(VelocityInput)
