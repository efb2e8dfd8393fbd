"""Multi-resolution hash-grid encoding (Instant-NGP): forward and backward.

Layout shared with the torch twin in vista/semantic/hashgrid.py:

- Positions are normalised to the unit cube [0, 1]^3 by the caller; coordinates outside are
  clamped to the cube (and get zero gradient along the clamped axis).
- Level l has resolution R_l cells per axis, so R_l + 1 vertices per axis; the position scaled
  to vertex units is x * R_l, its cell origin floor(x * R_l) clamped to [0, R_l - 1], the
  trilinear weights the fractional part (so x = 1 lies on the last vertex, weight 1).
- Every level owns a contiguous block of rows [offset_l, offset_l + size_l) of one table
  [E, F] of F features per row. A level whose (R_l + 1)^3 vertices fit in the table size T is
  indexed densely (ix + (R_l + 1) * (iy + (R_l + 1) * iz)); finer levels hash the vertex with
  the Instant-NGP primes (1, 2654435761, 805459861), xor, modulo size_l (= T), in uint32
  arithmetic (wrapping products).
- The encoding of a point is the concatenation over levels: out[n, l * F + f].

Corner c of a cell uses bit 0 for x, bit 1 for y, bit 2 for z.
"""

import warp as wp

PRIME_Y = wp.constant(wp.uint32(2654435761))
PRIME_Z = wp.constant(wp.uint32(805459861))

vec8i = wp.types.vector(length=8, dtype=wp.int32)
vec8f = wp.types.vector(length=8, dtype=wp.float32)


@wp.struct
class HashGrid:
    """Per-level layout of the table (arrays of length L, int32)."""

    resolution: wp.array(dtype=wp.int32)  # R_l, cells per axis
    offset: wp.array(dtype=wp.int32)  # first table row of level l
    size: wp.array(dtype=wp.int32)  # rows of level l
    dense: wp.array(dtype=wp.int32)  # 1: dense indexing, 0: spatial hash
    features: int  # F, features per level


@wp.func
def vertex_index(ix: int, iy: int, iz: int, resolution: int, size: int, dense: int) -> int:
    """Row (within its level) of vertex (ix, iy, iz) of a level."""
    if dense != 0:
        stride = resolution + 1
        return ix + stride * (iy + stride * iz)
    h = wp.uint32(ix) ^ (wp.uint32(iy) * PRIME_Y) ^ (wp.uint32(iz) * PRIME_Z)
    return int(h % wp.uint32(size))


@wp.func
def cell_coordinate(x: float, resolution: int) -> wp.vec2:
    """(cell origin as float, fraction) of the unit coordinate x at a level.

    x is clamped to [0, 1]; a NaN reads as 0, so no input can index outside the table."""
    scaled = wp.where(x > 0.0, wp.min(x, 1.0), 0.0) * float(resolution)
    origin = wp.min(wp.floor(scaled), float(resolution - 1))
    return wp.vec2(origin, scaled - origin)


@wp.func
def cell_corners(grid: HashGrid, level: int, p: wp.vec3):
    """(table rows vec8i, trilinear weights vec8f, fractions vec3) of the 8 corners of the
    cell holding p at `level`."""
    resolution = grid.resolution[level]
    cx = cell_coordinate(p[0], resolution)
    cy = cell_coordinate(p[1], resolution)
    cz = cell_coordinate(p[2], resolution)
    ix = int(cx[0])
    iy = int(cy[0])
    iz = int(cz[0])
    fx = cx[1]
    fy = cy[1]
    fz = cz[1]
    size = grid.size[level]
    dense = grid.dense[level]
    offset = grid.offset[level]
    rows = vec8i()
    weights = vec8f()
    for c in range(8):
        bx = c & 1
        by = (c >> 1) & 1
        bz = (c >> 2) & 1
        rows[c] = offset + vertex_index(ix + bx, iy + by, iz + bz, resolution, size, dense)
        wx = wp.where(bx != 0, fx, 1.0 - fx)
        wy = wp.where(by != 0, fy, 1.0 - fy)
        wz = wp.where(bz != 0, fz, 1.0 - fz)
        weights[c] = wx * wy * wz
    return rows, weights, wp.vec3(fx, fy, fz)


