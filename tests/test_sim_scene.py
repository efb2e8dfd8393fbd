"""Procedural scenes: determinism, difficulty (checked by independent ray casts), distances, I/O."""

from __future__ import annotations

import heapq
import json
import math

import numpy as np
import pytest
import torch

from tests.sim_helpers import moller_trumbore
from vista.cameras import Cameras
from vista.geometry import intrinsics_from_fov, pose6_to_c2w
from vista.sim import labels as L
from vista.sim.labels import DEFAULT_LABELS, Label, LabelTable
from vista.sim.objects import OBJECTS
from vista.sim.scene import Scene, make_scene, target_points
from vista.sim.shapes import box, extrusion, frustum, sphere


def _triangles(scene):
    v = scene.vertices.double().numpy()
    f = scene.faces.numpy()
    return v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]


def _seen_fraction(scene, points):
    """Share of rays from the start camera to `points` whose first hit is a target triangle (numpy MT)."""
    eye = np.array([*scene.start_state[:2].double().numpy(), scene.layout.camera_height])
    directions = points - eye
    distance = np.linalg.norm(directions, axis=1)
    directions /= distance[:, None]
    t, face = moller_trumbore(np.broadcast_to(eye, points.shape).copy(), directions, *_triangles(scene))
    first, end = scene.target_object.faces
    seen = (face >= first) & (face < end) & (t <= distance + 1e-3)
    return seen.mean()


def _target_surface_points(scene):
    """Target vertices pulled 10 % inwards plus its triangle centroids pulled 2 mm along -normal."""
    obj = scene.target_object
    v, f = scene.vertices.double().numpy(), scene.faces.numpy()[obj.faces[0]:obj.faces[1]]
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    centroids = (a + b + c) / 3 - 0.002 * n
    return target_points(v, scene.faces.numpy(), obj.faces), centroids


def _start_panorama_labels(scene, device="cpu"):
    """Label images of 12 views around the start camera (full turn, pitched -30, 0, +30 degrees)."""
    x, y, _ = scene.start_state.tolist()
    yaws = np.linspace(-np.pi, np.pi, 12, endpoint=False)
    poses = [[x, y, scene.layout.camera_height, 0.0, p, yaw] for yaw in yaws for p in (-0.5, 0.0, 0.5)]
    K = intrinsics_from_fov(60.0, 96, 72)
    views = scene.renderer(device).render(Cameras(K, pose6_to_c2w(torch.tensor(poses)), 96, 72))
    return views.labels


def test_scene_deterministic_per_seed():
    a, b = make_scene("default", seed=3), make_scene("default", seed=3)
    for name in ("vertices", "faces", "face_labels", "face_materials", "start_state"):
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    assert a.target == b.target and a.materials == b.materials
    c = make_scene("default", seed=4)
    assert a.vertices.shape != c.vertices.shape or not torch.equal(a.vertices, c.vertices)


def test_scene_contents_and_labels():
    scene = make_scene("easy", seed=1)
    labels = scene.face_labels.numpy()
    assert scene.faces.shape[0] == labels.shape[0] == scene.face_materials.shape[0]
    assert set(np.unique(labels)) <= set(DEFAULT_LABELS) and 0 not in labels
    for structural in (L.WALL, L.FLOOR, L.CEILING, L.DOOR_FRAME):
        assert (labels == structural).any()
    # The target's class appears exactly on the target's own triangles.
    first, end = scene.target_object.faces
    target_faces = np.flatnonzero(labels == scene.target.label_id)
    assert np.array_equal(target_faces, np.arange(first, end))
    lower, upper = scene.bounds
    assert float(lower[2]) < 0 and float(upper[2]) == pytest.approx(scene.layout.wall_height + 0.05, abs=1e-4)
    # Every material is used; rooms cover the floor plan.
    assert scene.face_materials.max() == len(scene.materials) - 1
    assert scene.rooms.shape == (4, 2, 2)


def test_unknown_scene_name_and_bad_layout():
    with pytest.raises(ValueError, match="'kitchen'"):
        make_scene("kitchen")
    with pytest.raises(ValueError, match="colour"):
        make_scene("default", colour="red")
    with pytest.raises(ValueError, match="difficulty"):
        make_scene("default", difficulty="medium")
    with pytest.raises(ValueError, match="target"):
        make_scene("default", target="unicorn")
    with pytest.raises(ValueError, match="seed"):
        make_scene("default", seed=-1)
    with pytest.raises(ValueError, match="rooms"):
        make_scene("default", rooms=("a", "b"))
    with pytest.raises(ValueError, match="wall_height"):
        make_scene("default", wall_height="high")


