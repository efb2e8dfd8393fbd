"""wp.Mesh ray casting for the simulator: colour from procedural textures, depth, label id.

Conventions: camera frame OpenCV; c2w camera-to-world; pixel (i, j) is sampled at
(j + 0.5, i + 0.5) (vista_kernels/camera.py). Images are flattened: element b * H * W + i * W + j is
pixel (i, j) of view b.

Shading: colour = texture(p) * (ambient + (1 - ambient) * max(n . l, 0)) with l the unit
direction towards a fixed distant light and n the triangle's geometric normal turned to face
the camera (two-sided, so triangle winding never matters). No shadows: a distant light with
shadows would leave whole rooms black behind walls. Textures are solid (3D) patterns evaluated
at the hit point pushed 1 mm into the surface, so an axis-aligned face lying exactly on a
checker boundary (the floor at z = 0) does not flicker between the two colours.
"""

import warp as wp

from vista_kernels.camera import Pinhole, pixel_ray_world

TEXTURE_CHECKER = wp.constant(0)
TEXTURE_STRIPES = wp.constant(1)
TEXTURE_NOISE = wp.constant(2)


@wp.struct
class Texture:
    """One procedural material: kind (0 checker, 1 stripes, 2 noise), two colours, period, axis."""

    kind: int
    color_a: wp.vec3
    color_b: wp.vec3
    scale: float
    axis: wp.vec3


@wp.struct
class SceneArrays:
    """The scene as the kernels see it: BVH id, per-face label and material, the materials."""

    mesh: wp.uint64
    face_labels: wp.array(dtype=wp.int32)
    face_materials: wp.array(dtype=wp.int32)
    textures: wp.array(dtype=Texture)


@wp.struct
class Shading:
    """Fixed light (unit vector towards it), ambient fraction, miss colour, far clip in metres."""

    light_dir: wp.vec3
    ambient: float
    background: wp.vec3
    max_distance: float


@wp.func
def hash_lattice(i: int, j: int, k: int) -> float:
    """Uniform value in [0, 1] attached to the integer lattice point (i, j, k)."""
    h = wp.uint32(i) * wp.uint32(73856093)
    h = h ^ (wp.uint32(j) * wp.uint32(19349663))
    h = h ^ (wp.uint32(k) * wp.uint32(83492791))
    h = (h ^ (h >> wp.uint32(16))) * wp.uint32(73244475)
    h = (h ^ (h >> wp.uint32(16))) * wp.uint32(73244475)
    h = h ^ (h >> wp.uint32(16))
    return float(h & wp.uint32(16777215)) / 16777215.0


@wp.func
def value_noise(p: wp.vec3) -> float:
    """Trilinearly interpolated lattice noise in [0, 1] with smoothstep weights."""
    fx = wp.floor(p[0])
    fy = wp.floor(p[1])
    fz = wp.floor(p[2])
    i = int(fx)
    j = int(fy)
    k = int(fz)
    tx = p[0] - fx
    ty = p[1] - fy
    tz = p[2] - fz
    tx = tx * tx * (3.0 - 2.0 * tx)
    ty = ty * ty * (3.0 - 2.0 * ty)
    tz = tz * tz * (3.0 - 2.0 * tz)
    c00 = wp.lerp(hash_lattice(i, j, k), hash_lattice(i + 1, j, k), tx)
    c10 = wp.lerp(hash_lattice(i, j + 1, k), hash_lattice(i + 1, j + 1, k), tx)
    c01 = wp.lerp(hash_lattice(i, j, k + 1), hash_lattice(i + 1, j, k + 1), tx)
    c11 = wp.lerp(hash_lattice(i, j + 1, k + 1), hash_lattice(i + 1, j + 1, k + 1), tx)
    return wp.lerp(wp.lerp(c00, c10, ty), wp.lerp(c01, c11, ty), tz)


@wp.func
def texture_colour(tex: Texture, p: wp.vec3) -> wp.vec3:
    """Albedo of the solid texture `tex` at world point p."""
    q = p / tex.scale
    w = float(0.0)
    if tex.kind == TEXTURE_CHECKER:
        parity = int(wp.floor(q[0])) + int(wp.floor(q[1])) + int(wp.floor(q[2]))
        if parity % 2 != 0:
            w = 1.0
    elif tex.kind == TEXTURE_STRIPES:
        band = int(wp.floor(wp.dot(q, wp.normalize(tex.axis))))
        if band % 2 != 0:
            w = 1.0
    else:
        w = wp.clamp(0.65 * value_noise(q) + 0.35 * value_noise(q * 3.7 + wp.vec3(17.0, 5.0, 11.0)), 0.0, 1.0)
    return wp.lerp(tex.color_a, tex.color_b, w)


