"""What a procedural scene is generated from, and the records of what was placed.

    layout = SceneLayout(rooms=(2, 2), target="sofa", difficulty="hard", distance="medium")
    PRESETS["hard"]                     # the named layouts `make_scene` accepts

`SceneLayout` holds every generation parameter (metres) and validates them; `Target` and `Door`
are what generation records about the search target and the doorways (vista/sim/generation.py
places them, vista/sim/scene.py keeps them in the Scene).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from vista.sim.objects import OBJECTS

__all__ = ["DIFFICULTIES", "DISTANCE_CLASSES", "PRESETS", "Door", "SceneLayout", "Target"]

DIFFICULTIES = ("any", "easy", "hard")
DISTANCE_CLASSES = ("any", "close", "medium", "far")


@dataclass(frozen=True)
class SceneLayout:
    """Parameters of a procedural scene (all lengths in metres).

    Attributes:
        rooms: (nx, ny) rooms in a grid.
        room_size: (sx, sy) of every room.
        wall_height, wall_thickness: walls; the ceiling sits at wall_height.
        door_width, door_height: doorway opening (frame included).
        extra_door_prob: probability of a doorway in an interior wall off the spanning tree.
        furniture_per_room: clutter objects tried per room.
        target: object class of the target (a name of vista.sim.objects.OBJECTS).
        difficulty: "any", "easy" (target visible from the start) or "hard" (hidden).
        distance: "any", "close", "medium" or "far".
        distance_bounds: (close/medium, medium/far) path-length thresholds.
        min_target_distance: smallest path distance of the target.
        robot_radius: disc robot radius for occupancy and path lengths.
        robot_height: top of the robot's collision band (obstacles below it block it).
        camera_height: start camera height for the visibility test.
        grid_resolution: occupancy cell size.
        easy_visible_fraction: share of target rays that must see it in `easy` scenes.
        max_attempts: deterministic retries before giving up.
    """

    rooms: tuple[int, int] = (2, 1)
    room_size: tuple[float, float] = (4.0, 3.5)
    wall_height: float = 2.6
    wall_thickness: float = 0.1
    door_width: float = 1.0
    door_height: float = 2.1
    extra_door_prob: float = 0.3
    furniture_per_room: int = 3
    target: str = "wagon"
    difficulty: str = "any"
    distance: str = "any"
    distance_bounds: tuple[float, float] = (2.5, 5.0)
    min_target_distance: float = 1.0
    robot_radius: float = 0.25
    robot_height: float = 1.2
    camera_height: float = 1.0
    grid_resolution: float = 0.1
    easy_visible_fraction: float = 0.5
    max_attempts: int = 60

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            numbers = value if isinstance(value, tuple) else (value,)
            if f.name in ("target", "difficulty", "distance"):
                if not isinstance(value, str):
                    raise ValueError(f"{f.name}: expected a string, got {value!r}")
            elif not all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
                         for v in numbers):
                raise ValueError(f"{f.name}: expected number(s), got {value!r}")
        if len(self.rooms) != 2 or min(self.rooms) < 1 or any(int(r) != r for r in self.rooms):
            raise ValueError(f"rooms: expected two positive ints (nx, ny), got {self.rooms!r}")
        if len(self.room_size) != 2 or min(self.room_size) < 2.0:
            raise ValueError(f"room_size: expected two sizes >= 2 m, got {self.room_size!r}")
        for name in ("wall_height", "wall_thickness", "door_width", "door_height", "robot_radius",
                     "robot_height", "camera_height", "grid_resolution"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a positive number, got {value!r}")
        if self.door_height >= self.wall_height:
            raise ValueError(f"door_height: expected < wall_height={self.wall_height}, got {self.door_height}")
        if self.door_width - 0.12 <= 2 * self.robot_radius:
            raise ValueError(f"door_width: expected > 2 * robot_radius + 0.12 (frame), got {self.door_width}")
        if self.door_width + 0.8 > min(self.room_size):
            raise ValueError(f"door_width: expected at least 0.8 m less than the room size, got {self.door_width}")
        if self.target not in OBJECTS:
            raise ValueError(f"target: expected one of {sorted(OBJECTS)}, got {self.target!r}")
        if self.difficulty not in DIFFICULTIES:
            raise ValueError(f"difficulty: expected one of {DIFFICULTIES}, got {self.difficulty!r}")
        if self.distance not in DISTANCE_CLASSES:
            raise ValueError(f"distance: expected one of {DISTANCE_CLASSES}, got {self.distance!r}")
        if len(self.distance_bounds) != 2 or not 0 < self.distance_bounds[0] < self.distance_bounds[1]:
            raise ValueError(f"distance_bounds: expected 0 < close < far, got {self.distance_bounds!r}")
        if not 0 <= self.extra_door_prob <= 1:
            raise ValueError(f"extra_door_prob: expected a probability, got {self.extra_door_prob!r}")
        if not 0 < self.easy_visible_fraction <= 1:
            raise ValueError(f"easy_visible_fraction: expected a value in (0, 1], got {self.easy_visible_fraction!r}")
        if int(self.furniture_per_room) != self.furniture_per_room or self.furniture_per_room < 0:
            raise ValueError(f"furniture_per_room: expected an int >= 0, got {self.furniture_per_room!r}")
        if int(self.max_attempts) != self.max_attempts or self.max_attempts < 1:
            raise ValueError(f"max_attempts: expected an int >= 1, got {self.max_attempts!r}")

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}


PRESETS: dict[str, dict] = {
    # Two rooms, small enough for a 30-frame CPU capture in a few seconds.
    "default": dict(rooms=(2, 1), room_size=(4.0, 3.5), furniture_per_room=3, target="wagon"),
    "easy": dict(rooms=(2, 2), room_size=(4.0, 4.0), furniture_per_room=3, target="wagon", difficulty="easy"),
    "hard": dict(rooms=(2, 2), room_size=(4.0, 4.0), furniture_per_room=4, target="wagon", difficulty="hard"),
}
"""Scene names accepted by `make_scene` and their layout parameters."""


@dataclass(frozen=True)
class Target:
    """The object to search for.

    Attributes:
        label_id, name: its label.
        position: [3] centre of its box (x, y on the floor plan, z at half its height).
        distance_class: "close", "medium" or "far".
        path_distance: shortest collision-free path length from the start, metres.
        approach_radius: the robot counts as at the target within this distance of `position` (xy).
        visible_fraction: share of start-camera rays towards its vertices that see it.
    """

    label_id: int
    name: str
    position: tuple[float, float, float]
    distance_class: str
    path_distance: float
    approach_radius: float
    visible_fraction: float


@dataclass(frozen=True)
class Door:
    """A doorway: centre (x, y) of the opening, wall axis ("x": wall runs along x), clear width."""

    center: tuple[float, float]
    axis: str
    width: float
