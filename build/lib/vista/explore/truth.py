"""Ground truth of a search: the instances of the target class, the goal region, SPL's shortest path.

    truth = SearchTruth.of(scene, "ladder", radius=1.0)
    truth.instances                     # every object of the class (the scene may hold 0, 1 or more)
    truth.distance(xy)                  # [N] metres from points to the nearest instance's footprint
    truth.shortest_path                 # l: geodesic from the start to within `radius` (None: no goal)
    truth.room_of_target                # index into scene.rooms of the room holding the first instance

Decisions:
- Distances are horizontal, to an instance's footprint rectangle (its box in x, y, rotated by its
  yaw; 0 inside): a detection of a 2 m sofa seen from one end has its centroid near that end, and
  is still that sofa.
- The goal region of SPL is every free cell of the simulator's occupancy grid (vista.sim.
  OccupancyGrid: robot radius, 8-connected, no corner cutting) within `radius` of an instance's
  footprint with a clear line to it: the segment from the cell's centre to the nearest point of
  that footprint crosses no other obstacle (the scene's footprints in the robot's height band,
  sampled every 2 cm), so a cell behind a wall from the instance is not in it (Habitat's
  ObjectNav counts view points the same way). l is the smallest geodesic distance from the
  start to the region; None when the class has no instance or the region is empty or
  unreachable (the episode can then only fail).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SearchTruth", "clear_lines", "footprint_distance", "nearest_footprint_points"]


def footprint_distance(xy, centres, yaws, halves) -> np.ndarray:
    """[N, M] horizontal distance from points xy [N, 2] to M rotated rectangles (centre [M, 2],
    yaw [M], half extents [M, 2]); 0 inside."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    yaws = np.asarray(yaws, dtype=np.float64).reshape(-1)
    halves = np.asarray(halves, dtype=np.float64).reshape(-1, 2)
    offset = xy[:, None, :] - centres[None]  # [N, M, 2]
    c, s = np.cos(yaws), np.sin(yaws)
    local = np.stack([c * offset[..., 0] + s * offset[..., 1], -s * offset[..., 0] + c * offset[..., 1]], axis=-1)
    outside = np.maximum(np.abs(local) - halves[None], 0.0)
    return np.linalg.norm(outside, axis=-1)


# Line-of-sight samples along a segment: every 2 cm (walls are 10 cm thick).
_LINE_STEP = 0.02


def nearest_footprint_points(xy, centres, yaws, halves) -> tuple[np.ndarray, np.ndarray]:
    """(index [N] of the nearest rectangle, its nearest point [N, 2]) for points xy [N, 2]."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    yaws = np.asarray(yaws, dtype=np.float64).reshape(-1)
    halves = np.asarray(halves, dtype=np.float64).reshape(-1, 2)
    nearest = np.argmin(footprint_distance(xy, centres, yaws, halves), axis=1)
    c, s = np.cos(yaws[nearest]), np.sin(yaws[nearest])
    offset = xy - centres[nearest]
    local = np.stack([c * offset[:, 0] + s * offset[:, 1], -s * offset[:, 0] + c * offset[:, 1]], axis=1)
    local = np.clip(local, -halves[nearest], halves[nearest])
    world = np.stack([c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]], axis=1)
    return nearest, centres[nearest] + world


def clear_lines(scene, xy, centres, yaws, halves) -> np.ndarray:
    """[N] bool: the segment from each point xy [N, 2] to the nearest of the rectangles crosses no
    obstacle of `scene` but that rectangle's own object (samples every _LINE_STEP)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(xy) == 0:
        return np.zeros(0, dtype=bool)
    index, ends = nearest_footprint_points(xy, centres, yaws, halves)
    length = np.linalg.norm(ends - xy, axis=1)
    count = int(np.ceil(length.max() / _LINE_STEP)) + 1
    t = np.linspace(0.0, 1.0, count)
    samples = xy[:, None] + t[None, :, None] * (ends - xy)[:, None]  # [N, K, 2]
    flat = samples.reshape(-1, 2)
    free = scene.clearance(flat) > 0
    # The object itself: samples within a sample step of its footprint belong to the target.
    own = footprint_distance(flat, centres, yaws, halves)[np.arange(len(flat)), np.repeat(index, count)] <= _LINE_STEP
    return np.all((free | own).reshape(len(xy), count), axis=1)


def _goal_distance(scene, grid, geodesic: np.ndarray, xy, yaw, half, radius: float) -> float | None:
    """l of the module docstring: geodesic [ny * nx] from the start; instances' footprints."""
    centres = grid.cell_centres().reshape(-1, 2)
    candidates = np.flatnonzero(grid.free.reshape(-1) & np.isfinite(geodesic)
                                & (footprint_distance(centres, xy, yaw, half).min(axis=1) <= radius))
    if len(candidates) == 0:
        return None
    goal = candidates[clear_lines(scene, centres[candidates], xy, yaw, half)]
    return float(geodesic[goal].min()) if len(goal) else None


@dataclass(frozen=True)
class SearchTruth:
    """See the module docstring. Arrays are numpy float64."""

    target: str
    radius: float
    instance_xy: np.ndarray  # [M, 2]
    instance_yaw: np.ndarray  # [M]
    instance_half: np.ndarray  # [M, 2]
    shortest_path: float | None
    room_of_target: int | None
    rooms: np.ndarray  # [R, 2, 2] lower / upper corners

    @property
    def count(self) -> int:
        return int(self.instance_xy.shape[0])

    @classmethod
    def of(cls, scene, target: str, radius: float) -> SearchTruth:
        """The truth of searching `scene` for class `target` with success radius `radius` (m)."""
        if not isinstance(target, str) or not target:
            raise ValueError(f"target: expected an object class name, got {target!r}")
        if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
            raise ValueError(f"radius: expected a positive distance, got {radius!r}")
        objects = [obj for obj in scene.objects if obj.name == target]
        xy = np.array([obj.position[:2] for obj in objects], dtype=np.float64).reshape(-1, 2)
        yaw = np.array([obj.yaw for obj in objects], dtype=np.float64).reshape(-1)
        half = np.array([obj.half_extents[:2] for obj in objects], dtype=np.float64).reshape(-1, 2)
        rooms = scene.rooms.numpy().astype(np.float64)
        shortest, room = None, None
        if objects:
            grid = scene.occupancy()
            start = scene.start_state[:2].numpy().astype(np.float64)
            geodesic = grid.geodesic(start).reshape(-1)
            shortest = _goal_distance(scene, grid, geodesic, xy, yaw, half, radius)
            inside = np.all((xy[0] > rooms[:, 0]) & (xy[0] < rooms[:, 1]), axis=1)
            room = int(np.argmax(inside)) if inside.any() else None
        return cls(target, float(radius), xy, yaw, half, shortest, room, rooms)

    def distance(self, xy) -> np.ndarray:
        """[N] horizontal distance from points xy [N, 2] to the nearest instance (inf without one)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.count == 0:
            return np.full(len(xy), np.inf)
        return footprint_distance(xy, self.instance_xy, self.instance_yaw, self.instance_half).min(axis=1)

    def in_target_room(self, xy) -> np.ndarray:
        """[N] bool: points lie inside the room that holds the (first) instance."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.room_of_target is None:
            return np.zeros(len(xy), dtype=bool)
        lower, upper = self.rooms[self.room_of_target]
        return np.all((xy > lower) & (xy < upper), axis=1)
