"""Two implementations of the planar laser scan, which give the same ranges.

* :class:`SpaceLaser`: the obvious one, one ``Space.segment_query_first`` per ray.
* :class:`VectorLaser`: every ray against every wall edge and every solid disc at
  once with numpy, using the same formulas as Chipmunk's ``cpPolySegmentQuery`` and
  ``CircleSegmentQuery`` (so they agree to rounding, which the tests check to 1e-9).

The world uses :class:`VectorLaser` because it is several times faster on the
benchmark world (``python -m sim.bench``). Both see exactly the static shapes of the
space: the polygons of walls and boxes and the circles of solid objects.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pymunk

FloatArray = npt.NDArray[np.float64]


def ray_angles(rays: int, fov: float) -> FloatArray:
    """Bearings (rad, relative to the heading) of ``rays`` rays spread evenly over ``fov``."""
    inc = fov / (rays - 1)
    return -fov / 2 + inc * np.arange(rays, dtype=np.float64)


class SpaceLaser:
    """A scan by one pymunk segment query per ray."""

    def __init__(self, space: pymunk.Space, shape_filter: pymunk.ShapeFilter) -> None:
        self._space = space
        self._filter = shape_filter

    def scan(self, x: float, y: float, yaw: float, angles: FloatArray,
             range_max: float) -> FloatArray:
        """Ranges (m) from ``(x, y)`` along ``yaw + angles``; ``range_max`` where nothing is hit."""
        out = np.full(len(angles), range_max, dtype=np.float64)
        query = self._space.segment_query_first
        for i, a in enumerate(angles.tolist()):
            end = (x + range_max * math.cos(yaw + a), y + range_max * math.sin(yaw + a))
            hit = query((x, y), end, 0.0, self._filter)
            if hit is not None:
                out[i] = hit.alpha * range_max
        return out


class VectorLaser:
    """A scan computed with numpy over all polygon edges and discs at once."""

    def __init__(self, polygons: Sequence[Sequence[tuple[float, float]]],
                 circles: Sequence[tuple[float, float, float]]) -> None:
        """``polygons``: convex, counter-clockwise vertex lists (as pymunk stores them,
        ``Poly.get_vertices()``); ``circles``: ``(cx, cy, r)``."""
        v0: list[tuple[float, float]] = []
        vprev: list[tuple[float, float]] = []
        normals: list[tuple[float, float]] = []
        for poly in polygons:
            n = len(poly)
            for i in range(n):
                # Chipmunk's splitting plane i: through verts[i], normal of the edge
                # verts[i-1] -> verts[i] (its right perpendicular, outward for CCW).
                ax, ay = poly[(i - 1) % n]
                bx, by = poly[i]
                ex, ey = bx - ax, by - ay
                inv = 1.0 / math.sqrt(ex * ex + ey * ey)
                normals.append((ey * inv, -ex * inv))
                v0.append((bx, by))
                vprev.append((ax, ay))
        self._n = np.array(normals, dtype=np.float64).reshape(-1, 2)
        v0a = np.array(v0, dtype=np.float64).reshape(-1, 2)
        vpa = np.array(vprev, dtype=np.float64).reshape(-1, 2)
        self._v0n = np.einsum("ij,ij->i", v0a, self._n)
        # cross(n, v) = n.x * v.y - n.y * v.x, at both ends of each edge.
        self._dt_max = self._n[:, 0] * v0a[:, 1] - self._n[:, 1] * v0a[:, 0]
        self._dt_min = self._n[:, 0] * vpa[:, 1] - self._n[:, 1] * vpa[:, 0]
        self._circles = np.array(circles, dtype=np.float64).reshape(-1, 3)

    def scan(self, x: float, y: float, yaw: float, angles: FloatArray,
             range_max: float) -> FloatArray:
        """Ranges (m) from ``(x, y)`` along ``yaw + angles``; ``range_max`` where nothing is hit."""
        th = yaw + angles
        # Same end points as SpaceLaser, computed the same way.
        bx = x + range_max * np.cos(th)
        by = y + range_max * np.sin(th)
        alpha = np.ones(len(angles), dtype=np.float64)

        if len(self._n):
            n = self._n
            an = x * n[:, 0] + y * n[:, 1]
            d = an - self._v0n
            front = d >= 0.0  # planes the start point is in front of; the others never hit
            if np.any(front):
                nf = n[front]
                bn = bx[:, None] * nf[None, :, 0] + by[:, None] * nf[None, :, 1]
                # A ray parallel to a plane divides by zero; its t is inf or nan and
                # fails the range test below, as in Chipmunk.
                with np.errstate(divide="ignore", invalid="ignore"):
                    t = d[front][None, :] / (an[front][None, :] - bn)
                    px = x + (bx[:, None] - x) * t
                    py = y + (by[:, None] - y) * t
                    dt = nf[None, :, 0] * py - nf[None, :, 1] * px
                    ok = ((t >= 0.0) & (t <= 1.0) & (self._dt_min[front][None, :] <= dt)
                          & (dt <= self._dt_max[front][None, :]))
                t = np.where(ok, t, np.inf)
                alpha = np.minimum(alpha, t.min(axis=1))

        if len(self._circles):
            c = self._circles
            dax, day = x - c[:, 0], y - c[:, 1]  # (C,)
            dbx = bx[:, None] - c[None, :, 0]  # (N, C)
            dby = by[:, None] - c[None, :, 1]
            dada = dax * dax + day * day
            dadb = dax[None, :] * dbx + day[None, :] * dby
            dbdb = dbx * dbx + dby * dby
            qa = dada[None, :] - 2.0 * dadb + dbdb
            qb = dadb - dada[None, :]
            det = qb * qb - qa * (dada - c[:, 2] * c[:, 2])[None, :]
            with np.errstate(invalid="ignore", divide="ignore"):
                t = (-qb - np.sqrt(det)) / qa
                ok = (det >= 0.0) & (t >= 0.0) & (t <= 1.0)
            t = np.where(ok, t, np.inf)
            alpha = np.minimum(alpha, t.min(axis=1))

        return alpha * range_max
