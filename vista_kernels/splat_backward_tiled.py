"""Backward of the tile compositing with one 256-thread block per 16x16 tile (tiled twin of
vista_kernels/splat_backward.py and of splat_fisher.accumulate_fisher).

Same maths as the per-pixel kernels: each pixel starts from its final transmittance and its
`last` (from either forward) and walks its list back to front, recovering
T_i = T_{i+1} / (1 - alpha_i) and the colour / depth / feature mass S behind Gaussian i; only
where the partial gradients are summed over pixels changes. The block:

1. walks its tile's sorted list from the largest `last` of its pixels down to the tile start
   in batches of 256 entries (lists, or parts of lists, behind every pixel's `last` are never
   read); each thread gathers one entry (mean, conic, opacity, colour, depth) and computes its
   footprint in the tile: the pixel rectangle outside which the Gaussian's alpha is certainly
   below 1/255 (`footprint_rect`). Entries with an empty footprint are dropped and the rest
   compacted in order (a block scan), so the block only visits Gaussians that can touch it;
2. takes the compacted batch SUB_BATCH (8) Gaussians at a time. Every pixel steps through the
   8 (skipping those whose footprint misses it, so a warp whose pixels are all outside does
   no maths) and leaves two numbers per Gaussian in shared memory: u = vis * dL/dalpha (zero
   where the 0.99 cap is active) and its weight w = alpha T;
3. reduces: the 32 threads of Gaussian j (a warp on a GPU) split j's footprint into 32 strided
   pixel sets and rebuild every per-pixel gradient term from (u, w, pixel offset, cotangent)
   there, so the work scales with the footprint instead of with 256 pixels; one thread per
   (Gaussian, component) sums the 32 partials and issues one atomic add per Gaussian and
   component per block (the per-pixel kernels issue one per 32-pixel warp, or per pixel).

Warp 1.19 offers no warp-level vote or shuffle outside its block-wide tile primitives, and a
block-wide wp.tile_sum per Gaussian costs its shuffles over all 8 warps plus two barriers
whether or not a warp's pixels are touched; the footprint split above replaces it with work
proportional to the touched pixels and two barriers per 8 Gaussians. The footprint test is
conservative (see footprint_rect): a skipped pixel could not have composited the Gaussian,
so the results are those of the per-pixel kernels up to the order of float additions.

Features: one block per (16-channel group, tile); per sub-batch the block also gathers the 8
Gaussians' channel slices into shared memory, and thread (Gaussian, channel) sums w * dL/dfeature
over the Gaussian's footprint (one atomic per Gaussian and channel per block). Fisher: as the
colour kernel with v_rgb = (1, 1, 1), the reducing lanes squaring the per-pixel parameter
gradients they rebuild.

Block layout: launch dim (tiles, 256) (features: (G, tiles, 256)) with block_dim = BLOCK_DIM
exactly; lane l is pixel l of the tile (row l // 16, column l % 16). The kernels rely on the
block's 256 lanes (the reduction maps 32 lanes to each of the 8 Gaussians), so on CPU they
need wp.config.enable_cpu_blocks (256 cooperative fibers per block, as on a GPU);
vista/splat/renderer.py selects them only where blocks cooperate (RasterSettings.tiled_backward).
"""

import warp as wp

from vista_kernels.splat_backward import GaussianGrad, PixelCotangents, pack_grad
from vista_kernels.splat_fisher import FisherGrad, FisherJacobians, Mat34, Mat83
from vista_kernels.splat_raster import (
    ALPHA_MAX,
    ALPHA_MIN,
    FEATURE_CHUNK,
    TILE_PIXELS,
    TILE_SIZE,
    RasterData,
    thread_pixel,
)
from vista_kernels.splat_raster_tiled import GaussianGeometry, load_geometry

# No adjoints: these kernels are the hand-written adjoints.
wp.set_module_options({"enable_backward": False})

BLOCK_DIM = 256  # the launch's block_dim (required, not a maximum)
BATCH = 256  # list entries gathered per batch: one per thread
SUB_BATCH = 8  # Gaussians per reduction round
LANES_PER_GAUSSIAN = BLOCK_DIM // SUB_BATCH  # 32: two per tile column, alternate rows
UW_ROWS = 2 * SUB_BATCH  # shared rows: u of the 8 Gaussians, then their w
PADDED = BATCH + 1  # row stride of the partial sums: readers of one part hit distinct banks
GRAD_SIZE = 10  # GaussianGrad components
ALPHA_GRAD_SIZE = 6  # mean2d x, y, conic a, b, c, opacity: the alpha path alone
FISHER_SIZE = 14  # FisherGrad components
# Two blocks per SM: at most 128 registers. Left alone NVRTC (13.4, sm_90) gives the colour,
# feature and Fisher kernels 156, 159 and 184 registers (one block per SM); capped, they spill
# 64, 0 and 96 bytes per thread (a pixel's state, its 16 (u, w) values and, while reducing, one
# Gaussian's terms are what is live). A tuning knob for the GPU measurements.
LAUNCH_BOUNDS = (BLOCK_DIM, 2)

