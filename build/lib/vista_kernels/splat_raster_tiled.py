"""Forward compositing with one 256-thread block per 16x16 tile and shared-memory batches.

Same outputs as vista_kernels/splat_raster.py (same rules, same per-pixel order of float
operations, so the results agree to rounding and `last` / `t_final` are identical), but the
per-Gaussian data reach the pixels differently: the block walks its tile's sorted list in
batches of block_dim entries; each thread gathers one Gaussian of the batch (sorted index
batch start + lane, so the id reads are coalesced) into shared tiles, then every pixel
composites the whole batch from shared memory. This turns 256 reads of every Gaussian per
tile (one per pixel, served by L1 at best) into one global gather, and a block-wide vote
before each batch stops the block once all its pixels are saturated, which the
thread-per-pixel kernel cannot do (its threads stop one by one, and the warp runs until the
slowest lane stops).

Block layout: launch dim (tiles, 256) with block_dim = 256, so block b is image tile b and
lane l is its pixel l (row l // 16, column l % 16). Every thread reaches every tile
operation; pixels outside the image take part in the loads and votes as already saturated.
On CPU Warp runs these kernels with block_dim 1 (a block is one pixel, a batch one
Gaussian) unless wp.config.enable_cpu_blocks is set, in which case 256 cooperative fibers
run one block as on the GPU; both are correct since the batch size is wp.block_dim()
(vista/splat/renderer.py picks the thread-per-pixel kernels on CPU with one-lane blocks,
where batching buys nothing).

Features: one block per (channel group, tile), the group two 16-channel chunks wide when the
chunk count is even, so each Gaussian's alpha, recomputed per group from the same rules, is
evaluated once per 32 channels instead of once per 16. The batch's channel slices are
gathered into shared memory row by row with consecutive threads on consecutive channels
(coalesced, and no per-thread channel vector to hold in registers).
"""

import warp as wp

from vista_kernels.splat_raster import (
    ALPHA_MAX,
    ALPHA_MIN,
    FEATURE_CHUNK,
    TILE_PIXELS,
    TRANSMITTANCE_MIN,
    RasterData,
    thread_pixel,
)

# Forward only: no adjoint kernels to compile (the backward is splat_backward.py's).
wp.set_module_options({"enable_backward": False})

# Capacity of the shared batch tiles; the launch's block_dim must not exceed it.
BATCH = 256
BLOCK_DIM = 256

# mean2d x, y, conic a, b, c, opacity: everything the alpha test needs, read first.
GaussianGeometry = wp.types.vector(length=6, dtype=wp.float32)


@wp.func
def load_geometry(data: RasterData, g: int) -> GaussianGeometry:
    m = data.means2d[g]
    con = data.conics[g]
    return GaussianGeometry(m[0], m[1], con[0], con[1], con[2], data.opacities[g])


@wp.func
def geometry_alpha(q: GaussianGeometry, px: float, py: float):
    """(alpha, used) as splat_raster.gaussian_alpha, from a shared-memory copy.

    The expression is written term for term like gaussian_alpha so both kernels round alike.
    """
    dx = q[0] - px
    dy = q[1] - py
    sigma = 0.5 * (q[2] * dx * dx + q[4] * dy * dy) + q[3] * dx * dy
    vis = wp.exp(-sigma)
    alpha = wp.min(ALPHA_MAX, q[5] * vis)
    used = sigma >= 0.0 and alpha >= ALPHA_MIN
    return alpha, used


@wp.kernel
def rasterize_pixels_tiled(
    data: RasterData,
    rgb: wp.array2d(dtype=wp.vec3),
    depth: wp.array2d(dtype=float),
    t_final: wp.array2d(dtype=float),
    last: wp.array2d(dtype=wp.int32),
):
    """Composite colour, depth and transmittance of every pixel (tiled twin of rasterize_pixels).

    Launch dim: (tiles, 256) with block_dim = BLOCK_DIM (GPU) or any block_dim <= BATCH.
    Inputs: data. Outputs [H, W]: rgb vec3 (with background), depth (sum w z), t_final,
    last int32 (one past the sorted index of the last composited Gaussian; the tile start
    when none), identical to rasterize_pixels.
    """
    tile, lane = wp.tid()
    _tile, row, col = thread_pixel(data, tile * TILE_PIXELS + lane)
    inside = row < data.height and col < data.width
    px = float(col) + 0.5
    py = float(row) + 0.5
    start = data.ranges[tile, 0]
    end = data.ranges[tile, 1]
    lanes = wp.block_dim()
    block_lane = lane % lanes
    geo_s = wp.tile_empty(shape=BATCH, dtype=GaussianGeometry, storage="shared")
    color_s = wp.tile_empty(shape=BATCH, dtype=wp.vec4, storage="shared")  # r, g, b, depth
    trans = float(1.0)
    c = wp.vec3(0.0)
    d = float(0.0)
    stop = start
    done = int(1)
    if inside:
        done = 0
    for b in range(start, end, lanes):
        # The vote is also the barrier that keeps the loads below from overwriting a batch
        # that slower threads are still compositing.
        if wp.tile_min(wp.tile(done))[0] > 0:
            break
        # Lanes past the end load the last entry again (never read): no branch and no
        # vector selects, which keeps the kernel at fewer registers.
        g = data.gaussian_ids[wp.min(b + block_lane, end - 1)]
        geo = load_geometry(data, g)
        cl = data.colors[g]
        cz = wp.vec4(cl[0], cl[1], cl[2], data.depths[g])
        wp.tile_assign(geo_s, wp.tile(geo, preserve_type=True), offset=(0,))
        wp.tile_assign(color_s, wp.tile(cz, preserve_type=True), offset=(0,))
        if done == 0:
            count = wp.min(lanes, end - b)
            for j in range(count):
                alpha, used = geometry_alpha(geo_s[j], px, py)
                if used:
                    next_t = trans * (1.0 - alpha)
                    if next_t <= TRANSMITTANCE_MIN:
                        done = 1
                        break
                    w = alpha * trans
                    q = color_s[j]
                    c += w * wp.vec3(q[0], q[1], q[2])
                    d += w * q[3]
                    trans = next_t
                    stop = b + j + 1
    if inside:
        rgb[row, col] = c + trans * data.background[0]
        depth[row, col] = d
        t_final[row, col] = trans
        last[row, col] = stop


