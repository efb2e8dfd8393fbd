"""Tile binning: one (tile, depth) key per Gaussian-tile intersection, and per-tile ranges.

Keys are int64 = (tile id << 32) | float32 depth bits. Depth is > 0 after near culling, so the
bit pattern read as a non-negative int32 orders exactly like the float; the depth is never
truncated. The caller sorts keys with wp.utils.radix_sort_pairs (stable, so equal depths keep
the Gaussian index order) and then finds each tile's range [start, end) in the sorted list.
"""

import warp as wp

from vista_kernels.splat_project import SplatCamera, tile_rect


@wp.kernel
def emit_tile_keys(
    means2d: wp.array(dtype=wp.vec2),
    radii: wp.array(dtype=wp.int32),
    depth_bits: wp.array(dtype=wp.int32),
    offsets: wp.array(dtype=wp.int32),
    cam: SplatCamera,
    keys: wp.array(dtype=wp.int64),
    gaussian_ids: wp.array(dtype=wp.int32),
):
    """Write the keys of every tile each Gaussian touches.

    Launch dim: N. Inputs: means2d [N] vec2, radii [N] int32 (0 = culled), depth_bits [N] int32
    (the float32 depths reinterpreted), offsets [N] int32 (inclusive prefix sum of the tile
    counts), cam. Outputs: keys [>= M] int64, gaussian_ids [>= M] int32, M = offsets[N - 1].
    """
    i = wp.tid()
    r = radii[i]
    if r <= 0:
        return
    m = means2d[i]
    x0, x1, y0, y1 = tile_rect(cam, m[0], m[1], float(r))
    count = (x1 - x0) * (y1 - y0)
    slot = offsets[i] - count
    low = wp.int64(depth_bits[i])
    for ty in range(y0, y1):
        for tx in range(x0, x1):
            tile = wp.int64(ty * cam.tiles_x + tx)
            keys[slot] = (tile << wp.int64(32)) | low
            gaussian_ids[slot] = i
            slot += 1


@wp.kernel
def find_tile_ranges(
    sorted_keys: wp.array(dtype=wp.int64),
    count: int,
    ranges: wp.array2d(dtype=wp.int32),
):
    """Range [start, end) of each tile in the sorted intersection list.

    Launch dim: M = count. Inputs: sorted_keys [>= M] int64. Output: ranges [tiles, 2] int32,
    zero-initialised by the caller (empty tiles stay [0, 0)). Each entry is written by exactly
    one thread (the one at a tile boundary), so no atomics are needed.
    """
    k = wp.tid()
    tile = wp.int32(sorted_keys[k] >> wp.int64(32))
    if k == 0:
        ranges[tile, 0] = 0
    else:
        prev = wp.int32(sorted_keys[k - 1] >> wp.int64(32))
        if prev != tile:
            ranges[prev, 1] = k
            ranges[tile, 0] = k
    if k == count - 1:
        ranges[tile, 1] = count
