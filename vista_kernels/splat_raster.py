"""Forward compositing of sorted Gaussians per 16x16 tile: colour, depth, alpha, features.

One thread per pixel, threads numbered tile by tile (thread = tile * 256 + pixel in tile) so a
GPU warp covers 16x2 pixels of one tile and reads the same Gaussian at the same time
(broadcast loads). Each pixel walks its tile's range front to back with the rules of
vista/splat/reference.py: alpha = min(0.99, o exp(-sigma)), skip sigma < 0 or alpha < 1/255,
stop BEFORE a Gaussian whose addition would leave T (1 - alpha) <= 1e-4. The pixel stores its
final transmittance and one past the index of its last composited Gaussian, which the feature
pass and the backward pass reuse (they walk [start, last) and never re-test termination).

Features of any width F are composited by a second kernel over the same lists, in chunks of
FEATURE_CHUNK channels held in registers (launch dim pixels x chunks); F is padded to a
multiple of the chunk by the caller.

vista_kernels/splat_raster_tiled.py holds block-per-tile twins of both kernels (shared-memory
batches, early stop per block) with the same outputs; RasterSettings.tiled_forward in
vista/splat/renderer.py selects between them.
"""

import warp as wp

TILE_SIZE = wp.constant(16)
TILE_PIXELS = wp.constant(256)
ALPHA_MIN = wp.constant(1.0 / 255.0)
ALPHA_MAX = wp.constant(0.99)
TRANSMITTANCE_MIN = wp.constant(1.0e-4)
FEATURE_CHUNK = 16

FeatureChunk = wp.types.vector(length=FEATURE_CHUNK, dtype=wp.float32)


@wp.struct
class RasterData:
    """Per-Gaussian screen-space data and the sorted, tiled intersection lists."""

    means2d: wp.array(dtype=wp.vec2)
    conics: wp.array(dtype=wp.vec3)
    opacities: wp.array(dtype=float)
    colors: wp.array(dtype=wp.vec3)
    depths: wp.array(dtype=float)
    gaussian_ids: wp.array(dtype=wp.int32)
    ranges: wp.array2d(dtype=wp.int32)
    background: wp.array(dtype=wp.vec3)  # [1]: kept on the device, so no host read of it
    width: int
    height: int
    tiles_x: int


@wp.func
def thread_pixel(data: RasterData, tid: int):
    """(tile, row, column) of a thread; row / column may lie outside the image in edge tiles."""
    tile = tid // TILE_PIXELS
    local = tid - tile * TILE_PIXELS
    ty = tile // data.tiles_x
    tx = tile - ty * data.tiles_x
    row = ty * TILE_SIZE + local // TILE_SIZE
    col = tx * TILE_SIZE + (local - (local // TILE_SIZE) * TILE_SIZE)
    return tile, row, col


@wp.func
def gaussian_alpha(data: RasterData, g: int, px: float, py: float):
    """(alpha, visibility exp(-sigma), dx, dy, used) of Gaussian g at pixel centre (px, py).

    used is False when the Gaussian is skipped (sigma < 0 or alpha < 1/255).
    """
    m = data.means2d[g]
    con = data.conics[g]
    dx = m[0] - px
    dy = m[1] - py
    sigma = 0.5 * (con[0] * dx * dx + con[2] * dy * dy) + con[1] * dx * dy
    vis = wp.exp(-sigma)
    alpha = wp.min(ALPHA_MAX, data.opacities[g] * vis)
    used = sigma >= 0.0 and alpha >= ALPHA_MIN
    return alpha, vis, dx, dy, used


@wp.kernel
def rasterize_pixels(
    data: RasterData,
    rgb: wp.array2d(dtype=wp.vec3),
    depth: wp.array2d(dtype=float),
    t_final: wp.array2d(dtype=float),
    last: wp.array2d(dtype=wp.int32),
):
    """Composite colour, depth and transmittance of every pixel.

    Launch dim: tiles * 256. Inputs: data. Outputs [H, W]: rgb vec3 (with
    background), depth (sum w z), t_final (final transmittance), last int32 (one past the
    sorted index of the last composited Gaussian; the tile start when none).
    """
    tile, row, col = thread_pixel(data, wp.tid())
    if row >= data.height or col >= data.width:
        return
    px = float(col) + 0.5
    py = float(row) + 0.5
    start = data.ranges[tile, 0]
    end = data.ranges[tile, 1]
    trans = float(1.0)
    c = wp.vec3(0.0)
    d = float(0.0)
    stop = start
    for k in range(start, end):
        g = data.gaussian_ids[k]
        alpha, vis, dx, dy, used = gaussian_alpha(data, g, px, py)
        if used:
            next_t = trans * (1.0 - alpha)
            if next_t <= TRANSMITTANCE_MIN:
                break
            w = alpha * trans
            c += w * data.colors[g]
            d += w * data.depths[g]
            trans = next_t
            stop = k + 1
    rgb[row, col] = c + trans * data.background[0]
    depth[row, col] = d
    t_final[row, col] = trans
    last[row, col] = stop


@wp.kernel
def rasterize_features(
    data: RasterData,
    features: wp.array2d(dtype=FeatureChunk),
    last: wp.array2d(dtype=wp.int32),
    out: wp.array3d(dtype=FeatureChunk),
):
    """Composite FEATURE_CHUNK feature channels per thread over the pixel's composited list.

    Launch dim: (tiles * 256, C) with C = F / FEATURE_CHUNK. Inputs: data, features [N, C]
    FeatureChunk (the [N, F] float tensor viewed in chunks), last [H, W] from
    rasterize_pixels. Output: out [H, W, C] FeatureChunk (the [H, W, F] image).
    """
    tid, chunk = wp.tid()
    tile, row, col = thread_pixel(data, tid)
    if row >= data.height or col >= data.width:
        return
    px = float(col) + 0.5
    py = float(row) + 0.5
    start = data.ranges[tile, 0]
    stop = last[row, col]
    trans = float(1.0)
    acc = FeatureChunk()
    for k in range(start, stop):
        g = data.gaussian_ids[k]
        alpha, vis, dx, dy, used = gaussian_alpha(data, g, px, py)
        if used:
            acc += (alpha * trans) * features[g, chunk]
            trans = trans * (1.0 - alpha)
    out[row, col, chunk] = acc
