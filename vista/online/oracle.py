"""The simulator's truth for the perception ladder (vista.online.mapper's oracle rungs): the
surfaces the robot's frames saw, and the label relevance of a VoxelMap.

    surfaces = CapturedSurfaces()
    surfaces.add(frame)                      # a PosedFrame with rendered depth and labels
    snapshot = surfaces.snapshot()           # MapSnapshot: every captured point, every frame's camera
    label_relevance(voxel_map, surfaces.points, surfaces.labels, target_label)

The truth is what the robot captured, not the whole scene: every valid depth pixel of every
frame, back-projected at its pixel centre (vista.splat.model.backproject_depth) with the
renderer's label and colour. One labelling rule serves both oracle rungs: a voxel is the target
when a captured point of the target's class lies in it (`VoxelMap.locate`, the voxel
`integrate_points` gives the point): relevance 1, else 0. "Any point", not the majority: a ladder
rail 3 cm thick fills a few pixels of a voxel whose other pixels see the wall behind it. An
occupied voxel that holds no captured point (a splat point off every seen surface) gets 0.
"""

from __future__ import annotations

import torch

from vista import device as vista_device
from vista.cameras import Cameras
from vista.checks import as_tensor
from vista.data.frame import PosedFrame
from vista.splat.model import backproject_depth
from vista.splat.snapshot import MapSnapshot

__all__ = ["CapturedSurfaces", "label_relevance"]


class CapturedSurfaces:
    """The back-projected depth, labels and colours of the frames the robot captured.

    Args:
        device: where the points live (the VoxelMap's device).

    Attributes (concatenated over the frames, in capture order):
        points: [M, 3] float32 world points, metres; labels: [M] int64 label ids;
        colors: [M, 3] float32 RGB in [0, 1]; c2w: [F, 4, 4] the frames' cameras.
    """

    def __init__(self, device=None):
        self.device = vista_device.resolve(device)
        self._points: list[torch.Tensor] = []
        self._labels: list[torch.Tensor] = []
        self._colors: list[torch.Tensor] = []
        self._c2w: list[torch.Tensor] = []  # [4, 4] each, on the host (the snapshot's cameras are checked there)
        self._K: torch.Tensor | None = None
        self._size: tuple[int, int] | None = None
        self._cat: tuple[torch.Tensor, ...] | None = None

    def __len__(self) -> int:
        return len(self._c2w)

    def add(self, frame: PosedFrame) -> int:
        """Back-project one frame (every pixel with depth > 0); returns the number of points."""
        if not isinstance(frame, PosedFrame):
            raise ValueError(f"frame: expected a vista.data PosedFrame, got {type(frame).__name__}")
        if frame.depth is None or frame.labels is None:
            raise ValueError(f"frame {frame.name!r}: the simulator's truth needs rendered depth and labels")
        if self._K is None:
            self._K, self._size = frame.K.clone(), (frame.width, frame.height)
        elif (frame.width, frame.height) != self._size or not torch.equal(frame.K, self._K):
            raise ValueError(f"frame {frame.name!r}: expected the first frame's camera ({self._size[0]} x "
                             f"{self._size[1]}, the same K), got {frame.width} x {frame.height}")
        points, index = backproject_depth(frame.depth, frame.K, frame.c2w)
        self._points.append(points.to(self.device))
        self._labels.append(frame.labels.reshape(-1)[index].long().to(self.device))
        self._colors.append(frame.rgb.reshape(-1, 3)[index].to(self.device))
        self._c2w.append(frame.c2w)
        self._cat = None
        return int(points.shape[0])

    def _concatenated(self) -> tuple[torch.Tensor, ...]:
        if not self._c2w:
            raise ValueError("surfaces: no frame captured yet (add a frame first)")
        if self._cat is None:
            self._cat = (torch.cat(self._points), torch.cat(self._labels), torch.cat(self._colors),
                         torch.stack(self._c2w).to(self.device))
        return self._cat

    @property
    def points(self) -> torch.Tensor:
        return self._concatenated()[0]

    @property
    def labels(self) -> torch.Tensor:
        return self._concatenated()[1]

    @property
    def colors(self) -> torch.Tensor:
        return self._concatenated()[2]

    @property
    def c2w(self) -> torch.Tensor:
        return self._concatenated()[3]

    def snapshot(self) -> MapSnapshot:
        """The truth as a MapSnapshot: every captured point (opacity 1, the frame's colour, no
        features) and every frame's camera, so `VoxelMap.rebuild` makes the map of what was seen."""
        points, _, colors, _ = self._concatenated()
        cameras = Cameras(self._K, torch.stack(self._c2w), *self._size).to(self.device)  # no sync
        return MapSnapshot(means=points, colors=colors, opacities=torch.ones(points.shape[0], device=self.device),
                           features=None, cameras=cameras)


def label_relevance(voxel_map, points, labels, target_label: int) -> torch.Tensor:
    """Relevance 1 on the occupied voxels that hold a point labelled `target_label`, 0 on the
    others (module docstring), handed to `voxel_map.set_relevance`.

    Args:
        voxel_map: a vista.map VoxelMap.
        points: [M, 3] world points (CapturedSurfaces.points).
        labels: [M] their label ids.
        target_label: the target class's label id (the scene's LabelTable).

    Returns:
        [N] float32 0 / 1 in the order of `occupied_indices()`.
    """
    from vista.semantic.relevance import voxel_relevance_from_points

    if isinstance(target_label, bool) or not isinstance(target_label, int) or target_label < 0:
        raise ValueError(f"target_label: expected a label id (an int >= 0), got {target_label!r}")
    device = vista_device.resolve(voxel_map.device)
    points = as_tensor(points, "points", (None, 3), device=device)
    labels = as_tensor(labels, "labels", (points.shape[0],), device=device, dtype=torch.int64)
    fraction = voxel_relevance_from_points(voxel_map, points, (labels == target_label).float())
    values = (fraction > 0).float()
    voxel_map.set_relevance(values)
    return values
