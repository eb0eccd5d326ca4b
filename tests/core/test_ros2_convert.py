"""``distarch.ros2.convert.laser_from_msg`` on scans that do not cover the field of
view in one piece (pure: a scan message is any object with its fields; no ROS)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from distarch.ros2.convert import laser_from_msg


def _scan(first_deg: float, span_deg: float, step_deg: float, hit_deg: float) -> SimpleNamespace:
    n = round(span_deg / step_deg) + 1
    ranges = [
        1.0 if abs((first_deg + i * step_deg - hit_deg + 180) % 360 - 180) < step_deg / 2 else 8.0
        for i in range(n)
    ]
    return SimpleNamespace(
        angle_min=math.radians(first_deg),
        angle_increment=math.radians(step_deg),
        range_min=0.05,
        range_max=8.0,
        ranges=ranges,
    )


def _hit_bearing(scan_msg: SimpleNamespace) -> tuple[float, float]:
    scan = laser_from_msg(scan_msg, fov=math.pi)
    i = min(range(len(scan.ranges)), key=lambda k: scan.ranges[k])
    return math.degrees(scan.angle(i)), math.degrees(scan.angle_min)


@pytest.mark.parametrize("hit", [45.0, 80.0, 10.0])
def test_a_scan_with_a_gap_ahead_keeps_its_obstacles_bearings(hit: float) -> None:
    # A 300 deg lidar whose scan starts straight ahead: the 60 deg it does not see lie
    # from -60 to 0 deg. Its rays from -90 to -60 and from 0 to 90 were read as one
    # evenly spaced scan from -90: an obstacle at +45 deg came out at -14 deg.
    bearing, first = _hit_bearing(_scan(0.0, 300.0, 0.5, hit))
    assert bearing == pytest.approx(hit, abs=0.5)
    assert first == pytest.approx(0.0, abs=0.5)  # the piece straight ahead is kept


def test_a_whole_turn_that_starts_anywhere_is_one_piece() -> None:
    for start in (0.0, -180.0, 37.0):
        bearing, first = _hit_bearing(_scan(start, 359.0, 1.0, -30.0))
        assert bearing == pytest.approx(-30.0, abs=1.0)
        assert first == pytest.approx(-90.0, abs=1.0)
