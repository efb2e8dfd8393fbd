"""Procedural generation of indoor scenes: rooms, doorways, furniture and one target object.

    generated = generate_layout("hard", seed, layout)  # Generated: the mesh builder and what it placed

vista.sim.scene (`make_scene`, `generate`) turns the result into a Scene.

A scene is a grid of `rooms` rectangular rooms. Interior walls get doorways along a random
spanning tree of the rooms (so every room is reachable) plus extra doorways with probability
`extra_door_prob`; each doorway has a wooden frame. Floor, ceiling and walls are textured.
Furniture from the object library is scattered over the rooms; the target's class never
appears among it, so the target's label is unique in the scene.

Difficulty and distance (the paper's easy / hard maps and close / medium / far targets):
- The target's path distance is the length of the shortest collision-free path of the disc
  robot (grid Dijkstra at `grid_resolution`, see vista.sim.occupancy) from the start to the
  nearest free cell within `approach_radius` = target radius + robot radius + 0.3 m of the
  target. Classes: close < distance_bounds[0] <= medium < distance_bounds[1] <= far.
- Visibility is measured by ray casting from the start camera (start (x, y), camera_height):
  towards every target vertex pulled 10 % towards the target's box centre; a ray sees the
  target when the first triangle it hits belongs to the target. `easy` needs at least
  `easy_visible_fraction` of those rays to see it, and the start heading faces the target;
  `hard` needs none of them, and no pixel of a 36-view panorama (12 headings x 3 pitches)
  rendered from the start camera may show the target. Verified on the final mesh.
- Generation retries deterministically: attempt k draws everything from
  numpy.random.default_rng([seed, k]); the first attempt whose target satisfies the requested
  difficulty and distance class is kept; RuntimeError after `max_attempts`.

Scenes are generated on the CPU (the ray casts above run in Warp on the CPU), so a (layout,
seed) gives bit-identical meshes whatever device renders them later.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy.ndimage import minimum_filter

from vista import labels as L
from vista.labels import DEFAULT_LABELS
from vista.sim.layout import Door, SceneLayout, Target
from vista.sim.objects import OBJECTS, SceneObject
from vista.sim.occupancy import OccupancyGrid
from vista.sim.shapes import Material, MeshBuilder, box, rotation_z

__all__ = ["Generated", "generate_layout", "target_points"]


@dataclass
class Generated:
    """One successful generation attempt: the mesh builder (geometry, labels, materials and both
    footprint sets) and the records of what it placed."""

    builder: MeshBuilder
    objects: list[SceneObject]
    target: Target
    start: np.ndarray  # [3] (x, y, psi)
    rooms: np.ndarray  # [R, 2, 2] lower / upper (x, y) corners
    doors: list[Door]


def generate_layout(name: str, seed: int, layout: SceneLayout) -> Generated:
    """Run the deterministic attempts (module docstring) until one meets the layout's difficulty
    and distance class. Raises RuntimeError after `layout.max_attempts`."""
    for attempt in range(layout.max_attempts):
        rng = np.random.default_rng([int(seed), attempt])
        result = _attempt(rng, layout)
        if result is not None:
            return Generated(*result)
    raise RuntimeError(
        f"scene {name!r} seed {seed}: no layout with difficulty={layout.difficulty!r} and distance="
        f"{layout.distance!r} found in {layout.max_attempts} attempts; try larger rooms, more rooms or other "
        "distance_bounds"
    )


def _pastel(rng) -> tuple[float, float, float]:
    return tuple(float(c) for c in 0.55 + 0.4 * rng.random(3))


def _wall_box(builder: MeshBuilder, a: float, b: float, fixed: float, axis: str, z0: float, z1: float,
              thickness: float, label: int, material: Material, obstacle: bool) -> None:
    """Box spanning [a, b] along `axis` ("x" or "y") at the other coordinate `fixed`, z in [z0, z1]."""
    length, centre = b - a, 0.5 * (a + b)
    if length <= 1e-6:
        return
    if axis == "x":
        size, cx, cy = (length, thickness, z1 - z0), centre, fixed
    else:
        size, cx, cy = (thickness, length, z1 - z0), fixed, centre
    builder.add(box(size), label, material, translation=(cx, cy, 0.5 * (z0 + z1)))
    if obstacle:
        builder.add_rect(cx, cy, 0.5 * size[0], 0.5 * size[1], 0.0, z0, z1)


def _structure(rng, layout: SceneLayout, builder: MeshBuilder):
    nx, ny = layout.rooms
    sx, sy = layout.room_size
    t, height = layout.wall_thickness, layout.wall_height
    width_x, width_y = nx * sx, ny * sy
    floor = Material("checker", (0.75, 0.72, 0.65), (0.45, 0.42, 0.38), scale=0.5)
    ceiling = Material("noise", (0.95, 0.95, 0.93), (0.8, 0.8, 0.78), scale=0.4)
    frame = Material("noise", (0.45, 0.3, 0.18), (0.3, 0.2, 0.1), scale=0.05)
    builder.add(box((width_x + 2 * t, width_y + 2 * t, 0.05)), L.FLOOR, floor,
                translation=(0.5 * width_x, 0.5 * width_y, -0.025))
    builder.add(box((width_x + 2 * t, width_y + 2 * t, 0.05)), L.CEILING, ceiling,
                translation=(0.5 * width_x, 0.5 * width_y, height + 0.025))

    def wall_material(axis: str) -> Material:
        kind = "stripes" if rng.random() < 0.5 else "noise"
        a = _pastel(rng)
        b = tuple(0.62 * c for c in a)
        stripe_axis = (1.0, 0.0, 0.0) if axis == "x" else (0.0, 1.0, 0.0)
        return Material(kind, a, b, scale=0.3 if kind == "stripes" else 0.25, axis=stripe_axis)

    # Outer walls, extended over the corners.
    for fixed in (-0.5 * t, width_y + 0.5 * t):
        _wall_box(builder, -t, width_x + t, fixed, "x", 0.0, height, t, L.WALL, wall_material("x"), True)
    for fixed in (-0.5 * t, width_x + 0.5 * t):
        _wall_box(builder, -t, width_y + t, fixed, "y", 0.0, height, t, L.WALL, wall_material("y"), True)

    # Interior walls: edges of the room-adjacency graph; a random spanning tree gets doorways.
    edges = []
    for ix in range(nx):
        for iy in range(ny):
            if ix + 1 < nx:
                edges.append(((ix, iy), (ix + 1, iy)))
            if iy + 1 < ny:
                edges.append(((ix, iy), (ix, iy + 1)))
    parent = {(ix, iy): (ix, iy) for ix in range(nx) for iy in range(ny)}

    def root(node):
        while parent[node] != node:
            node = parent[node]
        return node

    doors: list[Door] = []
    for k in rng.permutation(len(edges)):
        a, b = edges[k]
        ra, rb = root(a), root(b)
        tree = ra != rb
        if tree:
            parent[ra] = rb
        has_door = tree or rng.random() < layout.extra_door_prob
        if a[0] != b[0]:  # rooms side by side in x: the wall runs along y at x = b.x * sx
            axis, fixed, lo = "y", b[0] * sx, a[1] * sy
            span = sy
        else:
            axis, fixed, lo = "x", b[1] * sy, a[0] * sx
            span = sx
        material = wall_material(axis)
        if not has_door:
            _wall_box(builder, lo, lo + span, fixed, axis, 0.0, height, t, L.WALL, material, True)
            continue
        w, margin = layout.door_width, 0.4
        u = lo + rng.uniform(margin + 0.5 * w, span - margin - 0.5 * w)
        _wall_box(builder, lo, u - 0.5 * w, fixed, axis, 0.0, height, t, L.WALL, material, True)
        _wall_box(builder, u + 0.5 * w, lo + span, fixed, axis, 0.0, height, t, L.WALL, material, True)
        _wall_box(builder, u - 0.5 * w, u + 0.5 * w, fixed, axis, layout.door_height, height, t, L.WALL, material, False)
        post, depth = 0.06, t + 0.04
        _wall_box(builder, u - 0.5 * w, u - 0.5 * w + post, fixed, axis, 0.0, layout.door_height, depth,
                  L.DOOR_FRAME, frame, True)
        _wall_box(builder, u + 0.5 * w - post, u + 0.5 * w, fixed, axis, 0.0, layout.door_height, depth,
                  L.DOOR_FRAME, frame, True)
        _wall_box(builder, u - 0.5 * w, u + 0.5 * w, fixed, axis, layout.door_height - post, layout.door_height,
                  depth, L.DOOR_FRAME, frame, False)
        centre = (u, fixed) if axis == "x" else (fixed, u)
        doors.append(Door(centre, axis, w - 2 * post))
    rooms = np.array([[[ix * sx, iy * sy], [(ix + 1) * sx, (iy + 1) * sy]] for iy in range(ny) for ix in range(nx)])
    return doors, rooms


@dataclass(frozen=True)
class _ObjectGeometry:
    """A new object's parts rotated by yaw; its local box (centre [3], half extents [3]), each
    part's local box ([K, 2, 3] lower / upper corners) and the largest xy distance [K] of a part's
    vertices from its box's centre (equal to the box's half width for a round part)."""

    parts: list
    centre: np.ndarray
    half: np.ndarray
    rotation: np.ndarray
    part_boxes: np.ndarray
    part_radii: np.ndarray


def _object_geometry(name: str, rng, yaw: float) -> _ObjectGeometry:
    parts = OBJECTS[name](rng)
    local = np.concatenate([p[0] for p in parts])
    lo, hi = local.min(0), local.max(0)
    rotation = rotation_z(yaw)
    rotated = [(v @ rotation.T, f, m) for v, f, m in parts]
    part_boxes = np.stack([np.stack([v.min(0), v.max(0)]) for v, _, _ in parts])
    part_radii = np.array([np.linalg.norm(v[:, :2] - 0.5 * (b[0, :2] + b[1, :2]), axis=1).max()
                           for (v, _, _), b in zip(parts, part_boxes)])
    return _ObjectGeometry(rotated, 0.5 * (lo + hi), 0.5 * (hi - lo), rotation, part_boxes, part_radii)


def _add_object(builder: MeshBuilder, name: str, geometry: _ObjectGeometry, xy, yaw) -> SceneObject:
    """Place rotated parts so that the footprint centre lands on xy; returns the record."""
    half = geometry.half
    offset = geometry.rotation @ geometry.centre
    translation = np.array([xy[0] - offset[0], xy[1] - offset[1], 0.0])
    label_id = DEFAULT_LABELS.by_name(name).id
    first = builder.face_count
    for vertices, faces, material in geometry.parts:
        builder.add((vertices, faces), label_id, material, translation=translation)
    end = builder.face_count
    box = (float(xy[0]), float(xy[1]), float(half[0]), float(half[1]), float(yaw), 0.0, 2.0 * float(half[2]))
    lower, upper = geometry.part_boxes[:, 0], geometry.part_boxes[:, 1]
    centres = 0.5 * (lower + upper) @ geometry.rotation.T + translation
    halves = 0.5 * (upper - lower)
    # A part round about the vertical (a cone, a post, a sphere) is a disc; anything else its box.
    width = halves[:, :2].max(1)
    round_ = (geometry.part_radii <= width * 1.001) & (halves[:, :2].min(1) >= width * 0.999)
    rects = np.column_stack([centres[:, :2], halves[:, :2], np.full(len(centres), float(yaw)), lower[:, 2], upper[:, 2]])
    discs = np.column_stack([centres[:, :2], geometry.part_radii, lower[:, 2], upper[:, 2]])
    builder.add_object_footprint(box, rects[~round_], discs[round_])
    return SceneObject(name, label_id, (float(xy[0]), float(xy[1]), float(half[2])), float(yaw),
                       tuple(float(h) for h in half), float(np.hypot(half[0], half[1])), (first, end))


def _visible_fraction(cast, eye: np.ndarray, points: np.ndarray, target_faces: tuple[int, int] | None,
                      groups: int = 1) -> np.ndarray:
    """Share of rays eye -> points that reach their point (target_faces None) or hit the target first.

    points: [groups * P, 3]; returns [groups].
    """
    directions = points - eye
    distance = np.linalg.norm(directions, axis=1)
    origins = np.ascontiguousarray(np.broadcast_to(eye, points.shape))
    if target_faces is None:
        _, face, _ = cast(origins, directions, np.maximum(distance - 1e-3, 1e-4))
        seen = face.numpy() < 0
    else:
        _, face, _ = cast(origins, directions, distance + 1e-3)
        face = face.numpy()
        seen = (face >= target_faces[0]) & (face < target_faces[1])
    return seen.reshape(groups, -1).mean(1)


def _proxy_points(parts, centre_local, rotation, count: int, rng) -> np.ndarray:
    """Up to `count` vertices of the (rotated, not yet translated) object pulled 10 % to its centre."""
    vertices = np.concatenate([p[0] for p in parts])
    centre = rotation @ centre_local
    if len(vertices) > count:
        vertices = vertices[rng.choice(len(vertices), count, replace=False)]
    return centre + 0.9 * (vertices - centre)


def _cpu_renderer(builder: MeshBuilder):
    """A CPU Renderer of the builder's current mesh (generation always ray-casts on the CPU)."""
    from types import SimpleNamespace

    from vista.sim.render import Renderer

    vertices, faces, face_labels, face_materials, materials, _ = builder.build()
    mesh = SimpleNamespace(vertices=vertices, faces=faces, face_labels=face_labels,
                           face_materials=face_materials, materials=materials)
    return Renderer(mesh, device="cpu")


