"""Initial Gaussians: scales from nearest neighbours, points from depth images or a box.

    params = point_parameters(points, colors, sh_degree=3, opacity=0.1)  # {PARAM_NAMES: tensors}
    points, colors = depth_points(frames, stride=4, max_points=None, seed=0, device="cpu")
    points, colors = box_points(lower, upper, count, seed=0)

GaussianModel.from_points / from_depth / random_in_box are these plus the model's constructor.

- The initial scale from points is Inria's: the root mean square of the distances to the 3
  nearest neighbours, clamped to at least 1e-7 m, computed exactly (`knn_rms_distance`:
  `torch.cdist` in chunks on the points' device for small clouds, O(N * chunk) memory, never
  O(N^2); scipy's k-d tree for large ones).
- `depth_points` keeps every `stride`-th row and column of the valid depth pixels and then
  optionally draws `max_points` of them with the given seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from vista import device as vista_device
from vista.checks import as_tensor
from vista.splat.sh import rgb_to_sh

__all__ = ["backproject_depth", "box_points", "check_sh_degree", "depth_points", "knn_rms_distance",
           "point_parameters"]


def knn_rms_distance(
    points: torch.Tensor,
    k: int = 3,
    chunk_elements: int = 1 << 25,
    method: str = "auto",
) -> torch.Tensor:
    """Root mean square distance of each point to its `k` nearest other points (exact; Inria's
    initial scale sqrt(mean of the squared 3-NN distances)).

    Args:
        points: [N, 3].
        k: neighbours (fewer when N <= k; a single point gets distance 0).
        chunk_elements: "cdist": bound on the number of pairwise distances held at once.
        method: "cdist" (brute force on the points' device in chunks: O(N^2) work, O(N x chunk)
            memory), "kdtree" (scipy's cKDTree on the CPU: O(N log N)), or "auto": cdist up to
            20k points on the CPU / 200k on a GPU, the k-d tree above.

    Returns:
        [N] distances on the points' device.
    """
    if method not in ("auto", "cdist", "kdtree"):
        raise ValueError(f"method: expected 'auto', 'cdist' or 'kdtree', got {method!r}")
    count = points.shape[0]
    if count <= 1:
        return torch.zeros(count, device=points.device, dtype=points.dtype)
    k = min(k, count - 1)
    if method == "auto":
        limit = 200_000 if points.device.type == "cuda" else 20_000
        method = "cdist" if count <= limit else "kdtree"
    if method == "kdtree":
        from scipy.spatial import cKDTree

        array = points.detach().cpu().double().numpy()
        distances, _ = cKDTree(array).query(array, k=k + 1)
        # Column 0 is the point itself (or an exact duplicate: distance 0 either way).
        rms = np.sqrt((distances[:, 1:] ** 2).mean(axis=1))
        return torch.as_tensor(rms, dtype=points.dtype).to(points.device)
    chunk = max(1, chunk_elements // count)
    out = torch.empty(count, device=points.device, dtype=points.dtype)
    for start in range(0, count, chunk):
        block = points[start : start + chunk]
        # Direct differences: the matmul form loses small distances far from the origin.
        distances = torch.cdist(block, points, compute_mode="donot_use_mm_for_euclid_dist")
        # k + 1 smallest includes the point itself at distance 0.
        nearest = torch.topk(distances, k + 1, dim=1, largest=False).values[:, 1:]
        out[start : start + chunk] = torch.sqrt((nearest * nearest).mean(dim=1))
    return out


def backproject_depth(
    depth: torch.Tensor,
    K: torch.Tensor,
    c2w: torch.Tensor,
    mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """World points of the pixels where `mask` (default: depth > 0) holds.

    Pixel (i, j) is sampled at (j + 0.5, i + 0.5); depth is camera z (OpenCV).

    Args:
        depth: [H, W] metres. K: [3, 3]. c2w: [4, 4] OpenCV camera-to-world.
        mask: [H, W] bool, or None.

    Returns:
        (points [M, 3] world frame, pixel indices [M] into the flattened image, row-major).
    """
    height, width = depth.shape
    valid = depth > 0 if mask is None else (mask & (depth > 0))
    index = torch.nonzero(valid.reshape(-1), as_tuple=False)[:, 0]
    rows = torch.div(index, width, rounding_mode="floor").to(depth.dtype)
    cols = (index % width).to(depth.dtype)
    z = depth.reshape(-1)[index]
    x = (cols + 0.5 - K[0, 2]) / K[0, 0] * z
    y = (rows + 0.5 - K[1, 2]) / K[1, 1] * z
    cam = torch.stack([x, y, z], dim=-1)
    world = cam @ c2w[:3, :3].T + c2w[:3, 3]
    return world, index


def check_sh_degree(sh_degree: int) -> None:
    """ValueError unless sh_degree is 0, 1, 2 or 3."""
    if sh_degree not in (0, 1, 2, 3):
        raise ValueError(f"sh_degree: expected 0, 1, 2 or 3, got {sh_degree!r}")


def point_parameters(
    points,
    colors,
    *,
    sh_degree: int = 3,
    opacity: float = 0.1,
    scales=None,
    feature_dim: int = 0,
    device: str | None = None,
) -> dict[str, torch.Tensor | None]:
    """Parameters (GaussianModel's constructor arguments by name) of isotropic Gaussians at
    `points` [N, 3] with RGB `colors` [N, 3] in [0, 1].

    Scale: `scales` [N] (standard deviation, metres) when given, else the RMS distance to the 3
    nearest neighbours (Inria). Rotation identity, opacity `opacity`, higher SH bands zero,
    features zero.
    """
    check_sh_degree(sh_degree)
    if not (0.0 < opacity < 1.0):
        raise ValueError(f"opacity: expected a value in (0, 1), got {opacity!r}")
    dev = vista_device.resolve(device)
    points = as_tensor(points, "points", (None, 3), device=dev)
    count = points.shape[0]
    colors = as_tensor(colors, "colors", (count, 3), device=dev)
    if scales is None:
        sigma = knn_rms_distance(points)
    else:
        sigma = as_tensor(scales, "scales", (count,), device=dev)
        if count and not bool((sigma > 0).all()):
            raise ValueError("scales: expected positive standard deviations")
    sigma = torch.clamp(sigma, min=1e-7)
    quats = torch.zeros(count, 4, device=dev)
    quats[:, 0] = 1.0
    logit = math.log(opacity / (1.0 - opacity))
    return {
        "means": points,
        "quats": quats,
        "log_scales": torch.log(sigma)[:, None].repeat(1, 3),
        "opacity_logits": torch.full((count,), logit, device=dev),
        "sh0": rgb_to_sh(colors.clamp(0.0, 1.0))[:, None, :],
        "shN": torch.zeros(count, (sh_degree + 1) ** 2 - 1, 3, device=dev),
        "features": torch.zeros(count, feature_dim, device=dev) if feature_dim else None,
    }


def depth_points(
    frames: Sequence,
    *,
    stride: int = 4,
    max_points: int | None = None,
    seed: int | np.random.Generator = 0,
    device: str | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(points [M, 3], colours [M, 3]) of the valid depth pixels (every `stride`-th row and column)
    of RGB-D `frames` (PosedFrame list), back-projected, coloured by the frames' rgb.

    Raises ValueError when a frame has no depth or no pixel has valid depth.
    """
    if not frames:
        raise ValueError("frames: expected at least one RGB-D frame, got none")
    if stride < 1:
        raise ValueError(f"stride: expected a positive integer, got {stride}")
    dev = vista_device.resolve(device)
    all_points, all_colors = [], []
    for frame in frames:
        if frame.depth is None:
            raise ValueError(f"frames: frame {frame.name!r} has no depth; from_depth needs RGB-D frames")
        depth = frame.depth.to(dev)
        mask = torch.zeros_like(depth, dtype=torch.bool)
        mask[::stride, ::stride] = True
        points, index = backproject_depth(depth, frame.K.to(dev), frame.c2w.to(dev), mask)
        all_points.append(points)
        all_colors.append(frame.rgb.to(dev).reshape(-1, 3)[index])
    points = torch.cat(all_points)
    colors = torch.cat(all_colors)
    if points.shape[0] == 0:
        raise ValueError("frames: no pixel with valid depth (> 0) to back-project")
    if max_points is not None and points.shape[0] > max_points:
        generator = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        keep = torch.as_tensor(np.sort(generator.choice(points.shape[0], size=max_points, replace=False)), device=dev)
        points, colors = points[keep], colors[keep]
    return points, colors


def box_points(lower, upper, count: int, seed: int | np.random.Generator = 0) -> tuple[np.ndarray, np.ndarray]:
    """(points [count, 3], colours [count, 3]) float32, uniform in the box [lower, upper] (each [3]) and
    in [0, 1] (Inria's initialisation without SfM points)."""
    if count < 1:
        raise ValueError(f"count: expected a positive number of Gaussians, got {count}")
    lo = as_tensor(lower, "lower", (3,)).double().numpy()
    hi = as_tensor(upper, "upper", (3,)).double().numpy()
    if not (hi > lo).all():
        raise ValueError(f"upper: expected every coordinate above lower {lo.tolist()}, got {hi.tolist()}")
    generator = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    points = generator.uniform(lo, hi, size=(count, 3)).astype(np.float32)
    colors = generator.uniform(0.0, 1.0, size=(count, 3)).astype(np.float32)
    return points, colors