# footprint_rect margins. The rectangle bounds the ellipse sigma <= tau' with
# tau' = RECT_TAU_SCALE * ln(255 o) + RECT_TAU_PAD (alpha >= 1/255 needs sigma <= ln(255 o)),
# widened by RECT_PIXEL_PAD pixels; conics with det < RECT_MIN_DET * a * c (elongated beyond
# about 60:1 along a diagonal, where the float rounding of sigma grows with the condition
# number) take the whole tile.
RECT_TAU_SCALE = wp.constant(1.02)
RECT_TAU_PAD = wp.constant(1.0e-3)
RECT_PIXEL_PAD = wp.constant(1.0)
RECT_MIN_DET = wp.constant(1.0e-3)

# A gathered list entry lives in four shared tiles, read as needed: its footprint (tile-local
# pixel bounds x0, x1, y0, y1, inclusive, as exact small floats: a vec4) and (sorted list index,
# Gaussian id) first, its GaussianGeometry (mean2d, conic, opacity) where the footprint covers the
# pixel, its colour and depth (a vec4) where the pixel composites it.
EntryIds = wp.types.vector(length=2, dtype=wp.int32)
# Per pixel, the (u, w) of one sub-batch: u of Gaussian jj at jj, its w at SUB_BATCH + jj.
SubBatchValues = wp.types.vector(length=UW_ROWS, dtype=wp.float32)
AlphaGrad = wp.types.vector(length=ALPHA_GRAD_SIZE, dtype=wp.float32)


@wp.func
def rotate_in(v: SubBatchValues, u: float, w: float) -> SubBatchValues:
    """v with u and w shifted in at the ends of its halves (the oldest values shifted out): after
    SUB_BATCH calls, the values of call i sit at i and SUB_BATCH + i."""
    return SubBatchValues(
        v[1], v[2], v[3], v[4], v[5], v[6], v[7], u, v[9], v[10], v[11], v[12], v[13], v[14], v[15], w
    )


@wp.func
def footprint_rect(
    mx: float, my: float, a: float, b: float, c: float, o: float, x_hi: int, y_hi: int, tile_x0: int,
    tile_y0: int,
) -> wp.vec4:
    """Tile-local pixel bounds (x0, x1, y0, y1), inclusive, of the pixels a Gaussian may composite.

    alpha = min(0.99, o exp(-sigma)) >= 1/255 needs o >= 1/255 and sigma <= ln(255 o), and
    sigma = d^T Q d / 2 (Q = [[a, b], [b, c]], d = mean - pixel centre) exceeds tau for
    |dx| > sqrt(2 tau c / det Q) whatever dy (and likewise in y). The bounds use a tau and a
    half-width inflated by the RECT_* margins, which are far above the float error of sigma
    for conics no more elongated than RECT_MIN_DET allows; others, and non-positive-definite
    conics, get the whole tile. x_hi / y_hi: last tile-local column / row inside the image.
    Empty (x0 > x1) when no pixel can be reached.
    """
    x0 = float(0.0)
    x1 = float(x_hi)
    y0 = float(0.0)
    y1 = float(y_hi)
    if o < ALPHA_MIN:  # alpha <= o < 1/255 everywhere
        return wp.vec4(1.0, 0.0, 1.0, 0.0)
    det = a * c - b * b
    if a > 0.0 and c > 0.0 and det > RECT_MIN_DET * a * c:
        tau = RECT_TAU_SCALE * wp.max(wp.log(o / ALPHA_MIN), 0.0) + RECT_TAU_PAD
        hx = wp.sqrt(2.0 * tau * c / det) + RECT_PIXEL_PAD
        hy = wp.sqrt(2.0 * tau * a / det) + RECT_PIXEL_PAD
        # pixel centre col + 0.5 within [mx - hx, mx + hx]; clamped before the int conversion
        x0 = wp.max(x0, wp.clamp(wp.ceil(mx - hx - 0.5) - float(tile_x0), -1.0, 16.0))
        x1 = wp.min(x1, wp.clamp(wp.floor(mx + hx - 0.5) - float(tile_x0), -1.0, 16.0))
        y0 = wp.max(y0, wp.clamp(wp.ceil(my - hy - 0.5) - float(tile_y0), -1.0, 16.0))
        y1 = wp.min(y1, wp.clamp(wp.floor(my + hy - 0.5) - float(tile_y0), -1.0, 16.0))
    return wp.vec4(x0, x1, y0, y1)