def _distance_class(distance: float, bounds) -> str:
    return "close" if distance < bounds[0] else ("medium" if distance < bounds[1] else "far")


def _place_clutter(rng, layout: SceneLayout, builder: MeshBuilder, rooms, start_xy, door_xy, band) -> list[SceneObject]:
    """Scatter `furniture_per_room` non-target objects per room by rejection sampling: clear of
    other obstacles (circle around the footprint + 0.1 m), of the start and of the doorways."""
    objects: list[SceneObject] = []
    classes = [c for c in OBJECTS if c != layout.target]
    for lo, hi in rooms:
        for _ in range(layout.furniture_per_room):
            cls = classes[rng.integers(len(classes))]
            yaw = float(rng.integers(4) * np.pi / 2 + rng.normal(0.0, 0.15))
            geometry = _object_geometry(cls, rng, yaw)
            radius = float(np.hypot(geometry.half[0], geometry.half[1]))
            inset = radius + layout.wall_thickness / 2 + 0.05
            if np.any(hi - lo <= 2 * inset):
                continue
            for _ in range(20):
                xy = rng.uniform(lo + inset, hi - inset)
                if builder.footprints().clearance(xy[None], band)[0] < radius + 0.1:
                    continue
                if np.linalg.norm(xy - start_xy) < radius + layout.robot_radius + 0.4:
                    continue
                if len(door_xy) and np.min(np.linalg.norm(door_xy - xy, axis=1)) < radius + layout.door_width:
                    continue
                objects.append(_add_object(builder, cls, geometry, xy, yaw))
                break
    return objects


