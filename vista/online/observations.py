"""What the camera saw the query in, voxel by voxel: the stopping rule's direct evidence.

The semantic field interpolates and extrapolates its supervision; a place the robot saw little
of can score high for the query because the field spread the query's features there (the CPU
study's wrong detections, docs/explore.md). `ObservedRelevance` keeps, on the map's voxel
lattice, the query's relevance of the image features the camera itself recorded at every
pixel whose depth lands in the voxel, so a detection can be checked against what was observed
rather than against the field.

    observed = ObservedRelevance(lower, upper, voxel_size=0.1, origin=voxel_map.lower, device="cpu")
    observed.add(points, values, weights)          # per pixel: world point, relevance, 1 valid / 0 not
    sums, counts = observed.lookup(voxel_map.voxel_centers())   # per occupied voxel

The grid is dense over the box [lower, upper] (the semantic field's box: the field cannot learn
outside it either), on the lattice of cells `voxel_size` wide through `origin`, so the cells are
the VoxelMap's voxels however the rolling grid moves (it shifts by whole voxels). Points outside
the box add nothing; `outside` counts those of positive weight.

    values = surface_relevance(values, depth, radius=3, tolerance=0.05)   # [H, W] before `add`

`surface_relevance` is what the mapper records per pixel (vista.online.mapper): a dense encoder's
feature covers a patch, so at a depth edge the near layer's pixels carry what the far layer shows
(a door jamb with the sofa seen through the door reads "sofa", docs/explore.md). Each pixel's
value becomes the mean over the pixels within `radius` of it (a patch either side) whose depth
lies within `tolerance` (relative) of its own: its own surface, a depth-guided box filter (joint
bilateral with a hard range kernel). A feature that bled across the edge is then averaged with
the near surface's own patches; a thin object (a ladder rail one pixel wide, every pixel of it on
an edge) keeps its value, its surface's pixels all carrying it. No depth-edge mask: no pixel is
dropped.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from vista import device as vista_device
from vista.checks import as_tensor

__all__ = ["ObservedRelevance", "surface_relevance"]


class ObservedRelevance:
    """Sums and counts of observed per-pixel relevance on a voxel lattice (module docstring).

    Args:
        lower, upper: [3] metres, the box to keep (cells covering it, on the lattice).
        voxel_size: the lattice's cell side, metres.
        origin: [3] metres, a corner of one lattice cell (the VoxelMap's `lower`).
        device: where the sums live.
    """

    def __init__(self, lower, upper, *, voxel_size: float, origin, device: str):
        if isinstance(voxel_size, bool) or not isinstance(voxel_size, (int, float)) \
                or not math.isfinite(voxel_size) or voxel_size <= 0:
            raise ValueError(f"voxel_size: expected a positive number of metres, got {voxel_size!r}")
        lower = as_tensor(lower, "lower", (3,), dtype=torch.float64).numpy()
        upper = as_tensor(upper, "upper", (3,), dtype=torch.float64).numpy()
        origin = as_tensor(origin, "origin", (3,), dtype=torch.float64).numpy()
        if not (upper > lower).all():
            raise ValueError(f"lower, upper: expected upper > lower on every axis, got {lower.tolist()} and "
                             f"{upper.tolist()}")
        self.voxel_size = float(voxel_size)
        self.device = vista_device.resolve(device)
        self.lower = origin + np.floor((lower - origin) / self.voxel_size) * self.voxel_size
        self.dims = tuple(int(n) for n in np.ceil((upper - self.lower) / self.voxel_size - 1e-9).astype(np.int64))
        cells = int(np.prod(self.dims))
        self.sums = torch.zeros(cells, dtype=torch.float64, device=self.device)
        self.counts = torch.zeros(cells, dtype=torch.float64, device=self.device)
        self.outside = 0

    def _cells(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(flat cell index [M] int64, inside [M] bool) of world points [M, 3]."""
        lower = torch.as_tensor(self.lower, dtype=torch.float64, device=self.device)
        dims = torch.as_tensor(self.dims, dtype=torch.int64, device=self.device)
        index = torch.floor((points.double() - lower) / self.voxel_size).to(torch.int64)
        inside = ((index >= 0) & (index < dims)).all(dim=1)
        index = index.clamp(min=torch.zeros_like(dims), max=dims - 1)
        flat = (index[:, 0] * dims[1] + index[:, 1]) * dims[2] + index[:, 2]
        return flat, inside

    def add(self, points, values, weights=None) -> None:
        """Record observations: world points [M, 3], their relevance [M], weights [M] (None: 1
        each; 0 leaves a point out, e.g. an invalid depth)."""
        points = as_tensor(points, "points", (None, 3), device=self.device)
        values = as_tensor(values, "values", (points.shape[0],), device=self.device)
        weights = (torch.ones_like(values) if weights is None
                   else as_tensor(weights, "weights", (points.shape[0],), device=self.device))
        if bool((weights < 0).any()):
            raise ValueError("weights: expected non-negative weights")
        flat, inside = self._cells(points)
        self.outside += int(((weights > 0) & ~inside).sum())
        weights = weights.double() * inside
        self.sums.index_add_(0, flat, weights * values.double())
        self.counts.index_add_(0, flat, weights)

    def lookup(self, centers) -> tuple[torch.Tensor, torch.Tensor]:
        """(sums [N], counts [N]) float64 of the cells holding `centers` [N, 3] (voxel centres);
        0 and 0 outside the box."""
        centers = as_tensor(centers, "centers", (None, 3), device=self.device)
        flat, inside = self._cells(centers)
        zero = torch.zeros((), dtype=torch.float64, device=self.device)
        return torch.where(inside, self.sums[flat], zero), torch.where(inside, self.counts[flat], zero)


def surface_relevance(values, depth, *, radius: int, tolerance: float) -> torch.Tensor:
    """Per-pixel relevance averaged over the pixel's own surface (module docstring).

    Args:
        values: [H, W] per-pixel relevance.
        depth: [H, W] metres, 0 (or non-finite) = no depth: such pixels are nobody's neighbours
            and keep their own value.
        radius: pixels, the window's half side (0: `values` unchanged).
        tolerance: a neighbour q joins pixel p's mean when |z_q - z_p| <= tolerance * z_p.

    Returns:
        [H, W] float32 on values' device: mean of values[q] over the window's q on p's surface
        (p itself always among them). One tensor op per window offset, over all pixels at once.
    """
    device = values.device if isinstance(values, torch.Tensor) else "cpu"
    values = as_tensor(values, "values", (None, None), device=device)
    depth = as_tensor(depth, "depth", tuple(values.shape), device=device, finite=False)
    if isinstance(radius, bool) or not isinstance(radius, int) or radius < 0:
        raise ValueError(f"radius: expected an int >= 0 of pixels, got {radius!r}")
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not tolerance >= 0 \
            or not math.isfinite(tolerance):
        raise ValueError(f"tolerance: expected a finite relative depth tolerance >= 0, got {tolerance!r}")
    if radius == 0:
        return values.clone()
    height, width = values.shape
    valid = torch.isfinite(depth) & (depth > 0)
    z = torch.where(valid, depth, torch.zeros_like(depth))
    padded_z = torch.nn.functional.pad(z, (radius,) * 4)  # 0: no depth, never a neighbour
    padded_v = torch.nn.functional.pad(values, (radius,) * 4)
    sums = torch.zeros_like(values)
    counts = torch.zeros_like(values)
    limit = tolerance * z
    for dy in range(2 * radius + 1):  # window offsets, each over every pixel at once
        for dx in range(2 * radius + 1):
            zq = padded_z[dy:dy + height, dx:dx + width]
            same = (zq > 0) & ((zq - z).abs() <= limit) & valid
            sums += torch.where(same, padded_v[dy:dy + height, dx:dx + width], 0.0)
            counts += same
    return torch.where(valid, sums / counts.clamp(min=1), values)
