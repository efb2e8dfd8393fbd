"""Voxel-grid kernels for VISTA-Map: Amanatides-Woo traversal, point location, free-space
carving, view-direction registration, first hits and full ray walks. The gain kernels that
evaluate VISTA-Score on top of this traversal are in vista_kernels/score.py.

Grid layout: `VoxelGrid.dims = (nx, ny, nz)`, voxel (i, j, k) covers
[lower + (i, j, k) * s, lower + (i + 1, j + 1, k + 1) * s) with s = voxel_size; per-voxel arrays are
flat in C order, linear index (i * ny + j) * nz + k. Classes: 0 unobserved, 1 free, 2 occupied.
Occupied voxels own a slot (compact index) into the per-slot arrays (direction bit masks, colour,
relevance); `slots[linear] == -1` for voxels without points.

Traversal (Amanatides & Woo 1987): the ray o + t d (d unit) is clipped to the grid box, starts in
the voxel containing the entry point and steps to the neighbour across the nearest voxel face.
Tie rule (the ray crosses an edge or a corner, i.e. two or three face crossings at the same t):
the lowest axis steps first (x, then y, then z), so a ray through a corner visits one voxel per
crossed face, in axis order. Face-crossing distances are recomputed from the voxel index at each
step (not accumulated), so long rays do not drift and exact ties stay exact. A voxel is visited
when its entry distance is < far; the ray stops when it leaves the index range.

View directions are quantised onto a cube map: each of the 6 faces of the direction cube is cut
into n x n cells that are uniform in angle (equi-angular cube map, u -> atan(u) * 4 / pi), giving
K = 6 n^2 bins. A voxel stores one bit per bin (int32 words, atomic OR: order independent and
race free); the stored direction of a bin is its centre. See vista/map/directions.py for the error
bound this implies.
"""

import warp as wp

from vista_kernels.camera import Pinhole, camera_position, pixel_ray_world

# Nothing here is differentiated: skip generating adjoints (halves compile time).
wp.set_module_options({"enable_backward": False})

CLASS_UNOBSERVED = wp.constant(0)
CLASS_FREE = wp.constant(1)
CLASS_OCCUPIED = wp.constant(2)
# Hit kinds of a cast ray (also the class image of vista_kernels.score.render_rays): -1 means it
# stopped nowhere.
HIT_NONE = wp.constant(-1)

_BIG = wp.constant(1.0e30)
_FOUR_OVER_PI = wp.constant(1.2732395447351628)


@wp.struct
class VoxelGrid:
    """Views of a VoxelMap's arrays, passed to every kernel as one argument.

    classes: [nx*ny*nz] int8; slots: [nx*ny*nz] int32 (-1: no slot); masks: [capacity, words]
    int32 direction bits; colors: [capacity] mean colour; relevance: [capacity];
    bin_centers: [6 n^2] unit bin directions; bins_per_edge: n.
    """

    lower: wp.vec3
    voxel_size: float
    dims: wp.vec3i
    classes: wp.array(dtype=wp.int8)
    slots: wp.array(dtype=wp.int32)
    masks: wp.array2d(dtype=wp.int32)
    colors: wp.array(dtype=wp.vec3)
    relevance: wp.array(dtype=wp.float32)
    bin_centers: wp.array(dtype=wp.vec3)
    bins_per_edge: int


@wp.struct
class CameraRays:
    """B pinhole cameras sharing intrinsics; rays through every `stride`-th pixel centre.

    c2w: [B] OpenCV camera-to-world; rows x cols rays per camera (rows = ceil(height / stride),
    cols = ceil(width / stride)); ray r of a camera goes through pixel
    ((r // cols) * stride, (r % cols) * stride). far: draw distance in metres.
    """

    cam: Pinhole
    c2w: wp.array(dtype=wp.mat44)
    stride: int
    rows: int
    cols: int
    far: float


@wp.struct
class Traversal:
    """State of one Amanatides-Woo walk, kept in scalars so it stays in registers on a GPU.

    (i, j, k) / lin: current voxel and its linear index; s*: step per axis (-1, 0, 1);
    t: entry distance of the current voxel; t*: distance of the next face crossing per axis,
    recomputed after each step as (b* + (index + o*) * voxel_size) * a* with b* = lower - origin,
    a* = 1 / direction, o* = 1 for a positive step (no accumulated drift; a ray through a corner
    gets bit-identical crossing distances on the axes it crosses there).
    """

    i: int
    j: int
    k: int
    lin: int
    sx: int
    sy: int
    sz: int
    t: float
    tx: float
    ty: float
    tz: float
    ax: float
    ay: float
    az: float
    bx: float
    by: float
    bz: float
    ox: int
    oy: int
    oz: int
    valid: int


