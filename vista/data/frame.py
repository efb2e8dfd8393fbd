"""The posed frame: one RGB(-D) image with intrinsics and an OpenCV camera-to-world pose."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from vista.checks import as_tensor, check_shape


@dataclass
class PosedFrame:
    """One posed image, stored as CPU torch tensors (consumers move them to their device).

    Attributes:
        rgb: [H, W, 3] float32 in [0, 1].
        K: [3, 3] float32 pinhole intrinsics in pixels.
        c2w: [4, 4] float32 camera-to-world, OpenCV camera axes (x right, y down, z forward).
        depth: [H, W] float32 metric z-depth in metres, 0 where there is no measurement; or None.
        timestamp: seconds.
        labels: [H, W] int32 label ids (simulator captures), or None.
        name: an identifier (file stem or capture index) for logs and results.
    """

    rgb: torch.Tensor
    K: torch.Tensor
    c2w: torch.Tensor
    depth: torch.Tensor | None = None
    timestamp: float = 0.0
    labels: torch.Tensor | None = None
    name: str = ""

    def __post_init__(self) -> None:
        label = f"frame {self.name!r}" if self.name else "frame"
        self.rgb = as_tensor(self.rgb, f"{label}: rgb", (None, None, 3))
        height, width = self.rgb.shape[:2]
        if height == 0 or width == 0:
            raise ValueError(f"{label}: rgb: expected a non-empty image, got {list(self.rgb.shape)}")
        self.K = as_tensor(self.K, f"{label}: K", (3, 3))
        self.c2w = as_tensor(self.c2w, f"{label}: c2w", (4, 4))
        if self.depth is not None:
            self.depth = as_tensor(self.depth, f"{label}: depth", (height, width))
        if self.labels is not None:
            self.labels = as_tensor(self.labels, f"{label}: labels", (height, width), dtype=torch.int32)

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])

    @property
    def camera(self) -> "Cameras":
        """The frame's camera as a Cameras of one camera, on the host (what the splat renders)."""
        from vista.cameras import Cameras

        return Cameras(self.K, self.c2w, self.width, self.height)

    @property
    def w2c(self) -> torch.Tensor:
        """World-to-camera [4, 4] (the rigid inverse of c2w)."""
        from vista.geometry import invert_rigid

        return invert_rigid(self.c2w)


def check_same_size(frames: list[PosedFrame], name: str = "frames") -> tuple[int, int]:
    """Return the common (height, width) of `frames`, raising ValueError naming the odd one out."""
    if not frames:
        raise ValueError(f"{name}: expected at least one frame, got none")
    height, width = frames[0].height, frames[0].width
    for frame in frames[1:]:
        if (frame.height, frame.width) != (height, width):
            raise ValueError(
                f"{name}: inconsistent image sizes: {frames[0].name!r} is {height}x{width}, "
                f"{frame.name!r} is {frame.height}x{frame.width}"
            )
    return height, width


def stack_poses(frames: list[PosedFrame]) -> torch.Tensor:
    """c2w of every frame, [N, 4, 4]."""
    poses = torch.stack([frame.c2w for frame in frames]) if frames else torch.zeros(0, 4, 4)
    check_shape(poses, "poses", (None, 4, 4))
    return poses
