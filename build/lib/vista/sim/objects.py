"""The library of labelled objects, each built from primitives in its own frame.

Every builder takes a numpy Generator (sizes and colours vary a little per instance) and returns
a list of parts (vertices [n, 3], faces [m, 3], Material) in the object frame: x forward,
z up, the object standing on z = 0 and centred near the origin. `SceneObject` records where
the scene put it. Sizes are those of real furniture, in metres.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vista.sim.shapes import Material, box, extrusion, frustum, rotation_x, rotation_y, sphere

Part = tuple[np.ndarray, np.ndarray, Material]


@dataclass(frozen=True)
class SceneObject:
    """One placed object.

    Attributes:
        name: class name (a key of `OBJECTS`, also the label name).
        label_id: its label id.
        position: (x, y, z) of the footprint centre at floor height, metres.
        yaw: rotation about z, radians.
        half_extents: (hx, hy, hz) of its box in the object frame (hz: half the height).
        radius: radius of the circle around the footprint, metres.
        faces: (first, end) range of its triangles in the scene's face arrays.
    """

    name: str
    label_id: int
    position: tuple[float, float, float]
    yaw: float
    half_extents: tuple[float, float, float]
    radius: float
    faces: tuple[int, int]


def _place(mesh, rotation=None, translation=(0.0, 0.0, 0.0)):
    vertices, faces = mesh
    if rotation is not None:
        vertices = vertices @ rotation.T
    return vertices + np.asarray(translation), faces


def _jitter(rng: np.random.Generator, color, amount: float = 0.06):
    return tuple(float(c) for c in np.clip(np.asarray(color) + rng.uniform(-amount, amount, 3), 0.0, 1.0))


def _wood(rng) -> Material:
    base = _jitter(rng, (0.55, 0.38, 0.22))
    return Material("noise", base, tuple(0.7 * c for c in base), scale=0.08)


def _rod(start, end, radius: float, segments: int = 10):
    """Cylinder between two points."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = np.linalg.norm(axis)
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return _place(frustum(radius, radius, length, segments), np.stack([x, y, z], 1), start)


def ladder(rng: np.random.Generator) -> list[Part]:
    wood = _wood(rng)
    height, half_width, spread = rng.uniform(1.4, 1.7), 0.24, rng.uniform(0.32, 0.4)
    tilt = np.arctan2(spread, height)
    length = np.hypot(spread, height)
    parts = []
    for side in (-1.0, 1.0):
        rail = box((0.06, 0.04, length))
        parts.append((*_place(rail, rotation_y(-tilt), (0.5 * spread, side * half_width, 0.5 * height)), wood))
        parts.append((*_place(rail, rotation_y(tilt), (-0.5 * spread, side * half_width, 0.5 * height)), wood))
    for z in np.arange(0.3, height - 0.1, 0.3):
        x = spread * (1.0 - z / height)
        parts.append((*_place(box((0.14, 2 * half_width, 0.03)), None, (x, 0.0, z)), wood))
    parts.append((*_place(box((0.22, 2 * half_width + 0.06, 0.05)), None, (0.0, 0.0, height)), wood))
    return parts


def sofa(rng: np.random.Generator) -> list[Part]:
    base = _jitter(rng, (0.25, 0.35, 0.6), 0.1)
    fabric = Material("checker", base, tuple(0.8 * c for c in base), scale=0.07)
    depth, width, seat, back = 0.85, rng.uniform(1.6, 2.0), 0.42, 0.85
    profile = np.array(
        [[-depth / 2, 0.0], [depth / 2, 0.0], [depth / 2, seat], [-depth / 2 + 0.2, seat],
         [-depth / 2 + 0.2, back], [-depth / 2, back]]
    )
    inner = width - 0.36
    parts = [(*_place(extrusion(profile, inner), rotation_x(np.pi / 2), (0.0, inner / 2, 0.0)), fabric)]
    for side in (-1.0, 1.0):
        parts.append((*_place(box((depth, 0.18, 0.62)), None, (0.0, side * (inner / 2 + 0.09), 0.31)), fabric))
    return parts


