"""The params of the device set ``ros2`` as a deployment file gives them (pydantic).

Pure data and checks, no ROS: ``distarch check`` validates them on any machine. Every
problem is one line naming the key (``devices.params.odom.topic: ...``).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from distarch.errors import ConfigError

__all__ = [
    "InputSpec",
    "PositionSpec",
    "QoSSpec",
    "Ros2Params",
    "SensorQoSSpec",
    "SensorTopicSpec",
    "TopicSpec",
    "parse_params",
]

# ROS 2 names (design article "Topic and Service name mapping"): tokens of letters,
# digits and underscores, not starting with a digit, separated by '/'; a relative name
# is resolved in the node's namespace, '~' in the node's private one.
TopicName = Annotated[
    str,
    Field(
        min_length=1,
        max_length=200,
        pattern=r"^(~/?|/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$",
    ),
]
# "", "/" or "/a/b": rclpy refuses a namespace that ends in "/" (but the root).
Namespace = Annotated[str, Field(max_length=200, pattern=r"^(/|(/[A-Za-z_][A-Za-z0-9_]*)+)?$")]
NodeName = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")]
FrameId = Annotated[str, Field(min_length=1, max_length=200, pattern=r"^[^\s]+$")]
InputName = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")]
Seconds = Annotated[float, Field(gt=0.0, le=3600.0)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class QoSSpec(_Model):
    """A topic's quality of service (ROS 2's names).

    ``best_effort`` subscriptions hear reliable and best-effort publishers alike (a
    reliable subscription hears only reliable ones), so readings default to it;
    commands default to ``reliable``, which every controller accepts.
    """

    reliability: Literal["reliable", "best_effort"] = "reliable"
    durability: Literal["volatile", "transient_local"] = "volatile"
    depth: int = Field(default=10, ge=1, le=1000)


class SensorQoSSpec(QoSSpec):
    """A reading's QoS: ``best_effort`` and a depth of 5 unless the file says (most
    lidars and many odometry publishers are best effort; a reliable subscription
    would hear none of them)."""

    reliability: Literal["reliable", "best_effort"] = "best_effort"
    depth: int = Field(default=5, ge=1, le=1000)


_SENSOR_QOS = SensorQoSSpec()


class TopicSpec(_Model):
    """A topic: its name (relative names are in the node's namespace) and QoS."""

    topic: TopicName
    qos: QoSSpec = QoSSpec()


class SensorTopicSpec(_Model):
    """A reading's topic: as :class:`TopicSpec`, its QoS best effort unless the file
    says otherwise, also when the file renames the topic or sets only the depth."""

    topic: TopicName
    qos: SensorQoSSpec = SensorQoSSpec()


class InputSpec(_Model):
    """A velocity topic of another command source, made a reading of its own."""

    topic: TopicName
    stamped: bool = False
    """``geometry_msgs/msg/TwistStamped`` instead of ``Twist``."""
    qos: SensorQoSSpec = _SENSOR_QOS


class PositionSpec(_Model):
    """A position controller's command topic (``std_msgs/msg/Float64MultiArray``, as
    ros2_control's forward command controllers take), one value per joint."""

    topic: TopicName
    qos: QoSSpec = QoSSpec()
    open: float = Field(default=0.0, ge=-1000.0, le=1000.0)
    """Gripper only: the joint position that opens it."""
    closed: float = Field(default=1.0, ge=-1000.0, le=1000.0)
    """Gripper only: the joint position that closes it."""
    tilt: bool = False
    """Camera only: the controller takes ``[pan, tilt]`` (else ``[pan]``)."""


class Ros2Params(_Model):
    """``devices: {type: ros2, params: ...}``: what the robot's topics are.

    Defaults fit a TurtleBot-like base (``odom``, ``scan``, ``cmd_vel``); see
    ``docs/ros2.md`` for a whole file.
    """

    node_name: NodeName = "distarch"
    namespace: Namespace = ""
    """The node's namespace: relative topic names resolve in it (``/tb3_0``)."""
    domain_id: int | None = Field(default=None, ge=0, le=232)
    """The ROS domain (default: ``ROS_DOMAIN_ID`` of the environment, else 0)."""
    odom: SensorTopicSpec = SensorTopicSpec(topic="odom")
    """``nav_msgs/msg/Odometry`` -> reading ``position2d``."""
    scan: SensorTopicSpec | None = SensorTopicSpec(topic="scan")
    """``sensor_msgs/msg/LaserScan`` -> reading ``laser`` (``null``: no laser)."""
    laser_fov_deg: float = Field(default=180.0, gt=0.0, le=360.0)
    """The part of the scan behaviors see, centred straight ahead (the paper's robot
    has a 180 deg laser; a TurtleBot's 360 deg scan is cut to it)."""
    cmd_vel: TopicSpec = TopicSpec(topic="cmd_vel")
    """Where the motor's commands go."""
    stamped: bool = False
    """Publish ``geometry_msgs/msg/TwistStamped`` (Jazzy's controllers default to it)."""
    odom_frame: FrameId = "odom"
    """The frame odometry is in; an Odometry message naming another is refused."""
    base_frame: FrameId = "base_link"
    """The robot's frame: ``TwistStamped.header.frame_id``, and the odometry's child frame."""
    camera: PositionSpec | None = None
    """The pan (and tilt) unit's position controller (mutex ``camera``)."""
    gripper: PositionSpec | None = None
    """The gripper's position controller (mutex ``gripper``)."""
    inputs: dict[InputName, InputSpec] = Field(default_factory=dict, max_length=32)
    """Velocity topics of other command sources (a joystick, Nav2), each a reading of
    the name given here (:class:`~distarch.ros2.values.VelocityInput`), for behaviors
    of type ``ros2_velocity`` to enter into the motor's auction."""
    status: TopicSpec | None = TopicSpec(topic="distarch/status")
    """Each cycle's owners and margins as JSON in ``std_msgs/msg/String``, published by
    the clock host (``null``: none)."""
    reading_max_age: Seconds = 0.5
    """A reading older than this is left out of the snapshot (the behaviors that need
    it are withdrawn, so the motor has no owner and stops)."""
    ready_timeout: Seconds = 30.0
    """Start-up waits this long for the first odometry (and scan) message."""
    max_speed: float = Field(default=1.0, gt=0.0, le=20.0)
    """m/s: a command beyond it is clipped (a behavior's bug must not run the robot away)."""
    max_turn_rate: float = Field(default=2.0, gt=0.0, le=50.0)
    """rad/s: a command beyond it is clipped."""

    @model_validator(mode="after")
    def _reserved_names(self) -> Ros2Params:
        taken = {"position2d", "laser", "camera", "blobfinder", "gripper"} & set(self.inputs)
        if taken:
            raise ValueError(f"inputs may not be named as a device: {sorted(taken)}")
        return self


def parse_params(params: dict[str, object]) -> Ros2Params:
    """Validate the params of a ``ros2`` device set.

    Raises:
        ConfigError: one line per problem, naming the key.
    """
    try:
        return Ros2Params.model_validate(params)
    except ValidationError as e:
        lines = []
        for err in e.errors():
            loc = ".".join(str(x) for x in err["loc"]) or "params"
            lines.append(f"devices ros2: {loc}: {err['msg']}")
        raise ConfigError("; ".join(lines)) from None
