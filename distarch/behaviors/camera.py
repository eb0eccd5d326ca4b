"""Behaviors of the camera's pan/tilt unit: sweep it, and keep a seen blob centred."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..behavior import Behavior, Snapshot
from ..devices import BLOBFINDER, CAMERA, Blobs, PanTilt, PanTiltCommand, wrap_angle
from ._geometry import clamp, find_blob

__all__ = ["CenterCameraOnTarget", "SwivelCamera"]

CAMERA_MUTEX = "camera"


class SwivelCamera(Behavior):
    """Sweep the camera's pan between ``-sweep`` and ``+sweep`` rad; ``camera`` mutex.

    State distance ``pan_rad``: the pan still to sweep to the current end of the
    sweep. Act: while owning the camera, command the current end; on reaching it
    (within ``tolerance`` rad) turn round. Its natural goal is
    :class:`~distarch.behaviors.BlobInView`: it sweeps while nothing is tracked.
    """

    mutexes = (CAMERA_MUTEX,)
    sensors = (CAMERA,)

    def __init__(
        self,
        name: str | None = None,
        *,
        sweep: float = math.radians(80.0),
        tolerance: float = math.radians(3.0),
    ) -> None:
        super().__init__(name)
        self.sweep = float(sweep)
        self.tolerance = float(tolerance)
        self.direction = 1

    def _end(self, pan: float) -> float:
        end = self.direction * self.sweep
        if abs(end - pan) <= self.tolerance:
            self.direction = -self.direction
            end = self.direction * self.sweep
        return end

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        pan = snap.reading(CAMERA, PanTilt).pan
        return {"pan_rad": abs(self.direction * self.sweep - pan)}

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        if CAMERA_MUTEX not in owned:
            return {}
        cam = snap.reading(CAMERA, PanTilt)
        return {CAMERA_MUTEX: PanTiltCommand(self._end(cam.pan), 0.0)}


class CenterCameraOnTarget(Behavior):
    """Keep the nearest seen blob of ``colors`` in the middle of the image; ``camera``
    mutex.

    State distance ``pan_error_rad``: ``|bearing of the blob from the camera's axis|``;
    ``-1`` when no such blob is in view. Act: while owning the camera, pan so the
    blob is centred (hold the pan when none is seen).

    Paired with :class:`SwivelCamera` as its prerequisite (see
    :func:`distarch.behaviors.camera_tracking_goal`), the two take turns on the
    camera: swivel while nothing is seen, centre while something is.
    """

    mutexes = (CAMERA_MUTEX,)
    sensors = (CAMERA, BLOBFINDER)

    def __init__(
        self,
        name: str | None = None,
        *,
        colors: Sequence[str] | str = (),
        max_range: float = math.inf,
        max_step: float = math.radians(30.0),
    ) -> None:
        super().__init__(name)
        self.colors = (colors,) if isinstance(colors, str) else tuple(colors)
        self.max_range = float(max_range)
        self.max_step = float(max_step)

    def _error(self, snap: Snapshot) -> tuple[float, float] | None:
        cam = snap.reading(CAMERA, PanTilt)
        blob = find_blob(
            snap.reading(BLOBFINDER, Blobs), colors=self.colors, max_range=self.max_range
        )
        if blob is None:
            return None
        return cam.pan, wrap_angle(blob.bearing - cam.pan)

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        err = self._error(snap)
        return {"pan_error_rad": -1.0 if err is None else abs(err[1])}

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        if CAMERA_MUTEX not in owned:
            return {}
        err = self._error(snap)
        if err is None:
            cam = snap.reading(CAMERA, PanTilt)
            return {CAMERA_MUTEX: PanTiltCommand(cam.pan, cam.tilt)}
        pan, e = err
        return {CAMERA_MUTEX: PanTiltCommand(pan + clamp(e, self.max_step), 0.0)}