@wp.func
def shade_hit(scene: SceneArrays, shading: Shading, face: int, p: wp.vec3, normal: wp.vec3, direction: wp.vec3) -> wp.vec3:
    """Lit colour of the hit on `face` at p (normal: geometric, either side; direction: the ray's)."""
    n = normal
    if wp.dot(n, direction) > 0.0:
        n = -n
    tex = scene.textures[scene.face_materials[face]]
    albedo = texture_colour(tex, p - n * 0.001)
    lambert = wp.max(wp.dot(n, shading.light_dir), 0.0)
    return albedo * (shading.ambient + (1.0 - shading.ambient) * lambert)


@wp.kernel
def render_views(
    scene: SceneArrays,
    shading: Shading,
    cam: Pinhole,
    c2w: wp.array(dtype=wp.mat44),
    rgb: wp.array(dtype=wp.vec3),
    depth: wp.array(dtype=wp.float32),
    labels: wp.array(dtype=wp.int32),
):
    """Ray-cast B views of the scene.

    Launch: dim = B * H * W (H = cam.height, W = cam.width), one thread per pixel.
    Inputs: scene, shading, cam, c2w [B] camera-to-world (OpenCV).
    Outputs: rgb [B*H*W] vec3 in [0, 1], depth [B*H*W] camera-frame z in metres (0 on a miss),
    labels [B*H*W] label id of the hit triangle (0 on a miss).
    """
    tid = wp.tid()
    pixels = cam.width * cam.height
    b = tid / pixels
    rem = tid - b * pixels
    row = rem / cam.width
    col = rem - row * cam.width
    pose = c2w[b]
    origin = wp.vec3(pose[0, 3], pose[1, 3], pose[2, 3])
    direction = pixel_ray_world(cam, pose, row, col)
    hit = wp.mesh_query_ray(scene.mesh, origin, direction, shading.max_distance)
    if hit.result:
        forward = wp.vec3(pose[0, 2], pose[1, 2], pose[2, 2])
        p = origin + direction * hit.t
        rgb[tid] = shade_hit(scene, shading, hit.face, p, hit.normal, direction)
        depth[tid] = hit.t * wp.dot(direction, forward)
        labels[tid] = scene.face_labels[hit.face]
    else:
        rgb[tid] = shading.background
        depth[tid] = 0.0
        labels[tid] = 0


@wp.kernel
def cast_rays(
    mesh: wp.uint64,
    origins: wp.array(dtype=wp.vec3),
    directions: wp.array(dtype=wp.vec3),
    max_t: wp.array(dtype=wp.float32),
    t: wp.array(dtype=wp.float32),
    face: wp.array(dtype=wp.int32),
):
    """Closest hit of N arbitrary rays.

    Launch: dim = N.
    Inputs: mesh id, origins [N], directions [N] (unit), max_t [N] in metres.
    Outputs: t [N] hit distance (-1 on a miss), face [N] hit triangle (-1 on a miss).
    """
    tid = wp.tid()
    hit = wp.mesh_query_ray(mesh, origins[tid], directions[tid], max_t[tid])
    if hit.result:
        t[tid] = hit.t
        face[tid] = hit.face
    else:
        t[tid] = -1.0
        face[tid] = -1


@wp.kernel
def compute_clearance(
    points: wp.array(dtype=wp.vec2),
    rects: wp.array2d(dtype=wp.float32),
    discs: wp.array2d(dtype=wp.float32),
    z_min: float,
    z_max: float,
    clearance: wp.array(dtype=wp.float32),
):
    """Signed distance from ground-plane points to the nearest obstacle footprint in a height band.

    Launch: dim = N.
    Inputs: points [N] (x, y); rects [P, 7] oriented rectangles (cx, cy, half_x, half_y, yaw,
    z_lo, z_hi); discs [Q, 5] (cx, cy, radius, z_lo, z_hi); the band (z_min, z_max): shapes
    with z_hi <= z_min or z_lo >= z_max are ignored.
    Outputs: clearance [N] metres, negative inside a shape, 1e30 when no shape is in the band.
    """
    tid = wp.tid()
    p = points[tid]
    best = float(1.0e30)
    for k in range(rects.shape[0]):
        if rects[k, 5] < z_max and rects[k, 6] > z_min:
            dx = p[0] - rects[k, 0]
            dy = p[1] - rects[k, 1]
            c = wp.cos(rects[k, 4])
            s = wp.sin(rects[k, 4])
            qx = wp.abs(c * dx + s * dy) - rects[k, 2]
            qy = wp.abs(-s * dx + c * dy) - rects[k, 3]
            ox = wp.max(qx, 0.0)
            oy = wp.max(qy, 0.0)
            d = wp.sqrt(ox * ox + oy * oy) + wp.min(wp.max(qx, qy), 0.0)
            best = wp.min(best, d)
    for k in range(discs.shape[0]):
        if discs[k, 3] < z_max and discs[k, 4] > z_min:
            dx = p[0] - discs[k, 0]
            dy = p[1] - discs[k, 1]
            best = wp.min(best, wp.sqrt(dx * dx + dy * dy) - discs[k, 2])
    clearance[tid] = best
