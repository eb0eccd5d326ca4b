"""Golden vectors: CDR bytes that real rclpy produced (``golden_cdr.json``, written by
``python -m tests.ros2.golden``) round-trip through distarch's conversions.

In: the golden bytes, deserialized by rclpy, become the distarch values expected.
Out: the messages distarch builds (``distarch.ros2.convert``), serialized by rclpy,
have the golden bytes' length and deserialize to the golden message. Bytes are not
compared one by one: the serializer leaves alignment padding uninitialised (seen: the
padding after a string or before a float64 sequence differs from run to run).
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import pytest

pytest.importorskip("rclpy", reason="distarch[ros2] is not installed")

from distarch.devices import LaserScan, Odometry
from distarch.ros2 import convert
from distarch.ros2.devices import status_of

from . import golden

GOLDEN: dict[str, str] = json.loads(golden.FILE.read_text())


def _cls(name: str) -> type:
    return type(golden.messages()[name])


def _from_golden(name: str) -> object:
    from rclpy.serialization import deserialize_message

    return deserialize_message(bytes.fromhex(GOLDEN[name]), _cls(name))


def _out(name: str, msg: object) -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    data = serialize_message(msg)
    assert len(data) == len(bytes.fromhex(GOLDEN[name]))
    assert deserialize_message(data, type(msg)) == _from_golden(name)


@pytest.mark.parametrize("name", sorted(set(GOLDEN) - {"LaserScan"}))
def test_golden_bytes_are_what_rclpy_makes_of_the_fields(name: str) -> None:
    assert _from_golden(name) == golden.messages()[name]


def test_odometry_in() -> None:
    odom = convert.odometry_from_msg(_from_golden("Odometry"))
    assert odom == Odometry(x=1.5, y=-2.0, yaw=pytest.approx(golden.YAW), v=0.2, w=-0.1)  # type: ignore[arg-type]


def test_laser_scan_in_becomes_the_papers_180_degrees_with_rep_117_ranges() -> None:
    scan = convert.laser_from_msg(_from_golden("LaserScan"), fov=math.pi)
    assert isinstance(scan, LaserScan)
    # Rays at 270, 315, 0, 45, 90 deg -> -90 .. 90 deg, in increasing bearing.
    assert scan.angle_min == pytest.approx(-math.pi / 2)
    assert scan.angle_increment == pytest.approx(math.pi / 4)
    # -inf (too close: range_min), 0.5, 1.0, +inf (no return: range_max), 2.0.
    assert scan.ranges == pytest.approx((0.1, 0.5, 1.0, 3.5, 2.0), abs=1e-6)
    # All around, from -180 deg: 0.0 (below range_min: no return), 9.0 (beyond
    # range_max), ..., NaN (invalid): each reads range_max.
    wide = convert.laser_from_msg(_from_golden("LaserScan"), fov=2 * math.pi)
    assert wide.ranges == pytest.approx((3.5, 3.5, 0.1, 0.5, 1.0, 3.5, 2.0, 3.5), abs=1e-6)
    assert wide.angle_min == pytest.approx(-math.pi)


def test_twist_in() -> None:
    assert convert.twist_of(_from_golden("Twist"), stamped=False) == (0.25, -0.5)
    assert convert.twist_of(_from_golden("TwistStamped"), stamped=True) == (0.25, -0.5)


def test_twist_out_clips_and_stamps() -> None:
    from builtin_interfaces.msg import Time

    limits = (1.0, 2.0)
    _out("Twist", convert.fill_twist(_cls("Twist")(), 0.25, -0.5, limits=limits))
    _out("Twist", convert.fill_twist(_cls("Twist")(), 0.25, -0.5, limits=(0.25, 0.5)))
    stamped = convert.fill_twist(
        _cls("TwistStamped")(), 0.25, -0.5, limits=limits, frame_id="base_footprint",
        stamp=Time(sec=12, nanosec=345),
    )
    _out("TwistStamped", stamped)
    runaway = convert.fill_twist(_cls("Twist")(), 7.0, math.nan, limits=limits)
    assert (runaway.linear.x, runaway.angular.z) == (1.0, 0.0)


def test_positions_and_status_out() -> None:
    _out("Float64MultiArray", convert.fill_positions(_cls("Float64MultiArray")(), [0.5, -0.25]))
    msg = _cls("String")()
    msg.data = golden.STATUS
    _out("String", msg)


def test_status_names_owners_winner_and_margin() -> None:
    from distarch.auction import MutexAuction, Request

    auction = MutexAuction("motor")
    result = auction.decide(0, [
        Request("go_to_red", "motor", {"distance_m": 4.0}),
        Request("teleop", "motor", {"distance_m": 1.0}),
        Request("go_to_blue", "motor", {"distance_m": 2.0}),
    ], maxima={"distance_m": 4.0})

    report = SimpleNamespace(cycle=0, t=0.0, owners={"motor": "teleop"},
                             auctions={"motor": result})
    status = json.loads(json.dumps(status_of(report)))
    motor = status["mutexes"]["motor"]
    assert status["owners"] == {"motor": "teleop"}
    # Levels 0.75, 0.5 and 0: the runner-up is the second-highest, the margin between.
    assert (motor["winner"], motor["runner_up"]) == ("teleop", "go_to_blue")
    assert motor["level"] == pytest.approx(0.75) and motor["margin"] == pytest.approx(0.25)
    assert motor["levels"] == pytest.approx({"teleop": 0.75, "go_to_blue": 0.5, "go_to_red": 0})
