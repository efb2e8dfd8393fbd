"""Cameras: a batch of B pinhole cameras sharing one intrinsic matrix and image size.

The one way cameras travel between stages: the simulator's renderer, the VoxelMap, the scores
and the splat renderer all take a `Cameras`.

    cams = Cameras(intrinsics_from_fov(70.0, 64, 48), c2w, 64, 48)   # c2w [B, 4, 4] (or [4, 4])
    views = scene.renderer().render(cams)                            # vista.sim
    gains, semantics = image_gains(vmap, cams[:8])                   # vista.score
    out = model.render(cams[0])                                      # vista.splat (one camera)

Frames: OpenCV camera axes (x right, y down, z forward), c2w maps camera to world; K is in
pixels for a width x height image, pixel (i, j) sampled at its centre (j + 0.5, i + 0.5).
The constructor checks shapes, finiteness, positive focal lengths and sizes (one host read of K;
c2w is checked where it lies, which on a GPU is one sync); `check_rigid` checks that every
rotation is orthonormal, for the consumers whose kernels assume it (the VoxelMap's traversal;
the splat renderer checks its one camera's rotation on the host copy it reads anyway).
Indexing (`cams[3]`, `cams[2:5]`, `cams[index_tensor]`) keeps the batch dimension; indexing and
`to` pass checked values on without checking them again, so they cost no host sync (a training
loop builds its cameras once, on the host, and moves or slices them per step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from vista.checks import as_tensor


def _size(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name}: expected a positive int, got {value!r}")
    return int(value)


@dataclass(frozen=True, eq=False)
class Cameras:
    """B pinhole cameras with shared intrinsics and image size.

    Args:
        K: [3, 3] intrinsics in pixels (fx = K[0, 0] > 0, fy = K[1, 1] > 0).
        c2w: [B, 4, 4] OpenCV camera-to-world (B may be 0), or [4, 4] for one camera.
        width, height: image size in pixels (positive ints).

    Attributes:
        K: [3, 3] float32 on the device it came on; c2w: [B, 4, 4] float32 on its device.
    """

    K: torch.Tensor
    c2w: torch.Tensor
    width: int
    height: int

    def __post_init__(self) -> None:
        K = self.K
        device = K.device if isinstance(K, torch.Tensor) else "cpu"
        K = as_tensor(K, "K", (3, 3), device=device)
        fx, fy = float(K[0, 0]), float(K[1, 1])
        if not (fx > 0 and fy > 0):
            raise ValueError(f"K: expected positive focal lengths, got fx={fx} fy={fy}")
        c2w = self.c2w
        device = c2w.device if isinstance(c2w, torch.Tensor) else "cpu"
        c2w = as_tensor(c2w, "c2w", None, device=device)
        if c2w.ndim == 2:
            c2w = c2w[None]
        if c2w.ndim != 3 or tuple(c2w.shape[1:]) != (4, 4):
            raise ValueError(f"c2w: expected shape [B, 4, 4] or [4, 4], got {list(c2w.shape)}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "c2w", c2w)
        object.__setattr__(self, "width", _size(self.width, "width"))
        object.__setattr__(self, "height", _size(self.height, "height"))

    @classmethod
    def _checked(cls, K: torch.Tensor, c2w: torch.Tensor, width: int, height: int) -> "Cameras":
        """Cameras of values that already passed the constructor's checks (indexing, `to`): no
        check, so no host sync. K [3, 3] and c2w [B, 4, 4] float32 tensors."""
        cams = object.__new__(cls)
        for name, value in (("K", K), ("c2w", c2w.contiguous()), ("width", width), ("height", height)):
            object.__setattr__(cams, name, value)
        return cams

    def __len__(self) -> int:
        return int(self.c2w.shape[0])

    def __getitem__(self, index) -> "Cameras":
        """The cameras at `index` (an int, slice, list or index tensor), as a batch."""
        c2w = self.c2w[index]
        return Cameras._checked(self.K, c2w[None] if c2w.ndim == 2 else c2w, self.width, self.height)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.width, self.height

    @property
    def device(self) -> torch.device:
        return self.c2w.device

    @property
    def w2c(self) -> torch.Tensor:
        """[B, 4, 4] world-to-camera (the splat renderer's view matrices)."""
        from vista.geometry import invert_rigid

        return invert_rigid(self.c2w, check=False)  # c2w was checked: no host sync

    def to(self, device) -> "Cameras":
        """The same cameras with K and c2w on `device`."""
        return Cameras._checked(self.K.to(device), self.c2w.to(device), self.width, self.height)

    def with_poses(self, c2w) -> "Cameras":
        """Cameras of the same model (K, size) at the poses c2w [B', 4, 4]."""
        return Cameras(self.K, c2w, self.width, self.height)

    def same_model(self, other: "Cameras") -> bool:
        """Whether `other` has the same image size and intrinsics (bit for bit)."""
        return self.size == other.size and torch.equal(self.K.cpu(), other.K.cpu())

    def check_rigid(self, tolerance: float = 1e-3) -> None:
        """Raise ValueError unless every rotation part is orthonormal (max |R^T R - I| <= tolerance)."""
        if len(self) == 0:
            return
        rot = self.c2w[:, :3, :3]
        eye = torch.eye(3, device=rot.device).expand_as(rot)
        if float((rot.transpose(1, 2) @ rot - eye).abs().max()) > tolerance:
            raise ValueError("c2w: rotation parts must be orthonormal (rigid camera-to-world poses)")

    def __repr__(self) -> str:
        return f"Cameras(B={len(self)}, {self.width}x{self.height}, device={str(self.device)!r})"