def wagon(rng: np.random.Generator) -> list[Part]:
    red = Material("stripes", _jitter(rng, (0.8, 0.1, 0.1)), (0.95, 0.85, 0.8), scale=0.05, axis=(1.0, 0.0, 0.0))
    black = Material("checker", (0.08, 0.08, 0.08), (0.3, 0.3, 0.3), scale=0.04)
    parts = [(*_place(box((0.9, 0.5, 0.25)), None, (0.0, 0.0, 0.33)), red)]
    for x in (-0.32, 0.32):
        for y in (-0.28, 0.28):
            wheel = _place(frustum(0.12, 0.12, 0.05, 14), rotation_x(np.pi / 2), (x, y + 0.025 * np.sign(y) + 0.025, 0.12))
            parts.append((*wheel, black))
    parts.append((*_rod((0.45, 0.0, 0.35), (0.85, 0.0, 0.75), 0.015), black))
    return parts


def person(rng: np.random.Generator) -> list[Part]:
    trousers = Material("noise", _jitter(rng, (0.15, 0.2, 0.4)), (0.1, 0.12, 0.25), scale=0.05)
    shirt = Material("stripes", _jitter(rng, (0.85, 0.85, 0.3), 0.15), (0.9, 0.9, 0.9), scale=0.06)
    skin = Material("noise", _jitter(rng, (0.85, 0.65, 0.5)), (0.75, 0.55, 0.42), scale=0.03)
    scale = rng.uniform(0.92, 1.06)
    parts = []
    for y in (-0.1, 0.1):
        parts.append((*_place(frustum(0.07, 0.08, 0.85 * scale, 10), None, (0.0, y, 0.0)), trousers))
        parts.append((*_place(frustum(0.045, 0.05, 0.6 * scale, 8), None, (0.0, 2.7 * y, 0.85 * scale)), skin))
    parts.append((*_place(box((0.24, 0.42, 0.6 * scale)), None, (0.0, 0.0, 1.15 * scale)), shirt))
    parts.append((*_place(sphere(0.11, 8, 12), None, (0.0, 0.0, 1.58 * scale)), skin))
    return parts


def chair(rng: np.random.Generator) -> list[Part]:
    wood = _wood(rng)
    seat = Material("checker", _jitter(rng, (0.6, 0.2, 0.2), 0.1), (0.4, 0.15, 0.15), scale=0.06)
    parts = [(*_place(box((0.45, 0.45, 0.05)), None, (0.0, 0.0, 0.45)), seat)]
    for x in (-0.2, 0.2):
        for y in (-0.2, 0.2):
            parts.append((*_place(box((0.04, 0.04, 0.43)), None, (x, y, 0.215)), wood))
    parts.append((*_place(box((0.04, 0.45, 0.45)), None, (-0.205, 0.0, 0.7)), wood))
    return parts


def table(rng: np.random.Generator) -> list[Part]:
    wood = _wood(rng)
    length, width = rng.uniform(1.0, 1.4), rng.uniform(0.7, 0.9)
    parts = [(*_place(box((length, width, 0.05)), None, (0.0, 0.0, 0.745)), wood)]
    for x in (-0.5 * length + 0.06, 0.5 * length - 0.06):
        for y in (-0.5 * width + 0.06, 0.5 * width - 0.06):
            parts.append((*_place(frustum(0.03, 0.03, 0.72, 10), None, (x, y, 0.0)), wood))
    return parts


