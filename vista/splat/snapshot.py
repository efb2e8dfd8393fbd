"""What the online splat publishes to the voxel map: points plus a subset of training cameras."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import torch

from vista.cameras import Cameras
from vista.checks import check_shape


@dataclass
class MapSnapshot:
    """A frozen view of the splat, on the splat's device.

    Attributes:
        means: [M, 3] Gaussian centres, world frame, metres.
        colors: [M, 3] RGB in [0, 1] (SH DC term turned into colour).
        opacities: [M] in (0, 1).
        features: [M, l] per-point semantic embeddings (semantic field at the means) or None.
        cameras: up to N training cameras (the paper's subset): their shared K, OpenCV c2w
            [B, 4, 4] and training image size, as one Cameras.
    """

    means: torch.Tensor
    colors: torch.Tensor
    opacities: torch.Tensor
    features: torch.Tensor | None
    cameras: Cameras

    def __post_init__(self) -> None:
        count = self.means.shape[0]
        check_shape(self.means, "means", (None, 3))
        check_shape(self.colors, "colors", (count, 3))
        check_shape(self.opacities, "opacities", (count,))
        if self.features is not None:
            check_shape(self.features, "features", (count, None))
        if not isinstance(self.cameras, Cameras):
            raise ValueError(f"cameras: expected a vista.cameras.Cameras, got {type(self.cameras).__name__}")


class FeatureFieldTrainer(Protocol):
    """A semantic field trained jointly with the splat (see vista.semantic).

    The StreamingTrainer calls `step` once per splat step with the frames it trained on and the
    splat's rendered depth for each (detached), and `embed` when it publishes a MapSnapshot.
    """

    def step(self, frames: list, rendered_depths: list[torch.Tensor]) -> dict[str, float]: ...

    def embed(self, points: torch.Tensor) -> torch.Tensor: ...