def make_features_kernel(width: int):
    """rasterize_features_tiled for groups of `width` channels (a multiple of FEATURE_CHUNK)."""
    Group = wp.types.vector(length=width, dtype=wp.float32)
    feat_len = BATCH * width

    @wp.kernel
    def rasterize_features_tiled(
        data: RasterData,
        features: wp.array2d(dtype=float),
        last: wp.array2d(dtype=wp.int32),
        out: wp.array3d(dtype=Group),
    ):
        """Composite one group of `width` channels per block (tiled twin of rasterize_features).

        Launch dim: (G, tiles, 256) with block_dim = BLOCK_DIM (or any block_dim <= BATCH),
        G = F / width: block (group, tile) composites that group for the tile's 256 pixels.
        Per batch the block gathers the geometry and ids (one Gaussian per thread), then the
        batch's width-channel slices row by row (consecutive threads read consecutive
        channels of one Gaussian: coalesced, and no per-thread vector in registers), into
        shared memory. The block walks up to the largest `last` of its pixels (from
        rasterize_pixels[_tiled]); each pixel stops at its own. Inputs: data, features
        [N, F] float, last [H, W]. Output: out [H, W, G] Group (the [H, W, F] image).
        """
        group, tile, lane = wp.tid()
        _tile, row, col = thread_pixel(data, tile * TILE_PIXELS + lane)
        inside = row < data.height and col < data.width
        px = float(col) + 0.5
        py = float(row) + 0.5
        start = data.ranges[tile, 0]
        stop = start
        if inside:
            stop = last[row, col]
        lanes = wp.block_dim()
        block_lane = lane % lanes
        block_stop = wp.tile_max(wp.tile(stop))[0]
        geo_s = wp.tile_empty(shape=BATCH, dtype=GaussianGeometry, storage="shared")
        ids_s = wp.tile_empty(shape=BATCH, dtype=int, storage="shared")
        feat_s = wp.tile_empty(shape=feat_len, dtype=float, storage="shared")  # [batch entry, channel]
        trans = float(1.0)
        acc = Group()
        channel0 = group * width
        for b in range(start, block_stop, lanes):
            g = data.gaussian_ids[wp.min(b + block_lane, block_stop - 1)]  # as in rasterize_pixels_tiled
            geo = load_geometry(data, g)
            # tile_assign syncs only after its writes: this barrier keeps them from
            # overwriting the previous batch while slower threads still read it.
            _barrier = wp.tile_sum(wp.tile(int(0)))[0]
            wp.tile_assign(geo_s, wp.tile(geo, preserve_type=True), offset=(0,))
            wp.tile_assign(ids_s, wp.tile(g), offset=(0,))
            count = wp.min(lanes, block_stop - b)
            for step in range(0, count * width, lanes):
                flat = step + block_lane
                v = float(0.0)
                if flat < count * width:
                    v = features[ids_s[flat // width], channel0 + flat % width]
                wp.tile_assign(feat_s, wp.tile(v), offset=(step,))
            for j in range(wp.min(lanes, stop - b)):
                alpha, used = geometry_alpha(geo_s[j], px, py)
                if used:
                    w = alpha * trans
                    for i in range(width):
                        acc[i] += w * feat_s[j * width + i]
                    trans = trans * (1.0 - alpha)
        if inside:
            out[row, col, group] = acc

    return rasterize_features_tiled, Group


# Unroll the per-channel loops of the 32-wide groups (Warp's default limit is 16).
wp.set_module_options({"max_unroll": 32})

# (chunks per group, kernel, group vector type), widest first: 32 channels (32 KiB of shared
# features per batch, 40 KiB in all, under the 48 KiB static limit) when the chunk count is
# even, else 16; the wider group evaluates each alpha once for twice the channels.
FEATURE_GROUPS = tuple((n, *make_features_kernel(n * FEATURE_CHUNK)) for n in (2, 1))