def _target_candidates(layout: SceneLayout, builder: MeshBuilder, grid: OccupancyGrid, geodesic, start_xy,
                       door_xy, half, rotation, approach) -> np.ndarray:
    """Flat cell indices where the target (half extents, rotation) fits, away from doors and the
    start, with a lower bound of its path distance in the requested class."""
    radius = float(np.hypot(half[0], half[1]))
    centres = grid.cell_centres().reshape(-1, 2)
    ok = np.ones(len(centres), dtype=bool)
    if len(door_xy):
        door_distance = np.linalg.norm(centres[:, None] - door_xy[None], axis=-1).min(1)
        ok &= door_distance > radius + 0.5 * layout.door_width + 2 * layout.robot_radius
    ok &= np.linalg.norm(centres - start_xy, axis=1) > radius + layout.robot_radius + 0.3
    # Path distance lower bound: the smallest geodesic distance within the approach disc.
    cells = int(math.ceil(approach / layout.grid_resolution))
    yy, xx = np.mgrid[-cells:cells + 1, -cells:cells + 1]
    disc = np.hypot(yy, xx) * layout.grid_resolution <= approach
    estimate = minimum_filter(np.where(np.isfinite(geodesic), geodesic, 1e9), footprint=disc, mode="constant",
                              cval=1e9).reshape(-1)
    ok &= (estimate < 1e8) & (estimate >= layout.min_target_distance)
    if layout.distance != "any":
        lo_d, hi_d = {"close": (0.0, layout.distance_bounds[0]), "medium": layout.distance_bounds,
                      "far": (layout.distance_bounds[1], np.inf)}[layout.distance]
        # The estimate is a lower bound (the target itself removes free cells): keep a little slack.
        ok &= (estimate >= lo_d - 0.3) & (estimate < hi_d)
    # The target's footprint rectangle must fit: clearance > 0.1 m at a 7 x 7 lattice over it.
    index = np.flatnonzero(ok)
    if len(index) == 0:
        return index
    obstacles = builder.footprints()
    index = index[obstacles.clearance(centres[index]) > 0.1]
    if len(index) == 0:  # every candidate centre is inside an obstacle's margin: this attempt has none
        return index
    u = np.linspace(-1.0, 1.0, 7)
    lattice = np.stack(np.meshgrid(u * half[0], u * half[1]), -1).reshape(-1, 2) @ rotation[:2, :2].T
    samples = (centres[index][:, None, :] + lattice[None]).reshape(-1, 2)
    fit = (obstacles.clearance(samples) > 0.1).reshape(len(index), -1).all(1)
    return index[fit]


