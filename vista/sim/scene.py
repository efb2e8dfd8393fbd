"""A generated indoor scene (triangle mesh with labels and materials, floor plan, target) and its I/O.

    scene = make_scene("hard", seed=0, target="sofa", distance="medium")
    scene.renderer().render(Cameras(K, c2w, width, height))   # vista.sim.render
    scene.clearance(xy), scene.at_target(xy), scene.occupancy()
    Scene.from_json(scene.to_json()); scene.save(path); Scene.load(path); scene.export_obj(path)

Generation (rooms, doorways, furniture, the target's difficulty and distance class, the
deterministic retries) is in vista/sim/generation.py, its parameters (`SceneLayout`, `PRESETS`)
in vista/sim/layout.py. A (layout, seed) gives bit-identical meshes whatever device renders them
later, so `to_json()` stores the layout and seed (plus a hash of the mesh to detect a generator
change) and `from_json()` regenerates the same scene.
"""

from __future__ import annotations

import hashlib
import json
import pathlib
import warnings
from dataclasses import dataclass, field

import numpy as np
import torch

from vista.config import to_config
from vista.sim.generation import generate_layout, target_points
from vista.labels import DEFAULT_LABELS, LabelTable
from vista.sim.layout import DIFFICULTIES, DISTANCE_CLASSES, PRESETS, Door, SceneLayout, Target
from vista.sim.objects import SceneObject
from vista.sim.occupancy import OccupancyGrid
from vista.sim.shapes import Footprints, Material

__all__ = ["DIFFICULTIES", "DISTANCE_CLASSES", "PRESETS", "Door", "Scene", "SceneLayout", "Target", "generate",
           "make_scene", "target_points"]

FORMAT = "vista-scene"
VERSION = 1


