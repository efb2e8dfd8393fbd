"""The top-down map of a VoxelMap (paper: FlattenVoxelGrid) and its frontiers.

    top = flatten(voxel_map, z_band=(0.2, 1.2), robot_radius=0.25, visited_xy=path_so_far)
    front = frontiers(top, min_cluster_size=3)
    top.classes, top.semantic, top.traversable, front.cluster_centroids

Both are Warp launches over the columns on the map's device (vista_kernels/plan.py); the
results come back to the host as numpy arrays for the graph search and clustering.

Decisions:
- The band holds the voxels whose centre lies in [z_low, z_high]; it must lie inside the grid's
  z range and hold at least one voxel, else ValueError naming z_band.
- Known free: a column with unobserved band voxels counts as free when its centre lies within
  the robot radius of a position in `visited_xy` (the robot's body was there, so nothing stands
  there in its height band), unless a band voxel is occupied. The robot's camera cannot see its
  own footprint, so without this the robot's own column is usually unobserved.
- Blind spot (`blind_spot`, a `BlindSpot`): a camera at height h whose lowest ray points
  `a` below and highest ray `b` above the horizontal cannot see, whatever its heading, the
  voxels below z = h - d tan(a) or above z = h + d tan(b) at horizontal distance d (the lower
  cone reaches a band from 0.2 m at 1.5 m for the default 64x48, 70 degree camera at 1 m; the
  upper one leaves a band up to 1.2 m at 0.4 m). Unobserved band voxels there count as free;
  voxels between the cones must have been observed free for the column to be free, so space
  hidden behind an obstacle stays unobserved. An obstacle that hides entirely in a cone
  and was never seen from farther away is missed; the simulator's collision check catches it.
  Columns changed by either rule are counted in `TopDownMap.known_free`.
- Traversability inflates by the distance from a cell's centre to the nearest point of an
  obstacle cell's square (exact for a disc robot at the centre against square cells).
- Frontier clusters are 8-connected (scipy.ndimage.label); clusters smaller than
  `min_cluster_size` cells are dropped from cells / xy / clusters and counted (the raw `mask`
  keeps them); kept clusters are numbered in C order of their first cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import warp as wp
from scipy import ndimage

from vista_kernels import plan as kp
from vista.checks import check_positive
from vista.device import torch_stream
from vista.map.voxel_map import VoxelMap
from vista.plan.types import Frontiers, TopDownMap, _finite_array

__all__ = ["BlindSpot", "band_voxels", "flatten", "footprint_mask", "frontiers"]


@dataclass(frozen=True)
class BlindSpot:
    """The cones under and over a robot's camera that it cannot see from where it stands.

    Attributes:
        xy: (x, y) of the camera, metres.
        height: camera height above the floor, metres.
        down: tangent of the lowest ray's angle below the horizontal (<= 0: no lower cone).
        up: tangent of the highest ray's angle above the horizontal (<= 0: no upper cone).
    """

    xy: tuple[float, float]
    height: float
    down: float
    up: float = 0.0

    @classmethod
    def of_camera(cls, xy, height: float, pitch: float, fov_deg: float, width: int, height_px: int) -> BlindSpot:
        """The blind cones of a pinhole camera (horizontal fov_deg, width x height_px pixels)
        pitched down by `pitch` radians at `height` metres above (x, y)."""
        f = 0.5 * width / math.tan(math.radians(fov_deg) / 2)
        half = math.atan(0.5 * height_px / f)
        xy = _finite_array(xy, "blind_spot.xy", (2,))

        def tangent(angle: float) -> float:  # beyond vertical the cone covers the whole column
            return math.tan(angle) if angle < math.pi / 2 - 1e-9 else 1e9

        return cls((float(xy[0]), float(xy[1])), float(height), tangent(half + pitch), tangent(half - pitch))

    def radius(self, z_low: float) -> float:
        """Horizontal distance at which the lower cone reaches z_low (0 without a lower cone)."""
        if self.down <= 0 or self.height <= z_low:
            return 0.0
        return (self.height - z_low) / self.down


def band_voxels(voxel_map: VoxelMap, z_band) -> tuple[int, int]:
    """Voxel range [k0, k1) of the band: voxels whose centre lies in [z_low, z_high]."""
    band = _finite_array(z_band, "z_band", (2,))
    z_low, z_high = float(band[0]), float(band[1])
    bottom, top = float(voxel_map.lower[2]), float(voxel_map.upper[2])
    if not z_low < z_high:
        raise ValueError(f"z_band: expected z_low < z_high, got {band.tolist()}")
    eps = 1e-9 * max(1.0, abs(bottom), abs(top))
    if z_low < bottom - eps or z_high > top + eps:
        raise ValueError(f"z_band: {band.tolist()} lies outside the grid's z range [{bottom:.4g}, {top:.4g}] m")
    s = voxel_map.voxel_size
    k0 = max(0, math.ceil((z_low - bottom) / s - 0.5 - 1e-9))
    k1 = min(voxel_map.dims[2], math.floor((z_high - bottom) / s - 0.5 + 1e-9) + 1)
    if k1 <= k0:
        raise ValueError(f"z_band: {band.tolist()} holds no voxel centre (voxel size {s} m, grid from z = {bottom:.4g})")
    return k0, k1


def footprint_mask(shape, lower, cell_size: float, xy, radius: float) -> np.ndarray:
    """[nx, ny] bool: cells whose centre lies within `radius` of any point of xy [N, 2]."""
    shape = np.asarray([int(n) for n in shape])
    mask = np.zeros(tuple(shape), dtype=bool)
    xy = _finite_array(xy, "visited_xy", (None, 2))
    if len(xy) == 0:
        return mask
    lower = np.asarray(lower, dtype=np.float64)
    # A long path revisits the same spots: points closer than 1 mm are one stamp (rows as
    # complex numbers: a 1-D unique, much cheaper than np.unique(axis=0)).
    x, y = np.unique(np.ascontiguousarray(np.round(xy, 3)).view(np.complex128)[:, 0]).view(np.float64).reshape(-1, 2).T
    reach = int(math.ceil(radius / cell_size)) + 1
    offsets = np.arange(-reach, reach + 1)
    # [N, S, S] cells around each point, one array per axis (reductions over a length-2 last
    # axis are slow in numpy).
    i = (np.floor((x - lower[0]) / cell_size).astype(np.int64)[:, None] + offsets)[:, :, None]
    j = (np.floor((y - lower[1]) / cell_size).astype(np.int64)[:, None] + offsets)[:, None, :]
    dx = lower[0] + (i + 0.5) * cell_size - x[:, None, None]
    dy = lower[1] + (j + 0.5) * cell_size - y[:, None, None]
    hit = np.sqrt(dx * dx + dy * dy) <= radius
    hit &= (i >= 0) & (i < shape[0]) & (j >= 0) & (j < shape[1])
    i, j = np.broadcast_arrays(i, j)
    mask[i[hit], j[hit]] = True
    return mask


def flatten(voxel_map: VoxelMap, z_band, robot_radius: float, *, visited_xy=None,
            blind_spot: BlindSpot | None = None) -> TopDownMap:
    """Flatten the voxel band into a TopDownMap (one Warp launch over the columns).

    Args:
        voxel_map: the VoxelMap (relevance as set on it; 0 off occupied voxels).
        z_band: (z_low, z_high) metres: the robot's height band, floor and ceiling left out.
        robot_radius: inflation radius of the traversability masks, metres.
        visited_xy: [N, 2] positions of the robot's body so far (known free, see module docstring).
        blind_spot: the blind cones of the robot's camera now (see module docstring), or None.
    """
    check_positive(robot_radius, "robot_radius")
    k0, k1 = band_voxels(voxel_map, z_band)
    device = voxel_map.device
    nx, ny, _ = voxel_map.dims
    s = voxel_map.voxel_size
    lower = np.asarray(voxel_map.lower[:2], dtype=np.float64)
    known = np.zeros((nx, ny), dtype=bool)
    if visited_xy is not None:
        known = footprint_mask((nx, ny), lower, s, visited_xy, robot_radius)
    classes = voxel_map.classes  # [nx, ny, nz] int8 on the device (a copy)
    relevance = voxel_map.relevance_grid().contiguous()
    known_t = torch.as_tensor(known.astype(np.int8), device=device)
    out_classes = torch.empty((nx, ny), dtype=torch.int8, device=device)
    out_semantic = torch.empty((nx, ny), dtype=torch.float32, device=device)
    out_flags = torch.empty((nx, ny), dtype=torch.int8, device=device)
    band = kp.ColumnBand()
    band.classes = wp.from_torch(classes, dtype=wp.int8)
    band.relevance = wp.from_torch(relevance, dtype=wp.float32)
    band.known_free = wp.from_torch(known_t, dtype=wp.int8)
    band.k0, band.k1 = int(k0), int(k1)
    band.radius_cells = float(robot_radius / s)
    band.reach = int(math.ceil(robot_radius / s + 0.5))
    band.lower = wp.vec3(*[float(v) for v in voxel_map.lower])
    band.voxel_size = float(s)
    if blind_spot is not None:
        if not all(math.isfinite(v) for v in (*blind_spot.xy, blind_spot.height, blind_spot.down, blind_spot.up)):
            raise ValueError(f"blind_spot: expected finite values, got {blind_spot!r}")
        band.blind_xy = wp.vec2(*blind_spot.xy)
        band.blind_height = float(blind_spot.height)
        band.blind_down = float(blind_spot.down)
        band.blind_up = float(blind_spot.up)
    else:
        band.blind_xy = wp.vec2(0.0, 0.0)
        band.blind_height = 0.0
        band.blind_down = 0.0
        band.blind_up = 0.0
    with torch_stream(device):
        wp.launch(kp.flatten_columns, dim=(nx, ny), inputs=[band],
                  outputs=[wp.from_torch(out_classes, dtype=wp.int8), wp.from_torch(out_semantic),
                           wp.from_torch(out_flags, dtype=wp.int8)], device=device)
    top_classes = out_classes.cpu().numpy()
    flags = out_flags.cpu().numpy()
    bottom = float(voxel_map.lower[2])
    return TopDownMap(
        classes=top_classes,
        semantic=out_semantic.cpu().numpy(),
        traversable=(flags & int(kp.TRAVERSABLE)) != 0,
        traversable_optimistic=(flags & int(kp.TRAVERSABLE_OPTIMISTIC)) != 0,
        lower=lower,
        cell_size=s,
        z_band=(bottom + k0 * s, bottom + k1 * s),
        robot_radius=float(robot_radius),
        known_free=int(((flags & int(kp.CLEARED)) != 0).sum()),
        device=device,
    )


def frontiers(top: TopDownMap, min_cluster_size: int = 1) -> Frontiers:
    """Frontier cells of a TopDownMap (a Warp launch over the cells) and their clusters.

    Args:
        top: the flattened map.
        min_cluster_size: clusters with fewer cells are dropped and counted.
    """
    if isinstance(min_cluster_size, bool) or not isinstance(min_cluster_size, (int, np.integer)) or min_cluster_size < 1:
        raise ValueError(f"min_cluster_size: expected an int >= 1, got {min_cluster_size!r}")
    device = top.device
    classes = torch.as_tensor(np.ascontiguousarray(top.classes, dtype=np.int8), device=device)
    flags = torch.empty(top.shape, dtype=torch.int8, device=device)
    with torch_stream(device):
        wp.launch(kp.find_frontiers, dim=top.shape, inputs=[wp.from_torch(classes, dtype=wp.int8)],
                  outputs=[wp.from_torch(flags, dtype=wp.int8)], device=device)
    mask = flags.cpu().numpy().astype(bool)
    labels, count = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels.ravel(), minlength=count + 1)[1:]
    keep = sizes >= int(min_cluster_size)
    new_index = np.full(count + 1, -1, dtype=np.int64)
    new_index[1:][keep] = np.arange(int(keep.sum()))
    cell_labels = new_index[labels]
    cells = np.argwhere(cell_labels >= 0)  # C order
    kept_labels = cell_labels[cells[:, 0], cells[:, 1]]
    xy = top.centres_of(cells)
    kept = int(keep.sum())
    kept_sizes = np.bincount(kept_labels, minlength=kept).astype(np.int64)
    centroids = np.zeros((kept, 2))
    if kept:
        centroids[:, 0] = np.bincount(kept_labels, weights=xy[:, 0], minlength=kept) / kept_sizes
        centroids[:, 1] = np.bincount(kept_labels, weights=xy[:, 1], minlength=kept) / kept_sizes
    return Frontiers(
        mask=mask,
        cells=cells.astype(np.int64),
        xy=xy,
        labels=kept_labels.astype(np.int64),
        cluster_sizes=kept_sizes,
        cluster_centroids=centroids,
        dropped_clusters=int((~keep).sum()),
        dropped_cells=int(sizes[~keep].sum()),
    )
