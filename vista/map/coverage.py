"""How much of the test views' still-unobserved space a selection round's picks look at.

    cov = unobserved_coverage(vmap, test, picks)   # test, picks: vista.cameras.Cameras
    cov.unobserved_share, cov.covered_share, cov.to_dict()

A test pixel is *unobserved* when its ray, cast through the map of the training views as the
gain casts it, stops in an unobserved voxel (the first non-free voxel on the ray is unobserved).
It is *covered* by the picks when one of the picks' rays stops in that same voxel: the voxel is
where the pick's gain counted 1 and what the batch-aware gain marks as seen
(vista/score/pending.py). `covered_share` = covered / unobserved test pixels: how much of what
the test views still miss the round's picks look at first; a method whose picks all stare at
one hole covers little of it.

Decisions:
- Both sets of rays go through every `pixel_stride`-th pixel centre (default every pixel) and
  stop at `far` (default: the grid boundary), as the scorer's rays do.
- The map is the one the round selects from (training views only, before the picks train);
  what a pick's real depth would carve beyond that voxel is not counted.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

from vista.map.voxel_map import UNOBSERVED, VoxelMap


@dataclass
class UnobservedCoverage:
    """Pixel counts of one selection round (see the module docstring).

    Attributes:
        test_pixels: rays cast from all test views.
        unobserved_pixels: of those, rays that stop in an unobserved voxel.
        covered_pixels: of those, rays whose voxel is also where a pick's ray stops.
    """

    test_pixels: int
    unobserved_pixels: int
    covered_pixels: int

    @property
    def unobserved_share(self) -> float:
        """Share of the test pixels that end in unobserved voxels."""
        return self.unobserved_pixels / self.test_pixels if self.test_pixels else 0.0

    @property
    def covered_share(self) -> float | None:
        """Share of those unobserved test pixels that the picks cover; None when there are none."""
        return self.covered_pixels / self.unobserved_pixels if self.unobserved_pixels else None

    def to_dict(self) -> dict:
        return {**asdict(self), "unobserved_share": self.unobserved_share, "covered_share": self.covered_share}


def unobserved_coverage(vmap: VoxelMap, test, picks, *, far=None, pixel_stride: int = 1) -> UnobservedCoverage:
    """Coverage of the test views' unobserved pixels by the picks' first-hit voxels.

    Args:
        vmap: the map of the training views.
        test, picks: vista.cameras.Cameras (each its own camera model); picks may be empty (B = 0).
        far, pixel_stride: as `VoxelMap.first_hits`.
    """
    test_voxels, test_classes = vmap.first_hits(test, far=far, pixel_stride=pixel_stride)
    unobserved = test_classes == UNOBSERVED
    covered = 0
    if len(picks) > 0:
        pick_voxels, _ = vmap.first_hits(picks, far=far, pixel_stride=pixel_stride)
        reached = torch.zeros(vmap.num_voxels, dtype=torch.bool, device=vmap.device)
        reached[pick_voxels[pick_voxels >= 0]] = True
        covered = int(reached[test_voxels[unobserved]].sum())
    return UnobservedCoverage(int(test_voxels.numel()), int(unobserved.sum()), covered)