@dataclass
class Scene:
    """A generated scene (arrays are CPU torch tensors; they move to a device when rendered).

    The floor-plan queries (`clearance`, `at_target`, `occupancy`) take and return numpy arrays:
    they are CPU planning helpers (grid search with scipy), not per-pixel work.

    Attributes:
        name, seed, layout: what generated it.
        vertices: [V, 3] float32 metres; faces: [F, 3] int32; face_labels: [F] int32;
        face_materials: [F] int32 indices into `materials`.
        labels: the LabelTable of face_labels.
        footprints: layout shapes (walls, whole-object boxes): `occupancy`, hence capture tours,
            candidate cameras and the search's shortest paths, as when the scene was generated.
        collision_footprints: collision shapes (walls, object parts' boxes): `clearance`, hence the
            robot's collision checks.
        objects: every placed object (the target included).
        target: the search target.
        start_state: [3] float32 (x, y, psi) of the robot at the start.
        rooms: [R, 2, 2] float32 lower / upper (x, y) corners of the rooms.
        doors: the doorways.
    """

    name: str
    seed: int
    layout: SceneLayout
    vertices: torch.Tensor
    faces: torch.Tensor
    face_labels: torch.Tensor
    face_materials: torch.Tensor
    materials: list[Material]
    labels: LabelTable
    footprints: Footprints
    collision_footprints: Footprints
    objects: list[SceneObject]
    target: Target
    start_state: torch.Tensor
    rooms: torch.Tensor
    doors: list[Door]
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __repr__(self) -> str:
        t = self.target
        return (f"Scene({self.name!r}, seed={self.seed}, rooms={self.layout.rooms}, triangles={self.faces.shape[0]}, "
                f"objects={len(self.objects)}, target={t.name!r} {t.distance_class} {t.path_distance:.2f} m, "
                f"visible={t.visible_fraction:.2f})")

    @property
    def bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(lower [3], upper [3]) of the mesh, metres."""
        return self.vertices.min(0).values, self.vertices.max(0).values

    @property
    def target_object(self) -> SceneObject:
        return next(obj for obj in self.objects if obj.name == self.target.name)

    def mesh_hash(self) -> str:
        digest = hashlib.sha256()
        for array in (self.vertices, self.faces, self.face_labels, self.face_materials):
            digest.update(array.numpy().tobytes())
        return digest.hexdigest()

    def at_target(self, xy) -> np.ndarray:
        """[N] bool: points xy [N, 2] lie within the target's approach radius (the success test of
        an object search; `target.path_distance` is the shortest path to that disc's free cells)."""
        xy = np.asarray(xy.detach().cpu() if isinstance(xy, torch.Tensor) else xy, dtype=np.float64).reshape(-1, 2)
        return np.linalg.norm(xy - np.asarray(self.target.position[:2]), axis=1) <= self.target.approach_radius

    def clearance(self, xy) -> np.ndarray:
        """[N] distance from points xy [N, 2] to the nearest obstacle part in the robot's height band
        (`collision_footprints`).

        Negative inside obstacles and outside the floor plan (beyond the outer walls' inner faces).
        """
        xy = np.asarray(xy.detach().cpu() if isinstance(xy, torch.Tensor) else xy, dtype=np.float64).reshape(-1, 2)
        extent = np.array(self.layout.rooms, dtype=np.float64) * np.array(self.layout.room_size)
        inside = np.minimum(xy, extent - xy).min(1)
        return np.minimum(self.collision_footprints.clearance(xy, (0.05, self.layout.robot_height)), inside)

    def occupancy(self, resolution: float | None = None, radius: float | None = None) -> OccupancyGrid:
        """OccupancyGrid of the floor plan on the layout footprints (whole-object boxes, a conservative
        superset of the collision shapes), defaults: layout.grid_resolution, layout.robot_radius; cached."""
        resolution = float(resolution or self.layout.grid_resolution)
        radius = float(self.layout.robot_radius if radius is None else radius)
        key = ("occupancy", resolution, radius)
        if key not in self._cache:
            lower, upper = self.bounds
            self._cache[key] = OccupancyGrid.from_footprints(self.footprints, lower[:2].numpy(), upper[:2].numpy(),
                                                             resolution, radius, (0.05, self.layout.robot_height))
        return self._cache[key]

    def renderer(self, device=None, **kwargs):
        """A cached `vista.sim.Renderer` of this scene on `device` (kwargs: settings, depth_sensor)."""
        from vista import device as vista_device
        from vista.sim.render import Renderer

        device = vista_device.resolve(device)
        if kwargs:
            return Renderer(self, device=device, **kwargs)
        key = ("renderer", device)
        if key not in self._cache:
            self._cache[key] = Renderer(self, device=device)
        return self._cache[key]

    # -- serialisation -------------------------------------------------------------------------

    def to_dict(self) -> dict:
        return {"format": FORMAT, "version": VERSION, "name": self.name, "seed": int(self.seed),
                "layout": self.layout.to_dict(), "mesh_sha256": self.mesh_hash()}

    def to_json(self, indent: int | None = 2) -> str:
        """The parameters and seed that regenerate this scene, as JSON text."""
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_json(cls, text) -> Scene:
        """Regenerate a scene from `to_json()` text (or the parsed dict). ValueError if malformed."""
        if isinstance(text, dict):
            data = text
        else:
            try:
                data = json.loads(text)
            except (json.JSONDecodeError, TypeError) as error:
                raise ValueError(f"scene JSON: malformed ({error})") from error
        if not isinstance(data, dict):
            raise ValueError(f"scene JSON: expected an object, got {type(data).__name__}")
        if data.get("format") != FORMAT:
            raise ValueError(f"scene JSON: 'format' must be {FORMAT!r}, got {data.get('format')!r}")
        if data.get("version") != VERSION:
            raise ValueError(f"scene JSON: 'version' must be {VERSION}, got {data.get('version')!r}")
        for key in ("name", "seed", "layout"):
            if key not in data:
                raise ValueError(f"scene JSON: missing {key!r}")
        seed = data["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"scene JSON: 'seed' must be a non-negative int, got {seed!r}")
        layout = to_config(SceneLayout, data["layout"], "scene JSON: layout")
        scene = generate(str(data["name"]), seed, layout)
        expected = data.get("mesh_sha256")
        if expected is not None and expected != scene.mesh_hash():
            warnings.warn(f"scene JSON: the regenerated mesh of {data['name']!r} seed {seed} differs from the one "
                          "that was saved (generator changed since)", stacklevel=2)
        return scene

    def save(self, path) -> pathlib.Path:
        path = pathlib.Path(path)
        path.write_text(self.to_json())
        return path

    @classmethod
    def load(cls, path) -> Scene:
        path = pathlib.Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"scene file {path} does not exist")
        return cls.from_json(path.read_text())

    def export_obj(self, path) -> pathlib.Path:
        """Wavefront OBJ with one group per label (`g <label name>`); label ids in comments."""
        path = pathlib.Path(path)
        vertices, faces, face_labels = self.vertices.numpy(), self.faces.numpy(), self.face_labels.numpy()
        lines = [f"# VISTA scene {self.name!r} seed {self.seed}", f"# {len(vertices)} vertices, {len(faces)} faces"]
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices.tolist()]
        for label_id in np.unique(face_labels).tolist():
            name = self.labels[label_id].name if label_id in self.labels else f"label_{label_id}"
            lines.append(f"# label {label_id} {name}")
            lines.append(f"g {name.replace(' ', '_')}")
            chunk = faces[face_labels == label_id] + 1
            lines += [f"f {a} {b} {c}" for a, b, c in chunk.tolist()]
        path.write_text("\n".join(lines) + "\n")
        return path

    def export_ply(self, path) -> pathlib.Path:
        """ASCII PLY: vertices and faces, each face with an int `label` property."""
        path = pathlib.Path(path)
        vertices, faces, face_labels = self.vertices.numpy(), self.faces.numpy(), self.face_labels.numpy()
        header = [
            "ply", "format ascii 1.0", f"comment VISTA scene {self.name} seed {self.seed}",
            f"element vertex {len(vertices)}", "property float x", "property float y", "property float z",
            f"element face {len(faces)}", "property list uchar int vertex_indices", "property int label",
            "end_header",
        ]
        body = [f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices.tolist()]
        body += [f"3 {a} {b} {c} {l}" for (a, b, c), l in zip(faces.tolist(), face_labels.tolist())]
        path.write_text("\n".join(header + body) + "\n")
        return path