@wp.struct
class Hit:
    """Where a cast ray stopped: kind (-1 nowhere, 0 unobserved, 2 occupied), slot, entry distance,
    linear voxel index (-1 nowhere)."""

    kind: int
    slot: int
    t: float
    lin: int


@wp.func
def _slab(lo: float, hi: float, o: float, d: float):
    """Entry and exit distances of the line o + t d with the slab [lo, hi) on one axis."""
    if d > 0.0:
        return (lo - o) / d, (hi - o) / d
    if d < 0.0:
        return (hi - o) / d, (lo - o) / d
    if o >= lo and o < hi:
        return -_BIG, _BIG
    return _BIG, -_BIG


@wp.func
def _axis_start(lo: float, size: float, n: int, o: float, d: float, t0: float):
    """Start index, step, 1 / d and the face offset of one axis."""
    c = wp.clamp(int(wp.floor((o + t0 * d - lo) / size)), 0, n - 1)
    if d > 0.0:
        return c, 1, 1.0 / d, 1
    if d < 0.0:
        return c, -1, 1.0 / d, 0
    return c, 0, 0.0, 0


@wp.func
def _crossing(base: float, index: int, offset: int, size: float, inv: float) -> float:
    return (base + float(index + offset) * size) * inv


@wp.func
def traversal_begin(grid: VoxelGrid, origin: wp.vec3, direction: wp.vec3, far: float) -> Traversal:
    """Clip the ray to the grid box; `valid` is 0 when it misses the box or enters beyond `far`."""
    size = grid.voxel_size
    nx = grid.dims[0]
    ny = grid.dims[1]
    nz = grid.dims[2]
    lo = grid.lower
    x0, x1 = _slab(lo[0], lo[0] + float(nx) * size, origin[0], direction[0])
    y0, y1 = _slab(lo[1], lo[1] + float(ny) * size, origin[1], direction[1])
    z0, z1 = _slab(lo[2], lo[2] + float(nz) * size, origin[2], direction[2])
    t_enter = wp.max(wp.max(x0, y0), wp.max(z0, 0.0))
    t_exit = wp.min(x1, wp.min(y1, z1))
    tr = Traversal()
    tr.valid = 1
    if t_enter >= t_exit or t_enter >= far:
        tr.valid = 0
    tr.t = t_enter
    i, sx, ax, ox = _axis_start(lo[0], size, nx, origin[0], direction[0], t_enter)
    j, sy, ay, oy = _axis_start(lo[1], size, ny, origin[1], direction[1], t_enter)
    k, sz, az, oz = _axis_start(lo[2], size, nz, origin[2], direction[2], t_enter)
    tr.i = i
    tr.j = j
    tr.k = k
    tr.sx = sx
    tr.sy = sy
    tr.sz = sz
    tr.ax = ax
    tr.ay = ay
    tr.az = az
    tr.bx = lo[0] - origin[0]
    tr.by = lo[1] - origin[1]
    tr.bz = lo[2] - origin[2]
    tr.ox = ox
    tr.oy = oy
    tr.oz = oz
    tr.tx = _BIG
    tr.ty = _BIG
    tr.tz = _BIG
    if tr.sx != 0:
        tr.tx = _crossing(tr.bx, i, ox, size, ax)
    if tr.sy != 0:
        tr.ty = _crossing(tr.by, j, oy, size, ay)
    if tr.sz != 0:
        tr.tz = _crossing(tr.bz, k, oz, size, az)
    tr.lin = (tr.i * ny + tr.j) * nz + tr.k
    return tr


