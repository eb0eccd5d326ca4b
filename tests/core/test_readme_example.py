"""The README's "Writing a behavior" example runs and does what it says: stepped with
a one-line kinematic model of the base, the robot turns to the dock, drives there, and
the goal is met (a reviewer found the earlier example never steered, and checked the
distance to the origin, not to the dock)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from distarch.behavior import Snapshot
from distarch.devices import Odometry

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_readmes_behavior_docks_the_robot() -> None:
    text = README.read_text()
    start = text.index("```python\nimport math\nfrom distarch import Behavior")
    code = text[start + len("```python\n") :]
    code = code[: code.index("```")]
    ns: dict[str, Any] = {}
    exec(compile(code, str(README), "exec"), ns)
    engine = ns["engine"]
    x, y, yaw = 0.0, 0.0, 1.0  # facing away from the dock at (2, 0)
    for n in range(300):
        result = engine.step(Snapshot(n, n * 0.1, {"position2d": Odometry(x, y, yaw, 0.0, 0.0)}))
        cmd = result.applied.get("motor")
        if cmd is not None:
            yaw += cmd.payload.w * 0.1
            x += cmd.payload.v * 0.1 * math.cos(yaw)
            y += cmd.payload.v * 0.1 * math.sin(yaw)
        if engine.goals.is_met("dock"):
            break
    assert engine.goals.is_met("dock"), (x, y, yaw)
    assert math.hypot(x - 2.0, y) < 0.2
    assert ns["Docked"](x=2.0)(Snapshot(0, 0.0, {"position2d": Odometry(2.0, 0.1, 0, 0, 0)}))
