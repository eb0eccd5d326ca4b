"""ROS 2 tests: those that need rclpy skip where it is not installed
(``pip install -e ".[ros2]"``; each such module calls ``pytest.importorskip``).

Each test gets a ROS domain of its own and discovery limited to this machine
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), set in this process (for the test's own
nodes) and in the environment of the processes it starts.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import warnings
from collections.abc import Iterator

import pytest

# rclpy imports rosidl's parser on a node's first type support, which imports lark,
# which imports the deprecated sre_parse: a warning of theirs, not ours, turned into an
# error by this suite's filterwarnings. Imported once here with it silenced.
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    with contextlib.suppress(ModuleNotFoundError):  # no distarch[ros2]: its tests skip
        import rosidl_generator_py  # noqa: F401

# Domains 0-101 are safe on Linux (each domain takes a range of UDP ports). One per
# test, and per test process so that two runs of the suite on one machine do not meet.
_domains = itertools.count((os.getpid() * 7) % 50)


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, str]]:
    """The test's ROS environment (a domain of its own, localhost discovery, Fast DDS),
    set in ``os.environ`` and returned for the processes the test starts."""
    domain = 1 + next(_domains) % 100
    env = {
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    }
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    yield dict(os.environ)