@wp.func
def traversal_advance(grid: VoxelGrid, tr: Traversal, far: float) -> Traversal:
    """Step to the next voxel (lowest axis first on ties); `valid` drops to 0 on leaving the grid
    or when the next voxel's entry distance reaches `far`."""
    out = tr
    if tr.tx <= tr.ty and tr.tx <= tr.tz:
        out.t = tr.tx
        out.i = tr.i + tr.sx
        out.lin = tr.lin + tr.sx * grid.dims[1] * grid.dims[2]
        out.tx = _crossing(tr.bx, out.i, tr.ox, grid.voxel_size, tr.ax)
        if out.i < 0 or out.i >= grid.dims[0]:
            out.valid = 0
    elif tr.ty <= tr.tz:
        out.t = tr.ty
        out.j = tr.j + tr.sy
        out.lin = tr.lin + tr.sy * grid.dims[2]
        out.ty = _crossing(tr.by, out.j, tr.oy, grid.voxel_size, tr.ay)
        if out.j < 0 or out.j >= grid.dims[1]:
            out.valid = 0
    else:
        out.t = tr.tz
        out.k = tr.k + tr.sz
        out.lin = tr.lin + tr.sz
        out.tz = _crossing(tr.bz, out.k, tr.oz, grid.voxel_size, tr.az)
        if out.k < 0 or out.k >= grid.dims[2]:
            out.valid = 0
    if out.t >= far:
        out.valid = 0
    return out


@wp.func
def direction_bin(d: wp.vec3, n: int) -> int:
    """Cube-map bin of the unit direction d: face (+x, -x, +y, -y, +z, -z) x n x n equi-angular cells.

    The dominant axis is the largest |component| (lowest axis on ties); the face cell coordinates
    are the other two components divided by it, in axis order.
    """
    ax = wp.abs(d[0])
    ay = wp.abs(d[1])
    az = wp.abs(d[2])
    axis = int(2)
    if ax >= ay and ax >= az:
        axis = 0
    elif ay >= az:
        axis = 1
    m = wp.max(ax, wp.max(ay, az))
    face = 2 * axis
    if d[axis] < 0.0:
        face = face + 1
    u = float(0.0)
    v = float(0.0)
    if axis == 0:
        u = d[1] / m
        v = d[2] / m
    elif axis == 1:
        u = d[0] / m
        v = d[2] / m
    else:
        u = d[0] / m
        v = d[1] / m
    fn = float(n)
    iu = wp.clamp(int(wp.floor((wp.atan(u) * _FOUR_OVER_PI + 1.0) * 0.5 * fn)), 0, n - 1)
    iv = wp.clamp(int(wp.floor((wp.atan(v) * _FOUR_OVER_PI + 1.0) * 0.5 * fn)), 0, n - 1)
    return (face * n + iu) * n + iv


@wp.func
def cast_ray(grid: VoxelGrid, origin: wp.vec3, direction: wp.vec3, far: float) -> Hit:
    """Walk the ray through free voxels; stop at the first occupied or unobserved voxel (the voxel
    every gain, first hit and pending registration is evaluated at)."""
    hit = Hit()
    hit.kind = HIT_NONE
    hit.slot = -1
    hit.t = 0.0
    hit.lin = -1
    tr = traversal_begin(grid, origin, direction, far)
    limit = grid.dims[0] + grid.dims[1] + grid.dims[2]
    for _ in range(limit):
        if tr.valid == 0:
            break
        lin = tr.lin
        cls = int(grid.classes[lin])
        if cls != CLASS_FREE:
            hit.kind = cls
            hit.t = tr.t
            hit.lin = lin
            if cls == CLASS_OCCUPIED:
                hit.slot = grid.slots[lin]
            break
        tr = traversal_advance(grid, tr, far)
    return hit


