"""VISTA-Score kernels: the pixel gain, semantic gain and trajectory score of candidate cameras,
evaluated where each candidate ray stops in a VoxelMap (traversal: vista_kernels/voxel.py).

Pixel gain (paper eq. for g_I): a ray stops at the first occupied or unobserved voxel
(`vista_kernels.voxel.cast_ray`); there g = (min_v(-d_v . d) + 1) / 2 = (1 - max_v d_v . d) / 2
over the voxel's stored direction bins d_v, d the ray's unit direction; 1 when the voxel has no
stored direction (every unobserved voxel), 0 when the ray stopped nowhere (left the grid, passed
far). The semantic gain of a ray is the relevance of the occupied voxel it stops in (0 elsewhere).

Per-camera means G_I, G_S are summed in two fixed-order passes (`accumulate_camera_gains` over a
strided subset of each camera's rays, then `reduce_camera_gains` or `score_trajectories`), so a
camera's value does not depend on the batch it was scored in and is the same on every run.
`score_trajectories` turns T * P cameras into G = sum_k gamma^(P-k) (c G_I(x_k) + G_S(x_k)),
k = 1..P (paper eq. 5).

Batch-aware scoring (vista/score/pending.py): `PendingDirections` holds, for any voxel (unobserved
ones included), the direction bins of the views picked so far in one selection round, keyed by
the voxel's linear index; the gain of a ray then takes the min over the voxel's stored and
pending directions. An empty `PendingDirections` (slots of shape [0]) is the paper's gain.
"""

import warp as wp

from vista_kernels.camera import camera_position
from vista_kernels.voxel import (
    CLASS_OCCUPIED,
    HIT_NONE,
    CameraRays,
    Hit,
    VoxelGrid,
    camera_ray,
    cast_ray,
    direction_bin,
)

# Nothing here is differentiated: skip generating adjoints.
wp.set_module_options({"enable_backward": False})


@wp.struct
class PendingDirections:
    """Direction bins of the views picked so far in a selection round, for any voxel class.

    slots: [nx*ny*nz] int32 slot of each voxel in `masks` (-1: no pending direction), or [0]
    when there are no pending views (the paper's gain); masks: [capacity, words] int32 direction
    bits, bins as VoxelGrid.masks.
    """

    slots: wp.array(dtype=wp.int32)
    masks: wp.array2d(dtype=wp.int32)


@wp.func
def _lowest_bit(low: wp.uint32) -> int:
    """Index of the single set bit of `low` (a power of two), by binary search on its size."""
    v = low
    index = int(0)
    if v >= wp.uint32(65536):
        v = v >> wp.uint32(16)
        index += 16
    if v >= wp.uint32(256):
        v = v >> wp.uint32(8)
        index += 8
    if v >= wp.uint32(16):
        v = v >> wp.uint32(4)
        index += 4
    if v >= wp.uint32(4):
        v = v >> wp.uint32(2)
        index += 2
    if v >= wp.uint32(2):
        index += 1
    return index


@wp.func
def max_alignment(masks: wp.array2d(dtype=wp.int32), slot: int, bin_centers: wp.array(dtype=wp.vec3), d: wp.vec3,
                  best: float) -> float:
    """max(best, max_v d_v . d) over the bin directions set in masks[slot].

    Visits set bits only (cost proportional to the number of stored directions, not to K).
    """
    out = best
    words = masks.shape[1]
    for w in range(words):
        bits = wp.uint32(masks[slot, w])
        while bits != wp.uint32(0):
            low = bits & (wp.uint32(0) - bits)
            out = wp.max(out, wp.dot(bin_centers[w * 32 + _lowest_bit(low)], d))
            bits = bits ^ low
    return out


@wp.func
def gain_from_alignment(best: float) -> float:
    """g = (1 - best) / 2 for the largest alignment `best` of the ray with a stored direction; 1
    when nothing is stored (best still at its start value -2)."""
    if best < -1.5:
        return 1.0
    return wp.clamp((1.0 - best) * 0.5, 0.0, 1.0)


@wp.func
def hit_gain(grid: VoxelGrid, pending: PendingDirections, hit: Hit, direction: wp.vec3) -> float:
    """Pixel gain of a ray that stopped at `hit`: 0 nowhere; else from the voxel's stored directions
    (occupied voxels) and its pending directions (any voxel), 1 when it has neither."""
    if hit.kind == HIT_NONE:
        return 0.0
    best = float(-2.0)
    if hit.kind == CLASS_OCCUPIED:
        best = max_alignment(grid.masks, hit.slot, grid.bin_centers, direction, best)
    if pending.slots.shape[0] > 0:
        slot = pending.slots[hit.lin]
        if slot >= 0:
            best = max_alignment(pending.masks, slot, grid.bin_centers, direction, best)
    return gain_from_alignment(best)


@wp.func
def hit_relevance(grid: VoxelGrid, hit: Hit) -> float:
    """Semantic gain of a ray that stopped at `hit`: the relevance of its occupied voxel, else 0."""
    if hit.kind == CLASS_OCCUPIED:
        return grid.relevance[hit.slot]
    return 0.0


@wp.struct
class RenderImages:
    """Per-ray outputs of `render_rays`, each flat [B * rows * cols] (camera-major, row-major)."""

    gain: wp.array(dtype=wp.float32)
    semantic: wp.array(dtype=wp.float32)
    depth: wp.array(dtype=wp.float32)
    color: wp.array(dtype=wp.vec3)
    hit_class: wp.array(dtype=wp.int8)


