"""The golden messages: built field by field with rclpy's own classes (not distarch's
code), serialized by rclpy (``rclpy.serialization.serialize_message``: the CDR bytes a
DDS or Zenoh RMW carries).

``python -m tests.ros2.golden`` writes ``golden_cdr.json``; the tests compare with it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

FILE = Path(__file__).with_name("golden_cdr.json")

YAW = 0.3
STATUS = '{"cycle":7,"owners":{"motor":"teleop"}}'


def messages() -> dict[str, Any]:
    """Each golden message by name."""
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Float64MultiArray, String

    twist = Twist()
    twist.linear.x = 0.25
    twist.angular.z = -0.5
    stamped = TwistStamped()
    stamped.header.stamp.sec = 12
    stamped.header.stamp.nanosec = 345
    stamped.header.frame_id = "base_footprint"
    stamped.twist.linear.x = 0.25
    stamped.twist.angular.z = -0.5
    odom = Odometry()
    odom.header.stamp.sec = 3
    odom.header.frame_id = "odom"
    odom.child_frame_id = "base_link"
    odom.pose.pose.position.x = 1.5
    odom.pose.pose.position.y = -2.0
    odom.pose.pose.orientation.z = math.sin(YAW / 2)
    odom.pose.pose.orientation.w = math.cos(YAW / 2)
    odom.twist.twist.linear.x = 0.2
    odom.twist.twist.angular.z = -0.1
    scan = LaserScan()
    scan.header.frame_id = "base_scan"
    scan.angle_min = 0.0
    scan.angle_increment = math.pi / 4  # 8 rays around: 0, 45, ..., 315 deg
    scan.angle_max = 7 * math.pi / 4
    scan.range_min = 0.1
    scan.range_max = 3.5
    scan.ranges = [1.0, math.inf, 2.0, math.nan, 0.0, 9.0, -math.inf, 0.5]
    positions = Float64MultiArray()
    positions.data = [0.5, -0.25]
    status = String()
    status.data = STATUS
    return {
        "Twist": twist,
        "TwistStamped": stamped,
        "Odometry": odom,
        "LaserScan": scan,
        "Float64MultiArray": positions,
        "String": status,
    }


def serialized() -> dict[str, str]:
    """Each golden message's CDR bytes, hex."""
    from rclpy.serialization import serialize_message

    return {name: serialize_message(msg).hex() for name, msg in messages().items()}


if __name__ == "__main__":
    FILE.write_text(json.dumps(serialized(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {FILE}")
