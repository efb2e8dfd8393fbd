"""Top-down kernels for VISTA-Plan: flattening a z band of the voxel grid, and frontier cells.

Layout: 3D arrays are [nx, ny, nz] (VoxelMap's grid), 2D arrays [nx, ny]; column (i, j) holds the
voxels (i, j, k) of the band k0 <= k < k1. Classes: 0 unobserved, 1 free, 2 occupied (as
vista_kernels/voxel.py).

Column class (the paper's priority): occupied if any band voxel is occupied, else unobserved if
any band voxel is unobserved, else free. Two rules clear unobserved voxels first (the column is
then "cleared"): a known-free column (the robot's body was there) counts all of them as free,
and the blind cones of the camera standing at (bx, by) at height h count as free the unobserved
voxels whose centre lies below z = h - d * down or above z = h + d * up (d: horizontal distance
of the column's centre; down / up: tangents of the camera's lowest ray below and highest ray
above the horizontal, a cone is off when its tangent is <= 0), which no heading of that camera
can see. Traversability (bit 1: pessimistic, bit 2: optimistic) inflates the obstacles by the robot
radius r: a column is blocked by every column whose square's nearest point lies within r of the
column's centre, i.e. (max(|di| - 1/2, 0)^2 + max(|dj| - 1/2, 0)^2) * s^2 <= r^2 in cell offsets
(di, dj). Pessimistic: blocked by occupied and unobserved columns and by the outside of the grid.
Optimistic: blocked by occupied columns only. Each thread recomputes its neighbours' classes
from the 3D grid, so flattening is a single launch.
"""

import warp as wp

# Nothing here is differentiated: skip generating adjoints.
wp.set_module_options({"enable_backward": False})

CLASS_UNOBSERVED = wp.constant(0)
CLASS_FREE = wp.constant(1)
CLASS_OCCUPIED = wp.constant(2)
TRAVERSABLE = wp.constant(1)
TRAVERSABLE_OPTIMISTIC = wp.constant(2)
CLEARED = wp.constant(4)


@wp.struct
class ColumnBand:
    """The voxel band a flattening reads.

    classes: [nx, ny, nz] int8 voxel classes; relevance: [nx, ny, nz] float32 (0 off occupied
    voxels); known_free: [nx, ny] int8, 1 where unobserved band voxels count as free;
    k0, k1: band voxel range [k0, k1); radius_cells: robot radius / cell size; reach: ceil of the
    largest cell offset that can block (radius_cells + 1/2); lower / voxel_size: the grid's
    corner and cell size (metres); blind_xy, blind_height, blind_down, blind_up: the blind
    cones (a tangent <= 0: no cone).
    """

    classes: wp.array3d(dtype=wp.int8)
    relevance: wp.array3d(dtype=wp.float32)
    known_free: wp.array2d(dtype=wp.int8)
    k0: int
    k1: int
    radius_cells: float
    reach: int
    lower: wp.vec3
    voxel_size: float
    blind_xy: wp.vec2
    blind_height: float
    blind_down: float
    blind_up: float


@wp.func
def column_class(band: ColumnBand, i: int, j: int) -> wp.vec2i:
    """(class, cleared) of column (i, j): class by priority occupied > unobserved > free after
    the clearing rules; cleared = 1 when a rule turned unobserved voxels of a free column free."""
    s = band.voxel_size
    cx = band.lower[0] + (float(i) + 0.5) * s - band.blind_xy[0]
    cy = band.lower[1] + (float(j) + 0.5) * s - band.blind_xy[1]
    d = wp.sqrt(cx * cx + cy * cy)
    visible_from = band.blind_height - d * band.blind_down
    visible_to = band.blind_height + d * band.blind_up
    occupied = int(0)
    unobserved = int(0)
    cleared = int(0)
    for k in range(band.k0, band.k1):
        c = int(band.classes[i, j, k])
        if c == CLASS_OCCUPIED:
            occupied = 1
        elif c == CLASS_UNOBSERVED:
            z = band.lower[2] + (float(k) + 0.5) * s
            if (band.blind_down > 0.0 and z < visible_from) or (band.blind_up > 0.0 and z > visible_to):
                cleared = 1
            else:
                unobserved = 1
    result = CLASS_FREE
    if occupied == 1:
        result = CLASS_OCCUPIED
        cleared = 0
    elif unobserved == 1:
        if band.known_free[i, j] == wp.int8(0):
            result = CLASS_UNOBSERVED
            cleared = 0
        else:
            cleared = 1
    return wp.vec2i(result, cleared)


