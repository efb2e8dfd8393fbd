"""Triangle-mesh primitives, procedural materials and the accumulator that builds a scene mesh.

Primitives are built in a local frame and placed by a rotation and a translation:
boxes, frusta (cylinders and cones), UV spheres and extrusions of simple 2D polygons (caps by
ear clipping). Triangles wind counter-clockwise seen from outside (outward normals); the
renderer shades both sides anyway, so a flipped triangle can never go black.

Materials are solid (3D) procedural textures evaluated at the world hit point in the ray-cast
kernel, so no UV coordinates are needed and any primitive can carry any texture:
checker (parity of floor(p / scale) summed over axes), stripes (bands of width `scale` along
`axis`) and value noise (trilinear interpolation of hashed lattice values, two octaves).

Footprints are kept next to the mesh, two sets of oriented rectangles (or discs) in the ground
plane with the height range each occupies (see `Footprints`): the layout set (walls plus one box
around each whole object) places objects, candidate cameras and capture tours; the collision
set (walls plus each part of an object: a box around a wagon's body, wheels and 3 cm handle, a
disc for a part round about the vertical such as a cone's body above its base plate) is what the
robot's clearance is computed exactly against.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TEXTURE_KINDS = {"checker": 0, "stripes": 1, "noise": 2}


@dataclass(frozen=True)
class Material:
    """A procedural texture: colour = mix(color_a, color_b, pattern(p / scale)).

    Attributes:
        kind: "checker", "stripes" or "noise".
        color_a, color_b: RGB in [0, 1].
        scale: pattern period in metres (checker cell, stripe width, noise lattice spacing).
        axis: stripe direction (world frame, normalised by the renderer); unused otherwise.
    """

    kind: str
    color_a: tuple[float, float, float]
    color_b: tuple[float, float, float]
    scale: float = 0.25
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if self.kind not in TEXTURE_KINDS:
            raise ValueError(f"material kind: expected one of {sorted(TEXTURE_KINDS)}, got {self.kind!r}")
        if not self.scale > 0:
            raise ValueError(f"material scale: expected > 0, got {self.scale!r}")


def rotation_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def box(size) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box of `size` (sx, sy, sz) centred at the origin: 8 vertices, 12 triangles."""
    hx, hy, hz = 0.5 * np.asarray(size, dtype=np.float64)
    corners = np.array(
        [[-hx, -hy, -hz], [hx, -hy, -hz], [hx, hy, -hz], [-hx, hy, -hz],
         [-hx, -hy, hz], [hx, -hy, hz], [hx, hy, hz], [-hx, hy, hz]]
    )
    faces = np.array(
        [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
         [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]]
    )
    return corners, faces