@wp.func
def gather_entry(data: RasterData, k: int, valid: bool, b_lo: int, x_hi: int, y_hi: int, tile_x0: int, tile_y0: int):
    """(footprint, geometry, colour and depth, ids, live) of sorted index k; live = 1 when k is in
    the batch and its footprint in the tile is not empty. Invalid lanes load the batch's first
    entry (never used)."""
    kk = k
    if not valid:
        kk = b_lo
    g = data.gaussian_ids[kk]
    q = load_geometry(data, g)
    r = footprint_rect(q[0], q[1], q[2], q[3], q[4], q[5], x_hi, y_hi, tile_x0, tile_y0)
    cl = data.colors[g]
    live = int(0)
    if valid and r[0] <= r[1] and r[2] <= r[3]:
        live = 1
    return r, q, wp.vec4(cl[0], cl[1], cl[2], data.depths[g]), EntryIds(kk, g), live


@wp.func
def in_footprint(r: wp.vec4, lx: float, ly: float) -> bool:
    return lx >= r[0] and lx <= r[1] and ly >= r[2] and ly <= r[3]


@wp.func
def alpha_terms(q: GaussianGeometry, px: float, py: float):
    """(alpha, vis, dx, dy, used) as splat_raster.gaussian_alpha, from a gathered geometry.

    Written term for term like gaussian_alpha (and splat_raster_tiled.geometry_alpha) so every
    kernel rounds alike and agrees on which Gaussians a pixel composited.
    """
    dx = q[0] - px
    dy = q[1] - py
    sigma = 0.5 * (q[2] * dx * dx + q[4] * dy * dy) + q[3] * dx * dy
    vis = wp.exp(-sigma)
    alpha = wp.min(ALPHA_MAX, q[5] * vis)
    used = sigma >= 0.0 and alpha >= ALPHA_MIN
    return alpha, vis, dx, dy, used


@wp.func
def masked_alpha_adjoint(q: GaussianGeometry, vis: float, v_alpha: float) -> float:
    """u = vis * dL/dalpha, or 0 where the 0.99 cap is active (as splat_backward.alpha_vjp)."""
    u = float(0.0)
    if q[5] * vis <= ALPHA_MAX:
        u = vis * v_alpha
    return u


@wp.func
def alpha_path(q: GaussianGeometry, u: float, dx: float, dy: float):
    """(v_mean2d, v_conic, v_opacity) of one pixel from u (splat_backward.alpha_vjp's terms)."""
    v_sigma = -q[5] * u
    v_conic = wp.vec3(0.5 * dx * dx * v_sigma, dx * dy * v_sigma, 0.5 * dy * dy * v_sigma)
    v_mean2d = v_sigma * wp.vec2(q[2] * dx + q[3] * dy, q[3] * dx + q[4] * dy)
    return v_mean2d, v_conic, u


@wp.func
def colour_step(
    cz: wp.vec4, trans: float, alpha: float, vc: wp.vec3, vd: float, va_end: float, s_rgb: wp.vec3,
    s_depth: float,
):
    """One composited Gaussian of a pixel, back to front (splat_backward.pixel_contribution).

    va_end = v_alpha_image * t_final. Returns (dL/dalpha, w, transmittance before it, S_rgb,
    S_depth behind it).
    """
    ra = 1.0 / (1.0 - alpha)
    trans = trans * ra
    w = alpha * trans
    c = wp.vec3(cz[0], cz[1], cz[2])
    z = cz[3]
    v_alpha = wp.dot(vc, c * trans - s_rgb * ra) + vd * (z * trans - s_depth * ra) + va_end * ra
    return v_alpha, w, trans, s_rgb + w * c, s_depth + w * z


@wp.func
def tile_origin(data: RasterData, tile: int):
    """(first column, first row, last tile-local column, last tile-local row inside the image)."""
    ty = tile // data.tiles_x
    tile_x0 = (tile - ty * data.tiles_x) * TILE_SIZE
    tile_y0 = ty * TILE_SIZE
    x_hi = wp.min(TILE_SIZE - 1, data.width - 1 - tile_x0)
    y_hi = wp.min(TILE_SIZE - 1, data.height - 1 - tile_y0)
    return tile_x0, tile_y0, x_hi, y_hi


