"""PendingViews: the views picked so far in one selection round, for the batch-aware VISTA gain.

The paper's gain scores every candidate against the map of the training views alone, so the k
picks of one round can all look at the same unobserved hole (each of its rays gains exactly 1).
The batch-aware gain counts each pick as seen before the next candidate is scored: the voxel
where each of the pick's rays stops (the first occupied or unobserved voxel, the one the gain is
evaluated at) records the ray's direction bin, unobserved voxels included; a later candidate's
ray that stops in that voxel then gains (min over its stored and pending directions of
-d_v . d + 1) / 2, as if a training ray had ended there.

    pending = PendingViews(vmap)
    gains, _ = image_gains(vmap, candidates, pending=pending)  # = the paper's gain while empty
    pending.add(candidates[best])                              # then rescore

Decisions:
- The map itself is not changed (no carving, no direction registered in it): a pick's rays do
  not go past the voxel where the gain stops them, and nothing it adds outlives the round.
- Storage mirrors the map's: a slot per voxel with pending directions ([nx*ny*nz] int32 slot
  grid, [capacity, words] bit masks; capacity doubles when needed), bins as the map's, so the
  error bound of vista/map/directions.py holds for the pending directions too.
- A PendingViews belongs to one state of its map: any change of the map after it was made
  (`VoxelMap.version`) makes it stale, and using it is an error rather than a silent mismatch.
"""

from __future__ import annotations

import torch
import warp as wp

from vista_kernels import score as ks
from vista import device as vista_device
from vista.cameras import Cameras
from vista.map.voxel_map import VoxelMap


class PendingViews:
    """Direction bins of a selection round's picks, per voxel, on top of a VoxelMap.

    Args:
        vmap: the map the round scores against (its current state; see the module docstring).
        capacity: initial number of voxel slots (grows by doubling).

    Attributes:
        num_views: cameras added so far; num_voxels: voxels holding pending directions.
    """

    def __init__(self, vmap: VoxelMap, capacity: int = 1024):
        if not isinstance(vmap, VoxelMap):
            raise ValueError(f"vmap: expected a VoxelMap, got {type(vmap).__name__}")
        self.vmap = vmap
        self._version = vmap.version
        device = vmap.device
        self._slots = torch.full((vmap.num_voxels,), -1, dtype=torch.int32, device=device)
        self._voxels = torch.full((max(1, int(capacity)),), -1, dtype=torch.int64, device=device)
        self._masks = torch.zeros(max(1, int(capacity)), vmap.direction_words, dtype=torch.int32, device=device)
        self.num_voxels = 0
        self.num_views = 0

    def _check(self, vmap: VoxelMap) -> None:
        if vmap is not self.vmap:
            raise ValueError("pending: these PendingViews belong to another VoxelMap")
        if vmap.version != self._version:
            raise ValueError("pending: the VoxelMap changed after these PendingViews were made "
                             "(integrate / recenter / clear); start a new PendingViews")

    def buffers(self, vmap: VoxelMap) -> tuple[torch.Tensor, torch.Tensor]:
        """(slots [nx*ny*nz] int32, masks [capacity, words] int32) for the kernels of `vmap`."""
        self._check(vmap)
        return self._slots, self._masks

    def add(self, cameras: Cameras, *, far=None, pixel_stride: int = 1) -> int:
        """Count `cameras` as seen: each ray's direction bin goes to the voxel where it stops.

        Args: as `VoxelMap.integrate_cameras` (use the scorer's far and pixel_stride, so that the
        pick is counted through the rays it was scored with). Returns the number of voxels that
        got their first pending direction.
        """
        vmap = self.vmap
        self._check(vmap)
        voxels, _ = vmap.first_hits(cameras, far=far, pixel_stride=pixel_stride)
        rays = vmap.camera_rays(cameras, far=far, pixel_stride=pixel_stride)
        hit = voxels[voxels >= 0]
        new = torch.unique(hit[self._slots[hit] < 0])
        count = int(new.numel())
        if count:
            needed = self.num_voxels + count
            if needed > self._masks.shape[0]:
                self._grow(max(needed, 2 * self._masks.shape[0]))
            self._slots[new] = torch.arange(self.num_voxels, needed, dtype=torch.int32, device=vmap.device)
            self._voxels[self.num_voxels : needed] = new
            self.num_voxels = needed
        pending = ks.PendingDirections()
        pending.slots = wp.from_torch(self._slots)
        pending.masks = wp.from_torch(self._masks)
        with vista_device.torch_stream(vmap.device):
            wp.launch(ks.register_pending_directions, dim=len(cameras) * rays.rows * rays.cols,
                      inputs=[vmap.kernel_grid(), pending, rays], device=vmap.device)
        self.num_views += len(cameras)
        return count

    def _grow(self, capacity: int) -> None:
        masks = torch.zeros(capacity, self._masks.shape[1], dtype=torch.int32, device=self._masks.device)
        voxels = torch.full((capacity,), -1, dtype=torch.int64, device=self._voxels.device)
        masks[: self.num_voxels] = self._masks[: self.num_voxels]
        voxels[: self.num_voxels] = self._voxels[: self.num_voxels]
        self._masks, self._voxels = masks, voxels

    def voxels(self) -> torch.Tensor:
        """[num_voxels] int64 linear indices of the voxels holding pending directions."""
        return self._voxels[: self.num_voxels].clone()

    def direction_masks(self) -> torch.Tensor:
        """[num_voxels, max_directions] bool: the pending bins of each voxel (order of `voxels()`)."""
        bits = torch.arange(32, device=self._masks.device, dtype=torch.int32)
        flags = (self._masks[: self.num_voxels].unsqueeze(2) >> bits) & 1
        return flags.reshape(self.num_voxels, -1)[:, : self.vmap.max_directions].bool()
