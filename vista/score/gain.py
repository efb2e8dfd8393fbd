"""VISTA-Score: the view-diversity gain and semantic gain of candidate cameras (paper Sec. IV-C),
evaluated by traversal of a VoxelMap, and the discounted score of trajectories.

    images = render_gains(vmap, cams)                 # GainImages: gain / semantic / depth / colour / class
    g_i, g_s = image_gains(vmap, cams)                # [B] means G_I, G_S, no images
    scores = trajectory_scores(vmap, cams, waypoints=P, c=c, gamma=0.9)   # cams: T * P, trajectory-major

Every candidate ray stops at the first occupied or unobserved voxel (vista.map traversal) and
gains g = (min_v(-d_v . d) + 1) / 2 over the voxel's stored directions d_v (1 with none, so every
unobserved voxel gains 1; 0 where the ray stops nowhere: it left the grid or passed `far`).
G_I and G_S are the means over a camera's rays of the pixel gain and of the relevance of the
voxel each ray stops in; the trajectory score is G = sum_k gamma^(P-k) (c G_I(x_k) + G_S(x_k)),
k = 1..P (the last waypoint has weight 1), exactly the paper's eq. (5). All B cameras (T * P for
trajectories) are cast in one launch; sums run in a fixed order, so a camera's value does not
depend on the batch it was scored in. `pending=` (a `vista.score.PendingViews`) gives the
batch-aware gain of a selection round; None is the paper's gain.

Rendered images: depth is the ray distance (not z) from the camera centre to where the ray enters
the voxel it stopped in (0 when it starts inside it, or stopped nowhere); colour is the mean
colour of an occupied voxel hit; class is 0 unobserved, 2 occupied, -1 nowhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import warp as wp

from vista_kernels import score as ks
from vista import device as vista_device
from vista.cameras import Cameras
from vista.map.voxel_map import VoxelMap

# Rays summed per thread in `image_gains`: depends only on the image size, never on the batch.
_RAYS_PER_LANE = 32


@dataclass
class GainImages:
    """Images rendered from B candidate cameras (rows = ceil(height / stride), cols likewise).

    Attributes:
        gain: [B, rows, cols] VISTA pixel gain in [0, 1].
        semantic: [B, rows, cols] relevance of the voxel each ray stopped in (0 elsewhere).
        depth: [B, rows, cols] ray distance (m) to the entry of that voxel; 0 where it stopped nowhere.
        color: [B, rows, cols, 3] mean colour of the occupied voxel hit (0 elsewhere).
        classes: [B, rows, cols] int8 class of that voxel (0 unobserved, 2 occupied), -1 nowhere.
    """

    gain: torch.Tensor
    semantic: torch.Tensor
    depth: torch.Tensor
    color: torch.Tensor
    classes: torch.Tensor


def _check_map(voxel_map) -> VoxelMap:
    if not isinstance(voxel_map, VoxelMap):
        raise ValueError(f"voxel_map: expected a vista.map.VoxelMap, got {type(voxel_map).__name__}")
    return voxel_map


def _pending_directions(voxel_map: VoxelMap, pending) -> ks.PendingDirections:
    """The kernels' view of `pending` (None: no pending directions, the paper's gain)."""
    out = ks.PendingDirections()
    if pending is None:
        device = voxel_map.device
        slots = torch.zeros(0, dtype=torch.int32, device=device)
        masks = torch.zeros(0, voxel_map.direction_words, dtype=torch.int32, device=device)
    else:
        from vista.score.pending import PendingViews

        if not isinstance(pending, PendingViews):
            raise ValueError(f"pending: expected a vista.score.PendingViews or None, got {type(pending).__name__}")
        slots, masks = pending.buffers(voxel_map)
    out.slots = wp.from_torch(slots)
    out.masks = wp.from_torch(masks)
    return out


def render_gains(voxel_map: VoxelMap, cameras: Cameras, *, far=None, pixel_stride: int = 1,
                 pending=None) -> GainImages:
    """Gain, semantic, depth, colour and class images of B cameras in one launch.

    Args:
        voxel_map: the VoxelMap to render from.
        cameras: the B candidate cameras; images are [B, ceil(height / stride), ceil(width / stride)].
        far: draw distance (m; None: to the grid boundary); pixel_stride: rays through every
            stride-th pixel row and column.
        pending: a PendingViews of this map (batch-aware gain), or None (the paper's gain).
    """
    vmap = _check_map(voxel_map)
    rays = vmap.camera_rays(cameras, far=far, pixel_stride=pixel_stride)
    device = vmap.device
    shape = (len(cameras), rays.rows, rays.cols)
    out = GainImages(
        gain=torch.empty(shape, device=device),
        semantic=torch.empty(shape, device=device),
        depth=torch.empty(shape, device=device),
        color=torch.empty(shape + (3,), device=device),
        classes=torch.empty(shape, dtype=torch.int8, device=device),
    )
    images = ks.RenderImages()
    images.gain = wp.from_torch(out.gain.view(-1))
    images.semantic = wp.from_torch(out.semantic.view(-1))
    images.depth = wp.from_torch(out.depth.view(-1))
    images.color = wp.from_torch(out.color.view(-1, 3), dtype=wp.vec3)
    images.hit_class = wp.from_torch(out.classes.view(-1), dtype=wp.int8)
    pending_view = _pending_directions(vmap, pending)
    with vista_device.torch_stream(device):
        wp.launch(ks.render_rays, dim=int(np.prod(shape)), inputs=[vmap.kernel_grid(), pending_view, rays],
                  outputs=[images], device=device)
    return out


def _gain_partials(vmap: VoxelMap, cameras: Cameras, far, pixel_stride: int, pending):
    """Launch the per-camera partial sums of (gain, relevance) that `image_gains` and
    `trajectory_scores` reduce: (partial wp.array [B * lanes] of vec2, lanes, rays per camera)."""
    rays = vmap.camera_rays(cameras, far=far, pixel_stride=pixel_stride)
    per_camera = rays.rows * rays.cols
    lanes = -(-per_camera // _RAYS_PER_LANE)
    sums = torch.empty(len(cameras) * lanes, 2, device=vmap.device)
    partial = wp.from_torch(sums, dtype=wp.vec2)
    pending_view = _pending_directions(vmap, pending)
    with vista_device.torch_stream(vmap.device):
        wp.launch(ks.accumulate_camera_gains, dim=len(cameras) * lanes,
                  inputs=[vmap.kernel_grid(), pending_view, rays, lanes], outputs=[partial], device=vmap.device)
    return partial, lanes, per_camera


def image_gains(voxel_map: VoxelMap, cameras: Cameras, *, far=None, pixel_stride: int = 1,
                pending=None) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean pixel gain G_I [B] and mean relevance G_S [B] of B cameras, without images.

    Args: as `render_gains`. Returns torch tensors on the map's device.
    """
    vmap = _check_map(voxel_map)
    partial, lanes, per_camera = _gain_partials(vmap, cameras, far, pixel_stride, pending)
    b = len(cameras)
    gains = torch.empty(b, device=vmap.device)
    semantics = torch.empty(b, device=vmap.device)
    with vista_device.torch_stream(vmap.device):
        wp.launch(ks.reduce_camera_gains, dim=b, inputs=[partial, lanes, per_camera],
                  outputs=[wp.from_torch(gains), wp.from_torch(semantics)], device=vmap.device)
    return gains, semantics


def trajectory_scores(voxel_map: VoxelMap, cameras: Cameras, waypoints: int, *, c: float = 1.0, gamma: float = 0.9,
                      far=None, pixel_stride: int = 1, return_gains: bool = False):
    """VISTA score of T candidate trajectories of P = `waypoints` cameras each.

    Args:
        voxel_map: the VoxelMap to render from.
        cameras: T * P cameras, trajectory-major (camera t * P + k - 1 is waypoint k of trajectory t),
            e.g. `Cameras(K, pose6_to_c2w(poses).reshape(-1, 4, 4), W, H)` for poses [T, P, 6].
        waypoints: P > 0.
        c: weight of the geometric gain; gamma: discount (waypoint k weighs gamma^(P-k)).
        far: draw distance (m); pixel_stride: rays through every stride-th pixel.
        return_gains: also return the per-waypoint G_I and G_S.
    Returns:
        scores [T] (torch, on the map's device), or (scores [T], G_I [T, P], G_S [T, P]).
    """
    vmap = _check_map(voxel_map)
    if not np.isfinite(c):
        raise ValueError(f"c: expected a finite weight, got {c!r}")
    if not (np.isfinite(gamma) and gamma >= 0):
        raise ValueError(f"gamma: expected a finite discount >= 0, got {gamma!r}")
    if isinstance(waypoints, bool) or not isinstance(waypoints, (int, np.integer)) or waypoints <= 0:
        raise ValueError(f"waypoints: expected a positive int, got {waypoints!r}")
    p = int(waypoints)
    if not isinstance(cameras, Cameras):
        raise ValueError(f"cameras: expected a vista.cameras.Cameras, got {type(cameras).__name__}")
    if len(cameras) == 0 or len(cameras) % p:
        raise ValueError(f"cameras: expected T * {p} cameras (T >= 1 trajectories of {p} waypoints), "
                         f"got {len(cameras)}")
    t = len(cameras) // p
    partial, lanes, per_camera = _gain_partials(vmap, cameras, far, pixel_stride, None)
    device = vmap.device
    scores = torch.empty(t, device=device)
    gains = torch.empty(t * p, device=device)
    semantics = torch.empty(t * p, device=device)
    with vista_device.torch_stream(device):
        wp.launch(ks.score_trajectories, dim=t, inputs=[partial, lanes, per_camera, p, float(c), float(gamma)],
                  outputs=[wp.from_torch(scores), wp.from_torch(gains), wp.from_torch(semantics)], device=device)
    if return_gains:
        return scores, gains.view(t, p), semantics.view(t, p)
    return scores