def frustum(r_bottom: float, r_top: float, height: float, segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Closed frustum along +z from z=0 to z=height (cylinder: equal radii; cone: r_top = 0)."""
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    bottom = np.concatenate([ring * r_bottom, np.zeros((segments, 1))], axis=1)
    idx = np.arange(segments)
    nxt = (idx + 1) % segments
    if r_top > 0:
        top = np.concatenate([ring * r_top, np.full((segments, 1), height)], axis=1)
        centres = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, height]])
        vertices = np.concatenate([bottom, top, centres])
        cb, ct = 2 * segments, 2 * segments + 1
        side = np.concatenate(
            [np.stack([idx, nxt, nxt + segments], 1), np.stack([idx, nxt + segments, idx + segments], 1)]
        )
        caps = np.concatenate(
            [np.stack([np.full(segments, cb), nxt, idx], 1), np.stack([np.full(segments, ct), idx + segments, nxt + segments], 1)]
        )
        return vertices, np.concatenate([side, caps])
    apex = np.array([[0.0, 0.0, height], [0.0, 0.0, 0.0]])
    vertices = np.concatenate([bottom, apex])
    ca, cb = segments, segments + 1
    side = np.stack([idx, nxt, np.full(segments, ca)], 1)
    cap = np.stack([np.full(segments, cb), nxt, idx], 1)
    return vertices, np.concatenate([side, cap])


def sphere(radius: float, rings: int = 8, segments: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """UV sphere centred at the origin."""
    theta = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    body = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
    vertices = np.concatenate([body, [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]]) * radius
    north, south = len(body), len(body) + 1
    faces = []
    j = np.arange(segments)
    jn = (j + 1) % segments
    faces.append(np.stack([np.full(segments, north), j, jn], 1))
    for r in range(rings - 2):
        a, b = r * segments + j, r * segments + jn
        c, d = (r + 1) * segments + j, (r + 1) * segments + jn
        faces.append(np.stack([a, c, d], 1))
        faces.append(np.stack([a, d, b], 1))
    last = (rings - 2) * segments
    faces.append(np.stack([np.full(segments, south), last + jn, last + j], 1))
    return vertices, np.concatenate(faces)


def _ear_clip(polygon: np.ndarray) -> np.ndarray:
    """Triangulate a simple counter-clockwise polygon [n, 2]; returns [n - 2, 3] indices."""
    remaining = list(range(len(polygon)))
    triangles = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    guard = 0
    while len(remaining) > 3:
        guard += 1
        if guard > 10 * len(polygon) ** 2:
            raise ValueError("extrusion polygon: not a simple counter-clockwise polygon")
        n = len(remaining)
        for k in range(n):
            i0, i1, i2 = remaining[k - 1], remaining[k], remaining[(k + 1) % n]
            a, b, c = polygon[i0], polygon[i1], polygon[i2]
            if cross(a, b, c) <= 1e-12:
                continue
            inside = False
            for other in remaining:
                if other in (i0, i1, i2):
                    continue
                p = polygon[other]
                if cross(a, b, p) >= 0 and cross(b, c, p) >= 0 and cross(c, a, p) >= 0:
                    inside = True
                    break
            if not inside:
                triangles.append((i0, i1, i2))
                remaining.pop(k)
                break
        else:
            raise ValueError("extrusion polygon: not a simple counter-clockwise polygon")
    triangles.append(tuple(remaining))
    return np.array(triangles)


def extrusion(polygon, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Prism: the simple 2D polygon [n, 2] (either orientation) extruded along +z from 0 to height."""
    polygon = np.asarray(polygon, dtype=np.float64)
    if polygon.ndim != 2 or polygon.shape[1] != 2 or len(polygon) < 3:
        raise ValueError(f"extrusion polygon: expected shape [n >= 3, 2], got {list(polygon.shape)}")
    signed_area = 0.5 * np.sum(polygon[:, 0] * np.roll(polygon[:, 1], -1) - np.roll(polygon[:, 0], -1) * polygon[:, 1])
    if signed_area < 0:
        polygon = polygon[::-1]
    n = len(polygon)
    cap = _ear_clip(polygon)
    vertices = np.concatenate(
        [np.concatenate([polygon, np.zeros((n, 1))], 1), np.concatenate([polygon, np.full((n, 1), height)], 1)]
    )
    idx = np.arange(n)
    nxt = (idx + 1) % n
    side = np.concatenate([np.stack([idx, nxt, nxt + n], 1), np.stack([idx, nxt + n, idx + n], 1)])
    faces = np.concatenate([cap[:, ::-1], cap + n, side])
    return vertices, faces


@dataclass
class Footprints:
    """Ground-plane obstacle shapes with the height range they occupy.

    Attributes:
        rects: [P, 7] oriented rectangles (cx, cy, half_x, half_y, yaw, z_min, z_max).
        discs: [Q, 5] discs (cx, cy, radius, z_min, z_max).
    """

    rects: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    discs: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))

    def clearance(self, xy: np.ndarray, z_range: tuple[float, float] = (-np.inf, np.inf)) -> np.ndarray:
        """Distance [N] from points xy [N, 2] to the nearest shape overlapping `z_range` (negative inside).

        +inf where no shape overlaps the height band. One Warp launch over the points on the CPU
        (vista_kernels/raycast.py: compute_clearance), float32 arithmetic.
        """
        import warp as wp

        from vista_kernels.raycast import compute_clearance
        from vista import device as vista_device

        vista_device.default()  # initialises Warp quietly
        xy = np.ascontiguousarray(np.asarray(xy, dtype=np.float32).reshape(-1, 2))
        out = np.empty(len(xy), dtype=np.float32)
        if len(xy) == 0:
            return out.astype(np.float64)
        lo = float(max(z_range[0], -1e30))
        hi = float(min(z_range[1], 1e30))
        rects = np.ascontiguousarray(self.rects, dtype=np.float32).reshape(-1, 7)
        discs = np.ascontiguousarray(self.discs, dtype=np.float32).reshape(-1, 5)
        result = wp.empty(len(xy), dtype=wp.float32, device="cpu")
        wp.launch(
            compute_clearance,
            dim=len(xy),
            inputs=[wp.array(xy, dtype=wp.vec2, device="cpu"), wp.array(rects, dtype=wp.float32, device="cpu"),
                    wp.array(discs, dtype=wp.float32, device="cpu"), lo, hi],
            outputs=[result],
            device="cpu",
        )
        out = result.numpy().astype(np.float64)
        out[out >= 1e29] = np.inf
        return out