@wp.func
def axis_derivative(x: float, resolution: int) -> float:
    """d(fraction)/dx at a level: R_l inside the cube, 0 where the coordinate is clamped."""
    return wp.where(x >= 0.0 and x <= 1.0, float(resolution), 0.0)


@wp.kernel
def encode_hashgrid(
    grid: HashGrid,
    positions: wp.array(dtype=wp.vec3),
    table: wp.array2d(dtype=wp.float32),
    encoded: wp.array2d(dtype=wp.float32),
):
    """Interpolate every level's features at every point.

    Launch: dim = (N, L).
    Inputs: positions [N] vec3 in the unit cube; table [E, F].
    Outputs: encoded [N, L * F] (every entry written).
    """
    n, level = wp.tid()
    p = positions[n]
    rows, weights, fractions = cell_corners(grid, level, p)
    base = level * grid.features
    for f in range(grid.features):
        acc = float(0.0)
        for c in range(8):
            acc += weights[c] * table[rows[c], f]
        encoded[n, base + f] = acc


@wp.kernel
def accumulate_hashgrid_table_grad(
    grid: HashGrid,
    positions: wp.array(dtype=wp.vec3),
    v_encoded: wp.array2d(dtype=wp.float32),
    v_table: wp.array2d(dtype=wp.float32),
):
    """Scatter the encoding's cotangent into the table rows it read (atomic adds).

    Launch: dim = (N, L).
    Inputs: positions [N] vec3 in the unit cube; v_encoded [N, L * F].
    Outputs: v_table [E, F], accumulated into (zero it first).
    """
    n, level = wp.tid()
    p = positions[n]
    rows, weights, fractions = cell_corners(grid, level, p)
    base = level * grid.features
    for f in range(grid.features):
        g = v_encoded[n, base + f]
        if g != 0.0:
            for c in range(8):
                wp.atomic_add(v_table, rows[c], f, weights[c] * g)


@wp.kernel
def accumulate_hashgrid_position_grad(
    grid: HashGrid,
    positions: wp.array(dtype=wp.vec3),
    table: wp.array2d(dtype=wp.float32),
    v_encoded: wp.array2d(dtype=wp.float32),
    v_positions: wp.array(dtype=wp.vec3),
):
    """Gradient of <v_encoded, encoded> with respect to the unit-cube positions.

    Launch: dim = (N, L); every level adds its share to its point (atomic adds).
    Inputs: positions [N] vec3; table [E, F]; v_encoded [N, L * F].
    Outputs: v_positions [N] vec3, accumulated into (zero it first).
    """
    n, level = wp.tid()
    p = positions[n]
    resolution = grid.resolution[level]
    rows, weights, fractions = cell_corners(grid, level, p)
    fx = fractions[0]
    fy = fractions[1]
    fz = fractions[2]
    dx = axis_derivative(p[0], resolution)
    dy = axis_derivative(p[1], resolution)
    dz = axis_derivative(p[2], resolution)
    base = level * grid.features
    grad = wp.vec3(0.0, 0.0, 0.0)
    for c in range(8):
        bx = (c & 1) != 0
        by = ((c >> 1) & 1) != 0
        bz = ((c >> 2) & 1) != 0
        wx = wp.where(bx, fx, 1.0 - fx)
        wy = wp.where(by, fy, 1.0 - fy)
        wz = wp.where(bz, fz, 1.0 - fz)
        sx = wp.where(bx, 1.0, -1.0)
        sy = wp.where(by, 1.0, -1.0)
        sz = wp.where(bz, 1.0, -1.0)
        dot = float(0.0)
        for f in range(grid.features):
            dot += v_encoded[n, base + f] * table[rows[c], f]
        grad += dot * wp.vec3(sx * dx * wy * wz, sy * dy * wx * wz, sz * dz * wx * wy)
    wp.atomic_add(v_positions, n, grad)
