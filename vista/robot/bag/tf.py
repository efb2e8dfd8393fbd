"""Poses and the TF tree of a bag: quaternion messages to 4x4 and back, stamped samples with
nearest-stamp lookup, and the transform chain from the world to the camera (see vista.robot.bag).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from vista.robot.bag.topics import BagError

__all__ = ["FLU_FROM_OPENCV", "StampedSamples", "TransformTree", "quaternion_xyzw", "transform_matrix"]

# OpenCV camera axes expressed in a body-style (x forward, y left, z up) camera frame.
FLU_FROM_OPENCV = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def transform_matrix(translation, rotation, where: str) -> np.ndarray:
    """4x4 from a translation (x, y, z) and a unit quaternion (x, y, z, w) message."""
    q = np.array([rotation.x, rotation.y, rotation.z, rotation.w], dtype=np.float64)
    t = np.array([translation.x, translation.y, translation.z], dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if not (np.isfinite(q).all() and np.isfinite(t).all()) or abs(norm - 1.0) > 1e-3:
        raise BagError(f"{where}: expected a finite pose with a unit quaternion, got translation {t.tolist()}, "
                       f"quaternion (x, y, z, w) {q.tolist()} (norm {norm:.4g})")
    x, y, z, w = q / norm
    out = np.eye(4)
    out[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    out[:3, 3] = t
    return out


def quaternion_xyzw(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix [3, 3] (Shepperd's method)."""
    m = np.asarray(matrix, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    candidates = np.array([trace, m[0, 0], m[1, 1], m[2, 2]])
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


class StampedSamples:
    """Stamped values of one stream, kept sorted by stamp, with nearest-stamp lookup."""

    def __init__(self) -> None:
        self.stamps: list[float] = []
        self.values: list = []
        self.latest = -math.inf

    def add(self, stamp: float, value) -> None:
        index = bisect.bisect_right(self.stamps, stamp)
        self.stamps.insert(index, stamp)
        self.values.insert(index, value)
        self.latest = max(self.latest, stamp)

    def nearest(self, stamp: float, tolerance: float | None):
        """(value, |stamp difference|) of the nearest sample, or (None, inf); with a tolerance,
        None unless within it."""
        if not self.stamps:
            return None, math.inf
        index = bisect.bisect_left(self.stamps, stamp)
        best, gap = None, math.inf
        for j in (index - 1, index):
            if 0 <= j < len(self.stamps) and abs(self.stamps[j] - stamp) < gap:
                best, gap = self.values[j], abs(self.stamps[j] - stamp)
        if tolerance is not None and gap > tolerance + 1e-9:
            return None, gap
        return best, gap

    def prune(self, before: float) -> None:
        """Forget samples older than `before`, keeping the newest of them (the nearest to later stamps)."""
        cut = bisect.bisect_left(self.stamps, before) - 1
        if cut > 0:
            del self.stamps[:cut], self.values[:cut]


class TransformTree:
    """TF: static links, dynamic links as stamped samples, one parent per child frame."""

    def __init__(self) -> None:
        self.parent: dict[str, str] = {}
        self.static: dict[str, np.ndarray] = {}
        self.dynamic: dict[str, StampedSamples] = {}

    def add(self, parent: str, child: str, stamp: float, matrix: np.ndarray, static: bool, where: str) -> None:
        if parent == child:
            raise BagError(f"{where}: a transform from frame {parent!r} to itself")
        known = self.parent.get(child)
        if known is not None and known != parent:
            raise BagError(f"{where}: frame {child!r} has two parents, {known!r} and {parent!r} (TF is a tree)")
        self.parent[child] = parent
        if static:
            self.static[child] = matrix
        else:
            self.dynamic.setdefault(child, StampedSamples()).add(stamp, matrix)

    def chain(self, frame: str) -> list[str]:
        """`frame` and its ancestors up to the root."""
        out = [frame]
        while out[-1] in self.parent:
            out.append(self.parent[out[-1]])
            if len(out) > 1000:
                raise BagError(f"tf: the frames above {frame!r} form a cycle")
        return out

    def root(self, frame: str) -> str:
        return self.chain(frame)[-1]

    def lookup(self, target: str, source: str, stamp: float, tolerance: float) -> tuple[np.ndarray | None, str]:
        """(T_target_source [4, 4] or None, reason when None)."""
        up_source, up_target = self.chain(source), self.chain(target)
        common = next((frame for frame in up_source if frame in up_target), None)
        if common is None:
            return None, f"no transform chain connects {target!r} and {source!r}"

        def to_ancestor(chain: list[str]) -> tuple[np.ndarray | None, str]:
            out = np.eye(4)
            for child in chain[: chain.index(common)]:
                if child in self.static:
                    link = self.static[child]
                else:
                    link, gap = self.dynamic[child].nearest(stamp, tolerance)
                    if link is None:
                        return None, f"no {self.parent[child]!r} -> {child!r} transform within {tolerance} s (nearest {gap:.3g} s away)"
                out = link @ out
            return out, ""

        common_source, why = to_ancestor(up_source)
        if common_source is None:
            return None, why
        common_target, why = to_ancestor(up_target)
        if common_target is None:
            return None, why
        return np.linalg.inv(common_target) @ common_source, ""
