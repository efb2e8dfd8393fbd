"""Tile binning of projected Gaussians (not differentiable; vista_kernels/splat_tiles.py).

    bins = bin_tiles(means2d, radii, depths, counts, cam, device)  # TileBins

Every Gaussian emits one 64-bit key per tile it touches (tile id in the high bits, the float
depth's bits in the low 32: depth is never truncated to an integer); a radix sort orders them by
(tile, depth) and `ranges` gives each tile's slice of the sorted Gaussian ids.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import warp as wp

from vista import device as vista_device
from vista.splat.value_checks import check_report
from vista_kernels import splat_tiles

__all__ = ["TileBins", "bin_tiles"]

_stream = vista_device.torch_stream
_arr = vista_device.warp_view


@dataclass
class TileBins:
    """Sorted intersection list and per-tile ranges of one camera (not differentiable)."""

    gaussian_ids: torch.Tensor  # [max(M, 1)] int32, sorted by (tile, depth)
    ranges: torch.Tensor  # [tiles, 2] int32
    n_tiles: int
    count: int


def bin_tiles(means2d, radii, depths, counts, cam, device, pending_report=None) -> TileBins:
    """Sorted intersections; pending_report: a deferred value report, read back with the count."""
    n = means2d.shape[0]
    n_tiles = cam.tiles_x * cam.tiles_y
    offsets = torch.empty(n, dtype=torch.int32, device=device)
    with _stream(device):
        wp.utils.array_scan(_arr(counts), _arr(offsets), inclusive=True)
    # The one host sync: the intersection count sizes the sort buffers (with the value checks' report).
    if pending_report is None:
        count = int(offsets[-1].item())
    else:
        host = torch.cat([pending_report, offsets[-1:].view(torch.float32)]).cpu()
        check_report(host[:-1].double().numpy())
        count = int(host[-1:].view(torch.int32))
    ranges = torch.zeros(n_tiles, 2, dtype=torch.int32, device=device)
    if count == 0:
        return TileBins(torch.zeros(1, dtype=torch.int32, device=device), ranges, n_tiles, 0)
    keys = torch.empty(2 * count, dtype=torch.int64, device=device)
    ids = torch.empty(2 * count, dtype=torch.int32, device=device)
    keys_wp, ids_wp = _arr(keys), _arr(ids)
    with _stream(device):
        wp.launch(
            splat_tiles.emit_tile_keys,
            dim=n,
            inputs=[_arr(means2d, wp.vec2), _arr(radii), _arr(depths.view(torch.int32)), _arr(offsets), cam],
            outputs=[keys_wp, ids_wp],
            device=device,
        )
        # Only the tile bits above the 32 depth bits need sorting passes.
        wp.utils.radix_sort_pairs(keys_wp, ids_wp, count, end_bit=32 + max(1, (n_tiles - 1).bit_length()))
        wp.launch(
            splat_tiles.find_tile_ranges, dim=count, inputs=[keys_wp, count], outputs=[_arr(ranges)], device=device
        )
    return TileBins(ids[:count], ranges, n_tiles, count)