def plant(rng: np.random.Generator) -> list[Part]:
    pot = Material("stripes", _jitter(rng, (0.7, 0.35, 0.2)), (0.55, 0.25, 0.15), scale=0.04)
    leaves = Material("noise", _jitter(rng, (0.2, 0.55, 0.2)), (0.1, 0.3, 0.1), scale=0.05)
    size = rng.uniform(0.25, 0.35)
    parts = [(*_place(frustum(0.13, 0.17, 0.3, 14), None, (0.0, 0.0, 0.0)), pot)]
    parts.append((*_rod((0.0, 0.0, 0.25), (0.0, 0.0, 0.55), 0.02), leaves))
    parts.append((*_place(sphere(size, 8, 12), None, (0.0, 0.0, 0.5 + size)), leaves))
    parts.append((*_place(sphere(0.6 * size, 6, 10), None, (0.12, 0.08, 0.5 + 1.7 * size)), leaves))
    return parts


def traffic_cone(rng: np.random.Generator) -> list[Part]:
    orange = Material("stripes", (0.95, 0.45, 0.05), (0.95, 0.95, 0.95), scale=0.12)
    base = Material("checker", (0.1, 0.1, 0.1), (0.2, 0.2, 0.2), scale=0.05)
    height = rng.uniform(0.6, 0.75)
    return [
        (*_place(box((0.4, 0.4, 0.03)), None, (0.0, 0.0, 0.015)), base),
        (*_place(frustum(0.16, 0.0, height, 16), None, (0.0, 0.0, 0.03)), orange),
    ]


def shelf(rng: np.random.Generator) -> list[Part]:
    wood = _wood(rng)
    books = Material("stripes", _jitter(rng, (0.3, 0.4, 0.7), 0.2), _jitter(rng, (0.8, 0.6, 0.2), 0.2),
                     scale=0.04, axis=(0.3, 1.0, 0.0))
    height, width, depth = rng.uniform(1.6, 2.0), rng.uniform(0.8, 1.1), 0.35
    parts = []
    for y in (-0.5 * width, 0.5 * width):
        parts.append((*_place(box((depth, 0.03, height)), None, (0.0, y, 0.5 * height)), wood))
    parts.append((*_place(box((0.02, width, height)), None, (-0.5 * depth + 0.01, 0.0, 0.5 * height)), wood))
    levels = np.linspace(0.05, height - 0.02, 5)
    for z in levels:
        parts.append((*_place(box((depth, width, 0.03)), None, (0.0, 0.0, z)), wood))
    for z0, z1 in zip(levels[:-1], levels[1:]):
        parts.append((*_place(box((0.2, 0.8 * width, 0.7 * (z1 - z0))), None, (-0.05, 0.0, z0 + 0.38 * (z1 - z0))), books))
    return parts


def cardboard_box(rng: np.random.Generator) -> list[Part]:
    card = Material("noise", _jitter(rng, (0.7, 0.55, 0.35)), (0.55, 0.42, 0.25), scale=0.06)
    size = rng.uniform(0.35, 0.65, 3)
    return [(*_place(box(size), None, (0.0, 0.0, 0.5 * size[2])), card)]


def _standing(builder: Callable[[np.random.Generator], list[Part]]) -> Callable[[np.random.Generator], list[Part]]:
    """Shift the builder's parts so the lowest vertex is on z = 0 (tilted ladder rails dip below
    the floor, polygonal wheels float above it)."""

    @functools.wraps(builder)
    def build(rng: np.random.Generator) -> list[Part]:
        parts = builder(rng)
        lift = -min(float(v[:, 2].min()) for v, _, _ in parts)
        return [(v + np.array([0.0, 0.0, lift]), f, m) for v, f, m in parts]

    return build


OBJECTS: dict[str, Callable[[np.random.Generator], list[Part]]] = {
    "ladder": _standing(ladder),
    "sofa": _standing(sofa),
    "wagon": _standing(wagon),
    "person": _standing(person),
    "chair": _standing(chair),
    "table": _standing(table),
    "plant": _standing(plant),
    "traffic cone": _standing(traffic_cone),
    "shelf": _standing(shelf),
    "box": _standing(cardboard_box),
}
"""Object class name -> builder; the names match the label table."""