@pytest.mark.parametrize("seed,target,distance", [(0, "wagon", "any"), (1, "ladder", "close")])
def test_hard_scene_hides_target(seed, target, distance):
    scene = make_scene("hard", seed=seed, target=target, distance=distance)
    assert scene.target.visible_fraction == 0.0
    shrunk, centroids = _target_surface_points(scene)
    assert _seen_fraction(scene, shrunk) == 0.0  # independent numpy ray casts
    assert _seen_fraction(scene, centroids) == 0.0
    assert not (_start_panorama_labels(scene) == scene.target.label_id).any()


def test_an_attempt_without_target_room_tries_again():
    """The CPU study's hard map, far wagon, seed 2: an attempt whose candidate centres all lie
    inside obstacles' margins once crashed (an empty reshape); it must yield no candidate, so the
    next attempt runs, and the scene keeps the distance class and the hidden target."""
    scene = make_scene("hard", seed=2, target="wagon", distance="far", rooms=(2, 1), room_size=(4.0, 4.0),
                       door_width=1.2)
    assert scene.target.name == "wagon" and scene.target.distance_class == "far"
    assert scene.target.path_distance >= scene.layout.distance_bounds[1] - 0.3
    assert scene.target.visible_fraction == 0.0


@pytest.mark.parametrize("seed", [0, 2])
def test_easy_scene_shows_target(seed):
    scene = make_scene("easy", seed=seed)
    shrunk, _ = _target_surface_points(scene)
    seen = _seen_fraction(scene, shrunk)
    assert seen >= scene.layout.easy_visible_fraction
    assert seen == pytest.approx(scene.target.visible_fraction, abs=0.05)
    # The start camera faces the target: it appears in the first image.
    K = intrinsics_from_fov(70.0, 80, 60)
    c2w = pose6_to_c2w(torch.tensor([*scene.start_state[:2].tolist(), scene.layout.camera_height, 0.0, 0.0,
                                     float(scene.start_state[2])]))
    labels = scene.renderer("cpu").render(Cameras(K, c2w, 80, 60)).labels
    assert (labels == scene.target.label_id).sum() > 20