def _attempt(rng: np.random.Generator, layout: SceneLayout):
    """One generation attempt: (builder, objects, target, start, rooms, doors), or None when the
    requested difficulty / distance class cannot be met with this attempt's layout."""
    builder = MeshBuilder()
    doors, rooms = _structure(rng, layout, builder)
    band = (0.05, layout.robot_height)
    door_xy = np.array([d.center for d in doors]).reshape(-1, 2)

    # Start pose: a random room, away from its walls.
    room = rooms[rng.integers(len(rooms))]
    margin = 0.6
    start_xy = rng.uniform(room[0] + margin, room[1] - margin)
    start_yaw = float(rng.uniform(-np.pi, np.pi))
    objects = _place_clutter(rng, layout, builder, rooms, start_xy, door_xy, band)

    lower = np.array([-layout.wall_thickness, -layout.wall_thickness])
    upper = np.array(layout.rooms) * np.array(layout.room_size) + layout.wall_thickness
    grid = OccupancyGrid.from_footprints(builder.footprints(), lower, upper, layout.grid_resolution, layout.robot_radius, band)
    if not grid.is_free(start_xy[None])[0]:
        return None
    geodesic = grid.geodesic(start_xy)

    # Target: candidate cells, then a cheap visibility screen without the target in the mesh.
    target_yaw = float(rng.uniform(-np.pi, np.pi))
    geometry = _object_geometry(layout.target, rng, target_yaw)
    parts, centre_local, half, rotation = geometry.parts, geometry.centre, geometry.half, geometry.rotation
    approach = float(np.hypot(half[0], half[1])) + layout.robot_radius + 0.3
    candidates = _target_candidates(layout, builder, grid, geodesic, start_xy, door_xy, half, rotation, approach)
    if len(candidates) == 0:
        return None
    centres = grid.cell_centres().reshape(-1, 2)
    eye = np.array([start_xy[0], start_xy[1], layout.camera_height])
    proxy = _proxy_points(parts, centre_local, rotation, 24, rng)
    offset = rotation @ centre_local
    if layout.difficulty != "any":
        points = (centres[candidates][:, None, :] - offset[None, None, :2])
        points = np.concatenate([points, np.zeros(points.shape[:2] + (1,))], -1)
        points = (points + proxy[None]).reshape(-1, 3)
        fraction = _visible_fraction(_cpu_renderer(builder).cast, eye, points, None, groups=len(candidates))
        if layout.difficulty == "easy":
            candidates = candidates[fraction >= min(1.0, layout.easy_visible_fraction + 0.1)]
        else:
            candidates = candidates[fraction == 0.0]
    if len(candidates) == 0:
        return None

    # Verify a few candidates on the final mesh: path distance class and visibility.
    for choice in rng.permutation(candidates)[:4]:
        trial = builder.copy()
        xy = centres[choice]
        target_obj = _add_object(trial, layout.target, geometry, xy, target_yaw)
        grid_t = OccupancyGrid.from_footprints(trial.footprints(), lower, upper, layout.grid_resolution, layout.robot_radius, band)
        if not grid_t.is_free(start_xy[None])[0]:
            continue
        geo = grid_t.geodesic(start_xy)
        near = np.linalg.norm(grid_t.cell_centres() - xy, axis=-1) <= approach
        reach = geo[near & np.isfinite(geo)]
        if len(reach) == 0:
            continue
        path = float(reach.min())
        klass = _distance_class(path, layout.distance_bounds)
        if (layout.distance != "any" and klass != layout.distance) or path < layout.min_target_distance:
            continue
        renderer = _cpu_renderer(trial)
        visible = float(_visible_fraction(renderer.cast, eye, _target_points(trial, target_obj), target_obj.faces)[0])
        if layout.difficulty == "easy" and visible < layout.easy_visible_fraction:
            continue
        if layout.difficulty == "hard" and (visible > 0.0 or _seen_in_panorama(renderer, eye, target_obj.label_id)):
            continue
        yaw0 = start_yaw
        if layout.difficulty == "easy":
            yaw0 = float(np.arctan2(xy[1] - start_xy[1], xy[0] - start_xy[0]))
        target = Target(target_obj.label_id, layout.target, target_obj.position, klass, path, approach, visible)
        return trial, objects + [target_obj], target, np.array([start_xy[0], start_xy[1], yaw0]), rooms, doors
    return None