@wp.kernel
def flatten_columns(
    band: ColumnBand,
    top_classes: wp.array2d(dtype=wp.int8),
    semantic: wp.array2d(dtype=wp.float32),
    traversable: wp.array2d(dtype=wp.int8),
):
    """Class, summed relevance and traversability flags of every column of the band.

    Launch dim: (nx, ny). top_classes (out): [nx, ny] int8; semantic (out): [nx, ny] sum of
    relevance over the band; traversable (out): [nx, ny] int8 bit flags TRAVERSABLE |
    TRAVERSABLE_OPTIMISTIC (see the module docstring).
    """
    i, j = wp.tid()
    nx = band.classes.shape[0]
    ny = band.classes.shape[1]
    total = float(0.0)
    for k in range(band.k0, band.k1):
        total += band.relevance[i, j, k]
    own_flags = column_class(band, i, j)
    own = own_flags[0]
    top_classes[i, j] = wp.int8(own)
    semantic[i, j] = total
    pessimistic = int(0)
    optimistic = int(0)
    if own != CLASS_OCCUPIED:
        optimistic = int(1)
        if own == CLASS_FREE:
            pessimistic = int(1)
        r2 = band.radius_cells * band.radius_cells
        for di in range(-band.reach, band.reach + 1):
            ex = wp.max(float(wp.abs(di)) - 0.5, 0.0)
            for dj in range(-band.reach, band.reach + 1):
                ey = wp.max(float(wp.abs(dj)) - 0.5, 0.0)
                if optimistic == 1 and ex * ex + ey * ey <= r2:
                    ni = i + di
                    nj = j + dj
                    if ni < 0 or nj < 0 or ni >= nx or nj >= ny:
                        pessimistic = int(0)
                    else:
                        c = column_class(band, ni, nj)[0]
                        if c == CLASS_OCCUPIED:
                            optimistic = int(0)
                            pessimistic = int(0)
                        elif c == CLASS_UNOBSERVED:
                            pessimistic = int(0)
    traversable[i, j] = wp.int8(pessimistic * TRAVERSABLE + optimistic * TRAVERSABLE_OPTIMISTIC + own_flags[1] * CLEARED)


@wp.kernel
def find_frontiers(top_classes: wp.array2d(dtype=wp.int8), frontier: wp.array2d(dtype=wp.int8)):
    """Frontier flag of every cell: free with an unobserved 4-neighbour (outside the grid counts
    as unobserved: a rolling grid does not know what lies beyond it).

    Launch dim: (nx, ny). top_classes: [nx, ny] int8; frontier (out): [nx, ny] int8 0 / 1.
    """
    i, j = wp.tid()
    nx = top_classes.shape[0]
    ny = top_classes.shape[1]
    flag = int(0)
    if int(top_classes[i, j]) == CLASS_FREE:
        if i == 0 or i == nx - 1 or j == 0 or j == ny - 1:
            flag = 1
        else:
            if int(top_classes[i - 1, j]) == CLASS_UNOBSERVED or int(top_classes[i + 1, j]) == CLASS_UNOBSERVED:
                flag = 1
            if int(top_classes[i, j - 1]) == CLASS_UNOBSERVED or int(top_classes[i, j + 1]) == CLASS_UNOBSERVED:
                flag = 1
    frontier[i, j] = wp.int8(flag)