@wp.kernel(launch_bounds=LAUNCH_BOUNDS)
def rasterize_pixels_backward_tiled(
    data: RasterData,
    cot: PixelCotangents,
    v_gauss: wp.array2d(dtype=float),
):
    """Gradients of rgb, depth and alpha w.r.t. the per-Gaussian inputs (tiled twin of
    splat_backward.rasterize_pixels_backward_reduced).

    Launch dim: (tiles, 256) with block_dim = BLOCK_DIM. Inputs: data, cot ([H, W] arrays;
    t_final / last from either forward). Output: v_gauss [N, 10] float (GaussianGrad's
    components: mean2d x, y, conic a, b, c, opacity, colour r, g, b, depth), accumulated
    (zero-initialised by the caller).
    """
    tile, lane = wp.tid()
    _tile, row, col = thread_pixel(data, tile * TILE_PIXELS + lane)
    inside = row < data.height and col < data.width
    px = float(col) + 0.5
    py = float(row) + 0.5
    lx = float(lane % TILE_SIZE)
    ly = float(lane // TILE_SIZE)
    tile_x0, tile_y0, x_hi, y_hi = tile_origin(data, tile)
    start = data.ranges[tile, 0]
    stop = start
    t_end = float(1.0)
    vc = wp.vec3(0.0)
    vd = float(0.0)
    va = float(0.0)
    if inside:
        stop = cot.last[row, col]
        t_end = cot.t_final[row, col]
        vc = cot.v_rgb[row, col]
        vd = cot.v_depth[row, col]
        va = cot.v_alpha[row, col]
    trans = t_end
    va_end = va * t_end
    s_rgb = t_end * data.background[0]
    s_depth = float(0.0)

    fp_s = wp.tile_empty(shape=BATCH, dtype=wp.vec4, storage="shared")
    ids_s = wp.tile_empty(shape=BATCH, dtype=EntryIds, storage="shared")
    geo_s = wp.tile_empty(shape=BATCH, dtype=GaussianGeometry, storage="shared")
    col_s = wp.tile_empty(shape=BATCH, dtype=wp.vec4, storage="shared")
    slot_s = wp.tile_empty(shape=BATCH, dtype=int, storage="shared")
    uw_s = wp.tile_empty(shape=(UW_ROWS, BATCH), dtype=float, storage="shared")
    part_s = wp.tile_empty(shape=(GRAD_SIZE, PADDED), dtype=float, storage="shared")
    cot_s = wp.tile_empty(shape=(4, BATCH), dtype=float, storage="shared")  # v_rgb, v_depth per pixel
    wp.tile_assign(cot_s, wp.tile(wp.vec4(vc[0], vc[1], vc[2], vd)), offset=(0, 0))

    block_stop = wp.tile_max(wp.tile(stop))[0]
    for b_hi in range(block_stop, start, -BATCH):
        b_lo = wp.max(start, b_hi - BATCH)
        k = b_hi - 1 - lane  # lane 0 takes the entry furthest back
        fp, geo, cz, ids, live = gather_entry(data, k, k >= b_lo, b_lo, x_hi, y_hi, tile_x0, tile_y0)
        # The scan is also the barrier that keeps the scatters below from overwriting a batch
        # that slower threads are still reducing.
        wp.tile_assign(slot_s, wp.tile_scan_inclusive(wp.tile(live)), offset=(0,))
        count = slot_s[BATCH - 1]
        slot = slot_s[lane] - live
        wp.tile_scatter_masked(fp_s, slot, fp, live == 1)
        wp.tile_scatter_masked(ids_s, slot, ids, live == 1)
        wp.tile_scatter_masked(geo_s, slot, geo, live == 1)
        wp.tile_scatter_masked(col_s, slot, cz, live == 1)
        for sb in range(0, count, SUB_BATCH):
            # Step 2: every pixel through the sub-batch, back to front.
            uw = SubBatchValues()
            for n in range(sb, sb + SUB_BATCH):  # runtime bounds keep it rolled (fewer registers)
                u = float(0.0)
                w = float(0.0)
                if n < count:
                    if ids_s[n][0] < stop and in_footprint(fp_s[n], lx, ly):
                        q = geo_s[n]
                        alpha, vis, dx, dy, used = alpha_terms(q, px, py)
                        if used:
                            v_alpha, w, trans, s_rgb, s_depth = colour_step(
                                col_s[n], trans, alpha, vc, vd, va_end, s_rgb, s_depth
                            )
                            u = masked_alpha_adjoint(q, vis, v_alpha)
                uw = rotate_in(uw, u, w)
            wp.tile_assign(uw_s, wp.tile(uw), offset=(0, 0))
            # Step 3a: lane (j, part) sums Gaussian j's terms over its part of the footprint.
            j = lane // LANES_PER_GAUSSIAN
            part = lane - j * LANES_PER_GAUSSIAN
            grad = GaussianGrad()
            if sb + j < count:
                r = fp_s[sb + j]
                lc = int(r[0]) + part % TILE_SIZE
                if lc <= int(r[1]):
                    q = geo_s[sb + j]
                    dx = q[0] - (float(tile_x0 + lc) + 0.5)
                    for lr in range(int(r[2]) + part // TILE_SIZE, int(r[3]) + 1, 2):
                        p = lr * TILE_SIZE + lc
                        w = uw_s[SUB_BATCH + j, p]
                        if w > 0.0:  # composited here (w = alpha T > 0)
                            dy = q[1] - (float(tile_y0 + lr) + 0.5)
                            v_mean2d, v_conic, v_o = alpha_path(q, uw_s[j, p], dx, dy)
                            grad += pack_grad(
                                v_mean2d, v_conic, v_o, w * wp.vec3(cot_s[0, p], cot_s[1, p], cot_s[2, p]),
                                w * cot_s[3, p],
                            )
            wp.tile_assign(part_s, wp.tile(grad), offset=(0, 0))
            # Step 3b: one thread per (Gaussian, component) adds the partials, one atomic each.
            if lane < SUB_BATCH * GRAD_SIZE:
                j2 = lane // GRAD_SIZE
                comp = lane - j2 * GRAD_SIZE
                if sb + j2 < count:
                    r = fp_s[sb + j2]
                    width = int(r[1]) - int(r[0]) + 1
                    total = float(0.0)
                    for half in range(2):
                        first = j2 * LANES_PER_GAUSSIAN + half * TILE_SIZE
                        for i in range(width):
                            total += part_s[comp, first + i]
                    if total != 0.0:
                        wp.atomic_add(v_gauss, ids_s[sb + j2][1], comp, total)


@wp.struct
class TiledFeatureCotangents:
    """Features, their image cotangent and the forward's per-pixel state, as float arrays."""

    features: wp.array2d(dtype=float)  # [N, F]
    v_out: wp.array3d(dtype=float)  # [H, W, F]
    t_final: wp.array2d(dtype=float)
    last: wp.array2d(dtype=wp.int32)


def make_features_backward_kernel(width: int):
    """rasterize_features_backward_tiled for groups of `width` channels (width * SUB_BATCH <= 256)."""
    Group = wp.types.vector(length=width, dtype=wp.float32)
    feat_len = SUB_BATCH * width

    @wp.kernel(launch_bounds=LAUNCH_BOUNDS)
    def rasterize_features_backward_tiled(
        data: RasterData,
        fc: TiledFeatureCotangents,
        v_features: wp.array2d(dtype=float),
        v_gauss: wp.array2d(dtype=float),
    ):
        """Gradients of one group of `width` feature channels (tiled twin of
        splat_backward.rasterize_features_backward_reduced).

        Launch dim: (G, tiles, 256) with block_dim = BLOCK_DIM, G = F / width: block (group,
        tile) handles that group's channels for the tile. Per sub-batch the block gathers the
        8 Gaussians' channel slices into shared memory (one channel per thread), each pixel
        steps through them as in rasterize_pixels_backward_tiled, then thread (j, channel)
        sums w * v_out over Gaussian j's footprint (one atomic per Gaussian and channel per
        block) and the alpha path is reduced as in the colour kernel. Inputs: data, fc.
        Outputs (accumulated, zero-initialised): v_features [N, F] float, and the alpha path
        of these channels added to v_gauss [N, 10] float (components 0-5).
        """
        group, tile, lane = wp.tid()
        _tile, row, col = thread_pixel(data, tile * TILE_PIXELS + lane)
        inside = row < data.height and col < data.width
        px = float(col) + 0.5
        py = float(row) + 0.5
        lx = float(lane % TILE_SIZE)
        ly = float(lane // TILE_SIZE)
        tile_x0, tile_y0, x_hi, y_hi = tile_origin(data, tile)
        channel0 = group * width
        start = data.ranges[tile, 0]
        stop = start
        trans = float(1.0)
        vf = Group()
        if inside:
            stop = fc.last[row, col]
            trans = fc.t_final[row, col]
            for i in range(width):
                vf[i] = fc.v_out[row, col, channel0 + i]
        s_feat = Group()

        fp_s = wp.tile_empty(shape=BATCH, dtype=wp.vec4, storage="shared")
        ids_s = wp.tile_empty(shape=BATCH, dtype=EntryIds, storage="shared")
        geo_s = wp.tile_empty(shape=BATCH, dtype=GaussianGeometry, storage="shared")
        slot_s = wp.tile_empty(shape=BATCH, dtype=int, storage="shared")
        uw_s = wp.tile_empty(shape=(UW_ROWS, BATCH), dtype=float, storage="shared")
        part_s = wp.tile_empty(shape=(ALPHA_GRAD_SIZE, PADDED), dtype=float, storage="shared")
        feat_s = wp.tile_empty(shape=BATCH, dtype=float, storage="shared")  # [sub-batch entry, channel]

        block_stop = wp.tile_max(wp.tile(stop))[0]
        for b_hi in range(block_stop, start, -BATCH):
            b_lo = wp.max(start, b_hi - BATCH)
            k = b_hi - 1 - lane
            fp, geo, _cz, ids, live = gather_entry(data, k, k >= b_lo, b_lo, x_hi, y_hi, tile_x0, tile_y0)
            wp.tile_assign(slot_s, wp.tile_scan_inclusive(wp.tile(live)), offset=(0,))  # also the barrier
            count = slot_s[BATCH - 1]
            slot = slot_s[lane] - live
            wp.tile_scatter_masked(fp_s, slot, fp, live == 1)
            wp.tile_scatter_masked(ids_s, slot, ids, live == 1)
            wp.tile_scatter_masked(geo_s, slot, geo, live == 1)
            for sb in range(0, count, SUB_BATCH):
                # Channel slices of the sub-batch: thread (j, i) reads channel i of Gaussian j.
                fj = lane // width
                v = float(0.0)
                if lane < feat_len and sb + fj < count:
                    v = fc.features[ids_s[sb + fj][1], channel0 + lane - fj * width]
                wp.tile_assign(feat_s, wp.tile(v), offset=(0,))
                uw = SubBatchValues()
                for n in range(sb, sb + SUB_BATCH):
                    u = float(0.0)
                    w = float(0.0)
                    if n < count:
                        if ids_s[n][0] < stop and in_footprint(fp_s[n], lx, ly):
                            q = geo_s[n]
                            alpha, vis, dx, dy, used = alpha_terms(q, px, py)
                            if used:
                                # splat_backward.feature_contribution's terms, channel by channel
                                # (v_alpha = vf . (T f - S / (1 - alpha)), in wp.dot's order).
                                ra = 1.0 / (1.0 - alpha)
                                trans = trans * ra
                                w = alpha * trans
                                row0 = (n - sb) * width
                                v_alpha = float(0.0)
                                for i in range(width):
                                    f = feat_s[row0 + i]
                                    v_alpha += vf[i] * (trans * f - ra * s_feat[i])
                                    s_feat[i] = s_feat[i] + w * f
                                u = masked_alpha_adjoint(q, vis, v_alpha)
                    uw = rotate_in(uw, u, w)
                wp.tile_assign(uw_s, wp.tile(uw), offset=(0, 0))
                # Channel sums: thread (j, channel) over Gaussian j's whole footprint.
                if lane < feat_len and sb + fj < count:
                    r = fp_s[sb + fj]
                    channel = channel0 + lane - fj * width
                    acc = float(0.0)
                    for lr in range(int(r[2]), int(r[3]) + 1):
                        for lc in range(int(r[0]), int(r[1]) + 1):
                            w = uw_s[SUB_BATCH + fj, lr * TILE_SIZE + lc]
                            if w > 0.0:
                                acc += w * fc.v_out[tile_y0 + lr, tile_x0 + lc, channel]
                    if acc != 0.0:
                        wp.atomic_add(v_features, ids_s[sb + fj][1], channel, acc)
                # Alpha path: as in rasterize_pixels_backward_tiled, six components.
                j = lane // LANES_PER_GAUSSIAN
                part = lane - j * LANES_PER_GAUSSIAN
                grad = AlphaGrad()
                if sb + j < count:
                    r = fp_s[sb + j]
                    lc = int(r[0]) + part % TILE_SIZE
                    if lc <= int(r[1]):
                        q = geo_s[sb + j]
                        dx = q[0] - (float(tile_x0 + lc) + 0.5)
                        for lr in range(int(r[2]) + part // TILE_SIZE, int(r[3]) + 1, 2):
                            p = lr * TILE_SIZE + lc
                            if uw_s[SUB_BATCH + j, p] > 0.0:
                                dy = q[1] - (float(tile_y0 + lr) + 0.5)
                                v_mean2d, v_conic, v_o = alpha_path(q, uw_s[j, p], dx, dy)
                                grad += AlphaGrad(v_mean2d[0], v_mean2d[1], v_conic[0], v_conic[1], v_conic[2], v_o)
                wp.tile_assign(part_s, wp.tile(grad), offset=(0, 0))
                if lane < SUB_BATCH * ALPHA_GRAD_SIZE:
                    j2 = lane // ALPHA_GRAD_SIZE
                    comp = lane - j2 * ALPHA_GRAD_SIZE
                    if sb + j2 < count:
                        r = fp_s[sb + j2]
                        width_px = int(r[1]) - int(r[0]) + 1
                        total = float(0.0)
                        for half in range(2):
                            first = j2 * LANES_PER_GAUSSIAN + half * TILE_SIZE
                            for i in range(width_px):
                                total += part_s[comp, first + i]
                        if total != 0.0:
                            wp.atomic_add(v_gauss, ids_s[sb + j2][1], comp, total)

    return rasterize_features_backward_tiled


@wp.func
def fisher_squares(
    jm: Mat83, jq: Mat34, js: wp.mat33, v_mean2d: wp.vec2, v_conic: wp.vec3, v_o: float, w: float
) -> FisherGrad:
    """Squared parameter gradients of one pixel (the terms of splat_fisher.pixel_fisher)."""
    out = FisherGrad()
    for j in range(3):
        g_mean = (
            v_mean2d[0] * jm[0, j] + v_mean2d[1] * jm[1, j]
            + v_conic[0] * jm[2, j] + v_conic[1] * jm[3, j] + v_conic[2] * jm[4, j]
            + w * (jm[5, j] + jm[6, j] + jm[7, j])
        )
        g_scale = v_conic[0] * js[0, j] + v_conic[1] * js[1, j] + v_conic[2] * js[2, j]
        out[j] = g_mean * g_mean
        out[7 + j] = g_scale * g_scale
        out[11 + j] = w * w
    for j in range(4):
        g_quat = v_conic[0] * jq[0, j] + v_conic[1] * jq[1, j] + v_conic[2] * jq[2, j]
        out[3 + j] = g_quat * g_quat
    out[10] = v_o * v_o
    return out


@wp.kernel(launch_bounds=LAUNCH_BOUNDS)
def accumulate_fisher_tiled(
    data: RasterData,
    t_final: wp.array2d(dtype=float),
    last: wp.array2d(dtype=wp.int32),
    jac: FisherJacobians,
    sums: wp.array2d(dtype=float),
):
    """Each pixel's squared parameter gradients of sum_c rgb[p, c], summed per Gaussian (tiled
    twin of splat_fisher.accumulate_fisher).

    As rasterize_pixels_backward_tiled with v_rgb = (1, 1, 1) and no depth / alpha cotangent;
    in the reduction each lane squares the per-pixel parameter gradients it rebuilds (Jacobians
    of its Gaussian from compute_fisher_jacobians), so the sum is of squares, as the Fisher
    diagonal needs. Launch dim: (tiles, 256) with block_dim = BLOCK_DIM. Inputs: data,
    t_final / last [H, W] from either forward, jac. Output: sums [N, 14] float (FisherGrad's
    components), accumulated (zero-initialised by the caller).
    """
    tile, lane = wp.tid()
    _tile, row, col = thread_pixel(data, tile * TILE_PIXELS + lane)
    inside = row < data.height and col < data.width
    px = float(col) + 0.5
    py = float(row) + 0.5
    lx = float(lane % TILE_SIZE)
    ly = float(lane // TILE_SIZE)
    tile_x0, tile_y0, x_hi, y_hi = tile_origin(data, tile)
    start = data.ranges[tile, 0]
    stop = start
    trans = float(1.0)
    if inside:
        stop = last[row, col]
        trans = t_final[row, col]
    s_rgb = trans * data.background[0]

    fp_s = wp.tile_empty(shape=BATCH, dtype=wp.vec4, storage="shared")
    ids_s = wp.tile_empty(shape=BATCH, dtype=EntryIds, storage="shared")
    geo_s = wp.tile_empty(shape=BATCH, dtype=GaussianGeometry, storage="shared")
    col_s = wp.tile_empty(shape=BATCH, dtype=wp.vec4, storage="shared")
    slot_s = wp.tile_empty(shape=BATCH, dtype=int, storage="shared")
    uw_s = wp.tile_empty(shape=(UW_ROWS, BATCH), dtype=float, storage="shared")
    part_s = wp.tile_empty(shape=(FISHER_SIZE, PADDED), dtype=float, storage="shared")

    block_stop = wp.tile_max(wp.tile(stop))[0]
    for b_hi in range(block_stop, start, -BATCH):
        b_lo = wp.max(start, b_hi - BATCH)
        k = b_hi - 1 - lane
        fp, geo, cz, ids, live = gather_entry(data, k, k >= b_lo, b_lo, x_hi, y_hi, tile_x0, tile_y0)
        wp.tile_assign(slot_s, wp.tile_scan_inclusive(wp.tile(live)), offset=(0,))  # also the barrier
        count = slot_s[BATCH - 1]
        slot = slot_s[lane] - live
        wp.tile_scatter_masked(fp_s, slot, fp, live == 1)
        wp.tile_scatter_masked(ids_s, slot, ids, live == 1)
        wp.tile_scatter_masked(geo_s, slot, geo, live == 1)
        wp.tile_scatter_masked(col_s, slot, cz, live == 1)
        for sb in range(0, count, SUB_BATCH):
            uw = SubBatchValues()
            for n in range(sb, sb + SUB_BATCH):
                u = float(0.0)
                w = float(0.0)
                if n < count:
                    if ids_s[n][0] < stop and in_footprint(fp_s[n], lx, ly):
                        q = geo_s[n]
                        alpha, vis, dx, dy, used = alpha_terms(q, px, py)
                        if used:
                            # splat_fisher.pixel_fisher's recursion: v_rgb = (1, 1, 1), no depth.
                            ra = 1.0 / (1.0 - alpha)
                            trans = trans * ra
                            w = alpha * trans
                            cz = col_s[n]
                            c = wp.vec3(cz[0], cz[1], cz[2])
                            v_alpha = wp.dot(wp.vec3(1.0), c * trans - s_rgb * ra)
                            s_rgb = s_rgb + w * c
                            u = masked_alpha_adjoint(q, vis, v_alpha)
                uw = rotate_in(uw, u, w)
            wp.tile_assign(uw_s, wp.tile(uw), offset=(0, 0))
            j = lane // LANES_PER_GAUSSIAN
            part = lane - j * LANES_PER_GAUSSIAN
            squares = FisherGrad()
            if sb + j < count:
                r = fp_s[sb + j]
                lc = int(r[0]) + part % TILE_SIZE
                if lc <= int(r[1]):
                    q = geo_s[sb + j]
                    g = ids_s[sb + j][1]
                    jm = jac.mean[g]
                    jq = jac.quat[g]
                    js = jac.scale[g]
                    dx = q[0] - (float(tile_x0 + lc) + 0.5)
                    for lr in range(int(r[2]) + part // TILE_SIZE, int(r[3]) + 1, 2):
                        p = lr * TILE_SIZE + lc
                        w = uw_s[SUB_BATCH + j, p]
                        if w > 0.0:
                            dy = q[1] - (float(tile_y0 + lr) + 0.5)
                            v_mean2d, v_conic, v_o = alpha_path(q, uw_s[j, p], dx, dy)
                            squares += fisher_squares(jm, jq, js, v_mean2d, v_conic, v_o, w)
            wp.tile_assign(part_s, wp.tile(squares), offset=(0, 0))
            if lane < SUB_BATCH * FISHER_SIZE:
                j2 = lane // FISHER_SIZE
                comp = lane - j2 * FISHER_SIZE
                if sb + j2 < count:
                    r = fp_s[sb + j2]
                    width = int(r[1]) - int(r[0]) + 1
                    total = float(0.0)
                    for half in range(2):
                        first = j2 * LANES_PER_GAUSSIAN + half * TILE_SIZE
                        for i in range(width):
                            total += part_s[comp, first + i]
                    if total != 0.0:
                        wp.atomic_add(sums, ids_s[sb + j2][1], comp, total)


# (chunks per group, kernel), as splat_raster_tiled.FEATURE_GROUPS but 16 channels per block
# only: a pixel carries its cotangent and the mass behind it for every channel of the group, and
# at 32 channels that state alone (64 floats) takes the kernel to 196 registers, which the
# two-blocks-per-SM bound turns into 232 bytes of spills per thread; 16 fit without any. Each
# group's block re-walks the list (the forward's 32-wide groups halve that walk).
FEATURE_GROUPS = ((1, make_features_backward_kernel(FEATURE_CHUNK)),)