def _seen_in_panorama(renderer, eye: np.ndarray, label_id: int) -> bool:
    """Whether any pixel of 36 views around `eye` (12 headings x pitch -30, 0, +30 degrees,
    60 degree field of view, 64 x 48) shows `label_id`: catches slivers between sample points."""
    from vista.cameras import Cameras
    from vista.geometry import intrinsics_from_fov, pose6_to_c2w

    yaws = np.linspace(-np.pi, np.pi, 12, endpoint=False)
    poses = np.array([[eye[0], eye[1], eye[2], 0.0, pitch, yaw] for yaw in yaws for pitch in (-0.52, 0.0, 0.52)])
    views = renderer.render(Cameras(intrinsics_from_fov(60.0, 64, 48), pose6_to_c2w(torch.from_numpy(poses)), 64, 48))
    return bool((views.labels == label_id).any())


def target_points(vertices: np.ndarray, faces: np.ndarray, face_range: tuple[int, int]) -> np.ndarray:
    """The visibility test's sample points: the object's vertices pulled 10 % to its box centre."""
    used = np.unique(faces[face_range[0]:face_range[1]].reshape(-1))
    points = vertices[used].astype(np.float64)
    centre = 0.5 * (points.min(0) + points.max(0))
    return centre + 0.9 * (points - centre)


def _target_points(builder: MeshBuilder, obj: SceneObject) -> np.ndarray:
    vertices, faces, *_ = builder.build()
    return target_points(vertices, faces, obj.faces)