def make_scene(name: str = "default", seed: int = 0, **layout) -> Scene:
    """Generate the preset scene `name` ("default", "easy", "hard") with layout overrides.

    Example: make_scene("hard", seed=3, target="sofa", distance="medium").
    Raises ValueError for an unknown name or layout parameter.
    """
    if name not in PRESETS:
        raise ValueError(f"scene name {name!r} is unknown; expected one of {sorted(PRESETS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected a non-negative int, got {seed!r}")
    params = dict(PRESETS[name])
    params.update(layout)
    return generate(name, int(seed), to_config(SceneLayout, params, f"make_scene({name!r})"))


def generate(name: str, seed: int, layout: SceneLayout) -> Scene:
    """Generate a scene from a layout and seed (deterministic; vista/sim/generation.py)."""
    generated = generate_layout(name, seed, layout)
    builder = generated.builder
    vertices, faces, face_labels, face_materials, materials, footprints = builder.build()
    return Scene(
        name=name, seed=int(seed), layout=layout,
        vertices=torch.from_numpy(vertices), faces=torch.from_numpy(faces),
        face_labels=torch.from_numpy(face_labels), face_materials=torch.from_numpy(face_materials),
        materials=materials, labels=DEFAULT_LABELS, footprints=footprints,
        collision_footprints=builder.collision_footprints(), objects=generated.objects, target=generated.target,
        start_state=torch.tensor(generated.start, dtype=torch.float32),
        rooms=torch.tensor(generated.rooms, dtype=torch.float32), doors=generated.doors,
    )