@wp.kernel
def render_rays(grid: VoxelGrid, pending: PendingDirections, rays: CameraRays, images: RenderImages):
    """Gain, relevance, depth (ray distance to the stopping voxel's entry), colour and class per ray.

    Launch dim: B * rows * cols. Rays stop at the first occupied or unobserved voxel; a ray that
    leaves the grid or passes rays.far writes gain 0, relevance 0, depth 0, colour 0, class -1.
    The gain also counts `pending` directions (empty: the paper's gain).
    """
    tid = wp.tid()
    per_camera = rays.rows * rays.cols
    camera = tid // per_camera
    d = camera_ray(rays, camera, tid % per_camera)
    hit = cast_ray(grid, camera_position(rays.c2w[camera]), d, rays.far)
    images.gain[tid] = hit_gain(grid, pending, hit, d)
    images.semantic[tid] = hit_relevance(grid, hit)
    color = wp.vec3(0.0, 0.0, 0.0)
    depth = float(0.0)
    if hit.kind != HIT_NONE:
        depth = hit.t
    if hit.kind == CLASS_OCCUPIED:
        color = grid.colors[hit.slot]
    images.depth[tid] = depth
    images.color[tid] = color
    images.hit_class[tid] = wp.int8(hit.kind)


@wp.kernel
def accumulate_camera_gains(grid: VoxelGrid, pending: PendingDirections, rays: CameraRays, lanes: int,
                            partial: wp.array(dtype=wp.vec2)):
    """Partial sums of (gain, relevance) over a strided subset of each camera's rays (the gain
    counting `pending` directions; empty: the paper's gain).

    Launch dim: B * lanes. Thread (camera, lane) sums rays lane, lane + lanes, ... of its camera
    (neighbouring threads take neighbouring pixels) and writes partial[camera * lanes + lane].
    No per-pixel buffer; `reduce_camera_gains` finishes the mean in a fixed order, so a
    camera's result does not depend on the batch it was scored in.
    """
    tid = wp.tid()
    camera = tid // lanes
    lane = tid % lanes
    per_camera = rays.rows * rays.cols
    origin = camera_position(rays.c2w[camera])
    total = wp.vec2(0.0, 0.0)
    r = lane
    while r < per_camera:
        d = camera_ray(rays, camera, r)
        hit = cast_ray(grid, origin, d, rays.far)
        total += wp.vec2(hit_gain(grid, pending, hit, d), hit_relevance(grid, hit))
        r += lanes
    partial[tid] = total


@wp.kernel
def reduce_camera_gains(
    partial: wp.array(dtype=wp.vec2),
    lanes: int,
    rays_per_camera: int,
    gains: wp.array(dtype=wp.float32),
    semantics: wp.array(dtype=wp.float32),
):
    """Means per camera from `accumulate_camera_gains`' partial sums.

    Launch dim: B. partial: [B * lanes]; gains, semantics (out): [B].
    """
    camera = wp.tid()
    total = wp.vec2(0.0, 0.0)
    for lane in range(lanes):
        total += partial[camera * lanes + lane]
    scale = 1.0 / float(rays_per_camera)
    gains[camera] = total[0] * scale
    semantics[camera] = total[1] * scale


@wp.kernel
def register_pending_directions(grid: VoxelGrid, pending: PendingDirections, rays: CameraRays):
    """OR the direction bin of every ray into the pending mask of the voxel where it stops.

    Launch dim: B * rows * cols. The voxels the rays stop in own pending slots already
    (PendingViews assigns them from `locate_first_hits`); rays that stop nowhere, or in a voxel
    without a slot, are skipped.
    """
    tid = wp.tid()
    per_camera = rays.rows * rays.cols
    camera = tid // per_camera
    d = camera_ray(rays, camera, tid % per_camera)
    hit = cast_ray(grid, camera_position(rays.c2w[camera]), d, rays.far)
    if hit.kind == HIT_NONE:
        return
    slot = pending.slots[hit.lin]
    if slot < 0:
        return
    b = direction_bin(d, grid.bins_per_edge)
    wp.atomic_or(pending.masks, slot, b // 32, wp.int32(1) << wp.int32(b % 32))


@wp.kernel
def score_trajectories(
    partial: wp.array(dtype=wp.vec2),
    lanes: int,
    rays_per_camera: int,
    waypoints: int,
    c: float,
    gamma: float,
    scores: wp.array(dtype=wp.float32),
    gains: wp.array(dtype=wp.float32),
    semantics: wp.array(dtype=wp.float32),
):
    """Discounted VISTA score of each trajectory from its cameras' partial gain sums.

    Launch dim: T. partial: [T * P * lanes] (camera t * P + k - 1 holds waypoint k of trajectory t);
    scores (out): [T]; gains, semantics (out): [T * P] per-camera G_I and G_S.
    """
    t = wp.tid()
    scale = 1.0 / float(rays_per_camera)
    total = float(0.0)
    weight = float(1.0)
    # Walk from the last waypoint (weight gamma^0) back to the first (gamma^(P-1)).
    for back in range(waypoints):
        camera = t * waypoints + (waypoints - 1 - back)
        sums = wp.vec2(0.0, 0.0)
        for lane in range(lanes):
            sums += partial[camera * lanes + lane]
        g_i = sums[0] * scale
        g_s = sums[1] * scale
        gains[camera] = g_i
        semantics[camera] = g_s
        total += weight * (c * g_i + g_s)
        weight *= gamma
    scores[t] = total