@wp.func
def camera_ray(rays: CameraRays, camera: int, ray: int) -> wp.vec3:
    """World direction of ray `ray` (row-major over rows x cols) of camera `camera`."""
    row = (ray // rays.cols) * rays.stride
    col = (ray % rays.cols) * rays.stride
    return pixel_ray_world(rays.cam, rays.c2w[camera], row, col)


@wp.kernel
def locate_points(grid: VoxelGrid, points: wp.array(dtype=wp.vec3), voxels: wp.array(dtype=wp.int32)):
    """Linear voxel index of each point, -1 outside the grid.

    Launch dim: M. points: [M]; voxels (out): [M].
    """
    i = wp.tid()
    p = points[i]
    lin = int(0)
    for a in range(3):
        c = int(wp.floor((p[a] - grid.lower[a]) / grid.voxel_size))
        if c < 0 or c >= grid.dims[a]:
            voxels[i] = -1
            return
        lin = lin * grid.dims[a] + c
    voxels[i] = lin


@wp.kernel
def accumulate_points(
    slots: wp.array(dtype=wp.int32),
    voxels: wp.array(dtype=wp.int32),
    colors: wp.array(dtype=wp.vec3),
    features: wp.array2d(dtype=wp.float32),
    point_counts: wp.array(dtype=wp.int32),
    color_counts: wp.array(dtype=wp.int32),
    color_sums: wp.array(dtype=wp.vec3),
    feature_counts: wp.array(dtype=wp.int32),
    feature_sums: wp.array2d(dtype=wp.float32),
):
    """Atomically add each point's count, colour and feature to its voxel's slot.

    Launch dim: M. slots: [nx*ny*nz]; voxels: [M] (-1 skipped); colors: [M] or [0] (no colour);
    features: [M, l] or [0, *] (no features); point_counts, color_counts, color_sums,
    feature_counts: [capacity]; feature_sums: [capacity, l].
    """
    i = wp.tid()
    lin = voxels[i]
    if lin < 0:
        return
    slot = slots[lin]
    wp.atomic_add(point_counts, slot, 1)
    if colors.shape[0] > 0:
        wp.atomic_add(color_counts, slot, 1)
        wp.atomic_add(color_sums, slot, colors[i])
    if features.shape[0] > 0:
        wp.atomic_add(feature_counts, slot, 1)
        for f in range(features.shape[1]):
            wp.atomic_add(feature_sums, slot, f, features[i, f])


@wp.kernel
def integrate_rays(grid: VoxelGrid, rays: CameraRays, steps: wp.array(dtype=wp.int32)):
    """Carve free space along every training ray and register its direction where it ends.

    Launch dim: B * rows * cols (camera-major). Voxels crossed before termination that are
    unobserved become free; the first occupied voxel terminates the ray and gets the bit of the
    ray's unit direction (camera to point) OR-ed into its mask. Rays also stop at the grid
    boundary or at rays.far. steps (out): [B * rows * cols] voxels visited per ray, or [0] to skip.
    """
    tid = wp.tid()
    per_camera = rays.rows * rays.cols
    camera = tid // per_camera
    d = camera_ray(rays, camera, tid % per_camera)
    tr = traversal_begin(grid, camera_position(rays.c2w[camera]), d, rays.far)
    limit = grid.dims[0] + grid.dims[1] + grid.dims[2]
    visited = int(0)
    for _ in range(limit):
        if tr.valid == 0:
            break
        visited += 1
        lin = tr.lin
        cls = int(grid.classes[lin])
        if cls == CLASS_OCCUPIED:
            b = direction_bin(d, grid.bins_per_edge)
            wp.atomic_or(grid.masks, grid.slots[lin], b // 32, wp.int32(1) << wp.int32(b % 32))
            break
        if cls == CLASS_UNOBSERVED:
            grid.classes[lin] = wp.int8(CLASS_FREE)
        tr = traversal_advance(grid, tr, rays.far)
    if steps.shape[0] > 0:
        steps[tid] = visited


@wp.kernel
def locate_first_hits(grid: VoxelGrid, rays: CameraRays, voxels: wp.array(dtype=wp.int32),
                      kinds: wp.array(dtype=wp.int8)):
    """The voxel where each ray stops (the first occupied or unobserved voxel) and its class.

    Launch dim: B * rows * cols. voxels (out): [B * rows * cols] linear index, -1 where the ray
    stopped nowhere; kinds (out): [B * rows * cols] 0 unobserved, 2 occupied, -1 nowhere.
    """
    tid = wp.tid()
    per_camera = rays.rows * rays.cols
    camera = tid // per_camera
    hit = cast_ray(grid, camera_position(rays.c2w[camera]), camera_ray(rays, camera, tid % per_camera), rays.far)
    voxels[tid] = hit.lin
    kinds[tid] = wp.int8(hit.kind)


@wp.kernel
def trace_rays(
    grid: VoxelGrid,
    origins: wp.array(dtype=wp.vec3),
    directions: wp.array(dtype=wp.vec3),
    far: float,
    voxels: wp.array2d(dtype=wp.int32),
    entries: wp.array2d(dtype=wp.float32),
    counts: wp.array(dtype=wp.int32),
):
    """Ordered voxels (linear index) and entry distances of each ray's full walk through the grid.

    Ignores classes (a pure traversal). Launch dim: N. origins, directions: [N] (unit);
    voxels, entries (out): [N, S] (first counts[n] entries used; a walk longer than S is cut);
    counts (out): [N].
    """
    n = wp.tid()
    tr = traversal_begin(grid, origins[n], directions[n], far)
    limit = voxels.shape[1]
    count = int(0)
    while tr.valid != 0 and count < limit:
        voxels[n, count] = tr.lin
        entries[n, count] = tr.t
        count += 1
        tr = traversal_advance(grid, tr, far)
    counts[n] = count
