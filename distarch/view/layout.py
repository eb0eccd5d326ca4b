"""A Foxglove (and Lichtblick) layout for a run: the scene, the owners, the levels.

The layout is the JSON that Foxglove's and Lichtblick's "Import layout" take (the
classic form: ``configById`` and a ``layout`` tree). It has

* a 3D panel in the ``world`` frame, seen from above: the world, the robot, its path
  coloured by the motor's owner, its laser scan (``/scene/*``, ``/tf``);
* a State Transitions panel: each mutex's owner over time (``/cycle.owners.<mutex>``),
  the timeline of the report page;
* a Plot panel: the activation level of each behavior that bids at the plotted mutex
  (``/auction{mutex=="motor"}.requests[:]{behavior=="..."}.activation``);
* a Raw Messages panel on ``/cycle`` (the cycle's winners and owners).

A plot needs the behaviors' names: :func:`behaviors_by_mutex` reads them from a
deployment's goal trees (goals found by discovery rules appear only when their rule
names a behavior that a file's goal also has). ``distarch view DEPLOYMENT --layout
OUT.json`` writes the layout of one deployment; the package ships
``foxglove-layout.json``, the layout of the paper's three experiments
(``deploy/visit-two-targets.yaml``, ``time-critical.yaml``, ``goal-discovery.yaml``;
a test keeps it equal to what this module writes for them).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from distarch.goals import Goal
    from distarch.runtime.deployment import Plan

__all__ = ["LAYOUT_FILE", "behaviors_by_mutex", "foxglove_layout", "layout_of", "write_layout"]

LAYOUT_FILE = Path(__file__).with_name("foxglove-layout.json")
"""The shipped layout (the paper's experiments)."""

_SCENE = ("/scene/world", "/scene/path", "/scene/robot", "/scene/laser")


def behaviors_by_mutex(plans: Iterable[Plan]) -> dict[str, list[str]]:
    """Mutex -> the behaviors that may bid for it, in the files' order (every goal tree
    of every host of every plan)."""
    out: dict[str, dict[str, None]] = {}

    def walk(g: Goal) -> None:
        for m in g.behavior.mutexes:
            out.setdefault(m, {})[g.behavior.name] = None
        for sub in (*g.prerequisites, *g.corequisites):
            walk(sub)

    for plan in plans:
        for m in plan.mutexes:
            out.setdefault(m, {})
        for h in plan.spec.hosts:
            for spec in h.goals:
                walk(plan.build_goal(spec))
    return {m: list(bs) for m, bs in out.items()}


def _series(path: str, label: str) -> dict[str, Any]:
    return {"value": path, "enabled": True, "timestampMethod": "receiveTime", "label": label}


def foxglove_layout(
    behaviors: Mapping[str, Sequence[str]],
    *,
    plot_mutex: str | None = None,
    centre: tuple[float, float] = (5.0, 4.0),
) -> dict[str, Any]:
    """The layout for a run whose mutexes and bidders are ``behaviors`` (mutex ->
    behaviors); the plot shows ``plot_mutex`` (default: ``motor``, else the first)."""
    mutexes = list(behaviors)
    if plot_mutex is None:
        plot_mutex = "motor" if "motor" in behaviors else (mutexes[0] if mutexes else "motor")
    three_d = {
        "foxglovePanelTitle": "scene",
        "cameraState": {
            "perspective": False,
            "distance": 16,
            "phi": 0,
            "thetaOffset": 90,
            "targetOffset": [centre[0], centre[1], 0],
            "target": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.5,
            "far": 5000,
        },
        "followMode": "follow-none",
        "followTf": "world",
        "scene": {"enableStats": False},
        "transforms": {},
        "topics": {
            **{t: {"visible": True} for t in _SCENE},
            "/scene/laser": {
                "visible": True,
                "colorMode": "flat",
                "flatColor": "#d62728cc",
                "pointSize": 3,
            },
            "/scene/pose": {"visible": False},
        },
        "layers": {
            "grid": {
                "visible": True,
                "frameLocked": True,
                "label": "Grid",
                "instanceId": "grid",
                "layerId": "foxglove.Grid",
                "frameId": "world",
                "size": 20,
                "divisions": 20,
                "lineWidth": 1,
                "color": "#24242433",
                "position": [centre[0], centre[1], 0],
                "rotation": [0, 0, 0],
            }
        },
        "publish": {"type": "point"},
        "imageMode": {},
    }
    plot = {
        "foxglovePanelTitle": f"activation at {plot_mutex}",
        "paths": [
            _series(
                f'/auction{{mutex=="{plot_mutex}"}}.requests[:]{{behavior=="{b}"}}.activation', b
            )
            for b in behaviors.get(plot_mutex, ())
        ],
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showLegend": True,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "minYValue": 0,
    }
    owners = {
        "foxglovePanelTitle": "owners (the behavior whose command was applied)",
        "paths": [_series(f"/cycle.owners.{m}", m) for m in mutexes],
        "isSynced": True,
        "showPoints": True,
    }
    raw = {
        "foxglovePanelTitle": "cycle",
        "topicPath": "/cycle",
        "diffEnabled": False,
        "diffMethod": "custom",
        "diffTopicPath": "",
        "showFullMessageForDiff": False,
    }
    ids = {"3D!scene": three_d, "Plot!activation": plot, "StateTransitions!owners": owners,
           "RawMessages!cycle": raw}  # fmt: skip
    return {
        "configById": ids,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": {
            "direction": "row",
            "splitPercentage": 50,
            "first": "3D!scene",
            "second": {
                "direction": "column",
                "splitPercentage": 45,
                "first": "Plot!activation",
                "second": {
                    "direction": "column",
                    "splitPercentage": 55,
                    "first": "StateTransitions!owners",
                    "second": "RawMessages!cycle",
                },
            },
        },
    }


def layout_of(plans: Sequence[Plan]) -> dict[str, Any]:
    """The layout of one or more deployments (the world's centre: the first one's)."""
    centre = (5.0, 4.0)
    if plans:
        from distarch.record.scene import load_world

        spec = plans[0].spec
        cfg = load_world(None if spec.world is None else Path(plans[0].base) / spec.world)
        if cfg is not None:
            centre = (cfg.arena.width / 2, cfg.arena.height / 2)
    return foxglove_layout(behaviors_by_mutex(plans), centre=centre)


def write_layout(plans: Sequence[Plan], out: str | Path) -> Path:
    """Write :func:`layout_of` ``plans`` to ``out`` (JSON); its path."""
    path = Path(out)
    path.write_text(json.dumps(layout_of(plans), indent=2) + "\n")
    return path
