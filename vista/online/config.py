"""Configuration of the online map, the one map config (configs/map/default.yaml starts from its
defaults): the rolling VoxelMap the mapper rebuilds at every update, and the perception rungs it
can run.

    config = to_config(MapConfig, cfg["map"], "map")    # vista.config: unknown keys raise, naming the key
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vista.checks import require_ints, require_positive

__all__ = ["PERCEPTIONS", "MapConfig", "check_perception"]

PERCEPTIONS = ("learned", "oracle_semantics", "oracle_map")
"""The perception ablation ladder (vista.online.mapper): the learned splat and field; the learned
splat with the simulator's labels as relevance; the simulator's depth and labels, no splat."""


def check_perception(value) -> str:
    """`value` if it names a rung of PERCEPTIONS, else ValueError naming `perception`."""
    if value not in PERCEPTIONS:
        raise ValueError(f"perception: expected one of {list(PERCEPTIONS)}, got {value!r}")
    return value


@dataclass(frozen=True)
class MapConfig:
    """VISTA-Map of every update: a grid of `extent` metres centred on the robot (x, y) whose
    z range is [z_low, z_low + extent_z] (z_low None: centred on the height handed to the
    update, for a bag whose world z is not the floor); splat points of opacity >= min_opacity;
    the training cameras' rays every `pixel_stride` pixels (at most `max_cameras` cameras, the
    paper's N), traversed up to `far` metres (None: to the grid's edge); `max_directions`
    direction bins per voxel (vista.map.VoxelMap). `observed_depth_tolerance`: the relevance the
    camera observed at a pixel (the stopping rule's evidence, vista.online.observations) is the
    mean over the pixels within one encoder patch of it whose depth lies within this fraction of
    its own, its surface (`surface_relevance`: a patch feature that bled across a depth edge, a
    jamb reading the sofa seen through the door, is averaged with the near surface's own
    patches; docs/explore.md); None: each pixel's own relevance."""

    voxel_size: float = 0.1
    extent: tuple[float, float, float] = (10.0, 10.0, 2.4)
    z_low: float | None = -0.1
    min_opacity: float = 0.3
    pixel_stride: int = 2
    max_cameras: int = 64
    far: float | None = 6.0
    max_directions: int = 486
    observed_depth_tolerance: float | None = 0.05

    def __post_init__(self) -> None:
        require_positive(self, "voxel_size")
        if len(self.extent) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0
                                            for v in self.extent):
            raise ValueError(f"extent: expected three positive sizes (x, y, z) in metres, got {self.extent!r}")
        if self.z_low is not None and (isinstance(self.z_low, bool) or not isinstance(self.z_low, (int, float))
                                       or not math.isfinite(self.z_low)):
            raise ValueError(f"z_low: expected a finite height in metres or null, got {self.z_low!r}")
        if isinstance(self.min_opacity, bool) or not isinstance(self.min_opacity, (int, float)) \
                or not 0 <= self.min_opacity < 1:
            raise ValueError(f"min_opacity: expected a value in [0, 1), got {self.min_opacity!r}")
        require_ints(self, 1, "pixel_stride", "max_cameras", "max_directions")
        if self.far is not None:
            require_positive(self, "far")
        if self.observed_depth_tolerance is not None:
            require_positive(self, "observed_depth_tolerance")