def _dijkstra_python(free: np.ndarray, start: tuple[int, int], resolution: float) -> np.ndarray:
    """Independent 8-connected Dijkstra (no corner cutting) over a boolean grid."""
    ny, nx = free.shape
    dist = np.full(free.shape, np.inf)
    dist[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (y, x) = heapq.heappop(heap)
        if d > dist[y, x]:
            continue
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dy == dx == 0:
                    continue
                yy, xx = y + dy, x + dx
                if not (0 <= yy < ny and 0 <= xx < nx) or not free[yy, xx]:
                    continue
                if dy and dx and not (free[y + dy, x] and free[y, x + dx]):
                    continue
                nd = d + resolution * (math.sqrt(2.0) if dy and dx else 1.0)
                if nd < dist[yy, xx]:
                    dist[yy, xx] = nd
                    heapq.heappush(heap, (nd, (yy, xx)))
    return dist


def test_distance_classes_ordered_and_path_lengths_exact():
    scenes = {d: make_scene("hard", seed=0, target="ladder", distance=d) for d in ("close", "medium", "far")}
    lo, hi = scenes["close"].layout.distance_bounds
    assert scenes["close"].target.path_distance < lo <= scenes["medium"].target.path_distance < hi
    assert scenes["far"].target.path_distance >= hi
    for klass, scene in scenes.items():
        assert scene.target.distance_class == klass
        grid = scene.occupancy()
        iy, ix, _ = grid.to_cell(scene.start_state[None, :2].double().numpy())
        reference = _dijkstra_python(grid.free, (int(iy[0]), int(ix[0])), grid.resolution)
        np.testing.assert_allclose(grid.geodesic(scene.start_state[:2].double().numpy()), reference, atol=1e-9)
        near = np.linalg.norm(grid.cell_centres() - np.array(scene.target.position[:2]), axis=-1)
        near = near <= scene.target.approach_radius
        assert reference[near].min() == pytest.approx(scene.target.path_distance, abs=1e-9)
        straight = np.linalg.norm(np.array(scene.target.position[:2]) - scene.start_state[:2].double().numpy())
        assert scene.target.path_distance >= straight - scene.target.approach_radius - grid.resolution


def test_json_round_trip_identical_meshes(tmp_path):
    scene = make_scene("hard", seed=2, target="sofa")
    text = scene.to_json()
    data = json.loads(text)
    assert data["seed"] == 2 and data["layout"]["target"] == "sofa" and data["name"] == "hard"
    again = Scene.from_json(text)
    for name in ("vertices", "faces", "face_labels", "face_materials", "start_state"):
        assert torch.equal(getattr(scene, name), getattr(again, name)), name
    assert again.target == scene.target
    loaded = Scene.load(scene.save(tmp_path / "scene.json"))
    assert torch.equal(loaded.vertices, scene.vertices)
    data["mesh_sha256"] = "0" * 64
    with pytest.warns(UserWarning, match="differs"):
        Scene.from_json(json.dumps(data))


@pytest.mark.parametrize(
    "text,match",
    [
        ("{not json", "malformed"),
        ("[1, 2]", "expected an object"),
        (json.dumps({"format": "other", "version": 1, "name": "x", "seed": 0, "layout": {}}), "format"),
        (json.dumps({"format": "vista-scene", "version": 1, "name": "x", "layout": {}}), "seed"),
        (json.dumps({"format": "vista-scene", "version": 1, "name": "x", "seed": "a", "layout": {}}), "seed"),
        (json.dumps({"format": "vista-scene", "version": 1, "name": "x", "seed": 0, "layout": {"rooms": 3}}), "rooms"),
        (json.dumps({"format": "vista-scene", "version": 1, "name": "x", "seed": 0, "layout": {"foo": 1}}), "foo"),
    ],
)
def test_malformed_scene_json(text, match):
    with pytest.raises(ValueError, match=match):
        Scene.from_json(text)


def test_missing_scene_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.json"):
        Scene.load(tmp_path / "nope.json")


def test_export_obj_and_ply_read_back(tmp_path):
    scene = make_scene("default", seed=1)
    vertices, faces, labels = scene.vertices.numpy(), scene.faces.numpy(), scene.face_labels.numpy()
    obj_v, obj_f, obj_l, group = [], [], [], None
    names = {label.name.replace(" ", "_"): label.id for label in DEFAULT_LABELS.values()}
    for line in scene.export_obj(tmp_path / "s.obj").read_text().splitlines():
        if line.startswith("v "):
            obj_v.append([float(x) for x in line.split()[1:]])
        elif line.startswith("g "):
            group = names[line.split()[1]]
        elif line.startswith("f "):
            obj_f.append([int(x) - 1 for x in line.split()[1:]])
            obj_l.append(group)
    np.testing.assert_allclose(np.array(obj_v), vertices, atol=1e-6)
    order = np.argsort(labels, kind="stable")  # the OBJ groups faces by label, stable inside a group
    assert np.array_equal(np.array(obj_f), faces[order]) and np.array_equal(np.array(obj_l), labels[order])

    lines = scene.export_ply(tmp_path / "s.ply").read_text().splitlines()
    end = lines.index("end_header")
    header = lines[:end]
    n_v = int(next(h for h in header if h.startswith("element vertex")).split()[-1])
    n_f = int(next(h for h in header if h.startswith("element face")).split()[-1])
    assert "property int label" in header and (n_v, n_f) == (len(vertices), len(faces))
    ply_v = np.array([[float(x) for x in line.split()] for line in lines[end + 1:end + 1 + n_v]])
    ply_f = np.array([[int(x) for x in line.split()] for line in lines[end + 1 + n_v:end + 1 + n_v + n_f]])
    np.testing.assert_allclose(ply_v, vertices, atol=1e-6)
    assert (ply_f[:, 0] == 3).all() and np.array_equal(ply_f[:, 1:4], faces) and np.array_equal(ply_f[:, 4], labels)


def test_label_table_json_and_lookup():
    table = LabelTable.from_json(DEFAULT_LABELS.to_json())
    assert table == DEFAULT_LABELS and len(table) == 15
    assert table[0].name == "nothing" and table.by_name("ladder").description == "a wooden step ladder"
    assert set(OBJECTS) <= set(table.names())
    with pytest.raises(ValueError, match="unicorn"):
        table.by_name("unicorn")
    with pytest.raises(KeyError):
        table[99]
    with pytest.raises(ValueError, match="duplicate id"):
        LabelTable([Label(1, "a", "x"), Label(1, "b", "y")])
    with pytest.raises(ValueError, match="malformed"):
        LabelTable.from_json("{")
    with pytest.raises(ValueError, match="labels\\[0\\]"):
        LabelTable.from_json('{"labels": [{"id": 1}]}')


def _edges_closed(faces: np.ndarray) -> bool:
    """Every directed edge appears once and its reverse once: closed, consistently wound."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    directed = {tuple(e) for e in edges.tolist()}
    return len(directed) == len(edges) and all((b, a) in directed for a, b in directed)


def _volume(vertices, faces) -> float:
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_primitives_closed_outward_with_exact_volumes():
    v, f = box((1.0, 2.0, 3.0))
    assert _edges_closed(f) and _volume(v, f) == pytest.approx(6.0)
    n = 16
    v, f = frustum(0.5, 0.5, 2.0, n)  # a regular n-gon prism
    assert _edges_closed(f) and _volume(v, f) == pytest.approx(0.5 * n * 0.25 * math.sin(2 * math.pi / n) * 2.0)
    v, f = frustum(0.5, 0.0, 1.5, n)  # a pyramid: area * h / 3
    assert _edges_closed(f) and _volume(v, f) == pytest.approx(0.5 * n * 0.25 * math.sin(2 * math.pi / n) * 0.5)
    v, f = sphere(1.0, 16, 24)
    assert _edges_closed(f) and 0.9 * 4 / 3 * math.pi < _volume(v, f) < 4 / 3 * math.pi
    l_shape = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 3], [0, 3]]  # non-convex, area 4
    for polygon in (l_shape, l_shape[::-1]):
        v, f = extrusion(polygon, 0.5)
        assert _edges_closed(f) and _volume(v, f) == pytest.approx(2.0)


def test_every_object_class_builds_on_the_floor():
    rng = np.random.default_rng(0)
    for name, builder in OBJECTS.items():
        parts = builder(rng)
        points = np.concatenate([p[0] for p in parts])
        assert np.isfinite(points).all(), name
        assert points[:, 2].min() == pytest.approx(0.0, abs=1e-6), name
        assert 0.3 < points[:, 2].max() < 2.1, name
        for vertices, faces, _ in parts:
            assert faces.min() >= 0 and faces.max() < len(vertices) and _volume(vertices, faces) > 0, name


def _surface_samples(vertices: np.ndarray, faces: np.ndarray, count: int, rng) -> np.ndarray:
    """Uniform points [count, 3] on a triangle mesh (area-weighted)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    tri = rng.choice(len(faces), size=count, p=area / area.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    return a[tri] + u[:, None] * (b[tri] - a[tri]) + v[:, None] * (c[tri] - a[tri])


@pytest.mark.parametrize("name", ["wagon", "traffic cone"])
def test_collision_footprints_follow_the_parts(name):
    """The robot collides with an object's parts, not its whole box: around a wagon (boxes: body,
    wheels, 3 cm handle) and a cone (a disc: its body above the base plate) the collision
    clearance equals the xy distance to the mesh surface in the robot's band (brute force over
    dense surface samples); it never undercuts the layout box's clearance; and the layout
    footprints, which place everything else, are the whole-object boxes as before."""
    from vista.sim.shapes import Footprints

    scene = next(s for s in (make_scene("hard", seed=seed) for seed in range(8))
                 if any(o.name == name for o in s.objects))
    obj = next(o for o in scene.objects if o.name == name)
    band = (0.05, scene.layout.robot_height)
    vertices, faces = scene.vertices.numpy().astype(np.float64), scene.faces.numpy()[obj.faces[0]:obj.faces[1]]
    rng = np.random.default_rng(0)
    surface = _surface_samples(vertices, faces, 400_000, rng)
    surface = surface[(surface[:, 2] >= band[0]) & (surface[:, 2] <= band[1])]
    cx, cy = obj.position[:2]
    ring = rng.uniform(-1.0, 1.0, (300, 2)) * (obj.radius + 0.3) + np.array([cx, cy])
    brute = np.min(np.linalg.norm(ring[:, None, :] - surface[None, :, :2], axis=-1), axis=1)

    def object_shapes(footprints):
        # The object's own shapes: those whose centre lies within its circle.
        def near(shapes):
            return shapes[np.hypot(shapes[:, 0] - cx, shapes[:, 1] - cy) <= obj.radius + 1e-6]
        return Footprints(near(footprints.rects), near(footprints.discs))

    parts = object_shapes(scene.collision_footprints).clearance(ring, band)
    whole = object_shapes(scene.footprints).clearance(ring, band)
    outside = brute > 0.02  # the sampled surface has no inside: compare where the point is outside
    np.testing.assert_allclose(parts[outside], brute[outside], atol=0.012)
    assert np.all(parts >= whole - 1e-6)
    assert len(object_shapes(scene.footprints).rects) == 1 and len(object_shapes(scene.footprints).discs) == 0
    # Somewhere the whole box blocks the robot and the parts do not (the handle's sides, the plate's corners).
    radius = scene.layout.robot_radius
    assert np.any((whole < radius) & (parts > radius + 0.05))