class MeshBuilder:
    """Accumulates triangles with a label id and a material index per triangle, plus footprints."""

    def __init__(self) -> None:
        self._vertices: list[np.ndarray] = []
        self._faces: list[np.ndarray] = []
        self._labels: list[np.ndarray] = []
        self._materials: list[np.ndarray] = []
        self.materials: list[Material] = []
        self._material_index: dict[Material, int] = {}
        self._count = 0
        self._rects: list[list[float]] = []
        self._discs: list[list[float]] = []
        self._object_boxes: list[list[float]] = []
        self._object_rects: list[list[float]] = []
        self._object_discs: list[list[float]] = []

    def material(self, material: Material) -> int:
        if material not in self._material_index:
            self._material_index[material] = len(self.materials)
            self.materials.append(material)
        return self._material_index[material]

    def add(self, mesh: tuple[np.ndarray, np.ndarray], label: int, material: Material,
            rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0)) -> None:
        vertices, faces = mesh
        if rotation is not None:
            vertices = vertices @ np.asarray(rotation).T
        vertices = vertices + np.asarray(translation, dtype=np.float64)
        self._vertices.append(vertices)
        self._faces.append(faces + self._count)
        self._labels.append(np.full(len(faces), label, dtype=np.int32))
        self._materials.append(np.full(len(faces), self.material(material), dtype=np.int32))
        self._count += len(vertices)

    def add_rect(self, cx, cy, half_x, half_y, yaw, z_min, z_max) -> None:
        """A shape of both footprint sets (a wall, a door frame)."""
        self._rects.append([cx, cy, half_x, half_y, yaw, z_min, z_max])

    def add_object_footprint(self, box, rects, discs) -> None:
        """An object: `box` (7 values, as add_rect) joins the layout set; its parts, `rects` [K, 7]
        and `discs` [J, 5] (as add_disc), the collision set."""
        self._object_boxes.append([float(v) for v in box])
        self._object_rects.extend([float(v) for v in rect] for rect in rects)
        self._object_discs.extend([float(v) for v in disc] for disc in discs)

    def add_disc(self, cx, cy, radius, z_min, z_max) -> None:
        self._discs.append([cx, cy, radius, z_min, z_max])

    @property
    def face_count(self) -> int:
        return sum(len(f) for f in self._faces)

    def footprints(self) -> Footprints:
        """The layout footprints added so far: walls and whole-object boxes."""
        return Footprints(np.asarray(self._rects + self._object_boxes, dtype=np.float64).reshape(-1, 7),
                          np.asarray(self._discs, dtype=np.float64).reshape(-1, 5))

    def collision_footprints(self) -> Footprints:
        """The collision footprints added so far: walls and the boxes of objects' parts."""
        return Footprints(np.asarray(self._rects + self._object_rects, dtype=np.float64).reshape(-1, 7),
                          np.asarray(self._discs + self._object_discs, dtype=np.float64).reshape(-1, 5))

    def copy(self) -> MeshBuilder:
        """An independent builder with the same content (arrays are shared, never mutated)."""
        other = MeshBuilder()
        other._vertices, other._faces = list(self._vertices), list(self._faces)
        other._labels, other._materials = list(self._labels), list(self._materials)
        other.materials, other._material_index = list(self.materials), dict(self._material_index)
        other._count = self._count
        other._rects, other._discs = list(self._rects), list(self._discs)
        other._object_boxes = list(self._object_boxes)
        other._object_rects, other._object_discs = list(self._object_rects), list(self._object_discs)
        return other

    def build(self):
        """(vertices [V, 3] float32, faces [F, 3] int32, face_labels [F] int32, face_materials [F] int32,
        materials, footprints)."""
        vertices = np.concatenate(self._vertices).astype(np.float32)
        faces = np.concatenate(self._faces).astype(np.int32)
        labels = np.concatenate(self._labels)
        materials = np.concatenate(self._materials)
        return vertices, faces, labels, materials, list(self.materials), self.footprints()
