"""The rasterizer's inputs and outputs: validation and conversion, shared by the Warp renderer
(vista/splat/renderer.py) and its torch twin (vista/splat/reference.py).

    inp = prepare_inputs(means, quats, scales, opacities, colors, cams[i])  # SplatInputs (one camera)
    RenderOutput(rgb, depth, alpha, features, means2d, radii)                 # what both return

`prepare_inputs` converts every argument to a float32 contiguous tensor on one device and checks
shapes and values (vista/splat/value_checks.py: NaN / inf, ranges), raising a ValueError that
names the argument. The camera is a `vista.cameras.Cameras` of one camera (its constructor
checked K, c2w and the size); the kernels' view matrix is its rigid inverse, computed where c2w
lies, and its rotation is checked orthonormal on the host copy the kernels read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from vista import checks
from vista import device as vista_device
from vista.cameras import Cameras
from vista.geometry import invert_rigid
from vista.splat.sh import num_sh_bases
from vista.splat.value_checks import NUM_FLAGS, check_report, value_report_torch

__all__ = ["RenderOutput", "SplatInputs", "one_camera", "prepare_inputs", "view_matrix"]


@dataclass
class RenderOutput:
    """Images rendered from one camera.

    Attributes:
        rgb: [H, W, 3] colour composited over the background.
        depth: [H, W] accumulated depth sum_i w_i z_i (metres; 0 where nothing is hit).
        alpha: [H, W] opacity 1 - T_final.
        features: [H, W, F] accumulated features sum_i w_i f_i, or None without features.
        means2d: [N, 2] projected means in pixels (zero rows for culled Gaussians). It is part of
            the autograd graph: call `means2d.retain_grad()` before backward to read the
            screen-space gradient (Inria densification).
        radii: [N] int32 screen radius in pixels, 0 for culled Gaussians (not differentiable).
    """

    rgb: torch.Tensor
    depth: torch.Tensor
    alpha: torch.Tensor
    features: torch.Tensor | None
    means2d: torch.Tensor
    radii: torch.Tensor


@dataclass
class SplatInputs:
    """Validated rasterizer inputs: float32 contiguous tensors on one device.

    colors is [N, 3] when sh_degree is None, else SH coefficients [N, K, 3]. viewmat [4, 4]
    (world-to-camera), K [3, 3], width and height are those of the one camera given.
    """

    means: torch.Tensor
    quats: torch.Tensor
    scales: torch.Tensor
    opacities: torch.Tensor
    colors: torch.Tensor
    viewmat: torch.Tensor
    K: torch.Tensor
    width: int
    height: int
    sh_degree: int | None
    features: torch.Tensor | None
    background: torch.Tensor
    near: float
    far: float
    device: str
    # [4, 4] / [3, 3] float64 host copies for the kernels' camera struct (None: read from the tensors)
    viewmat_host: np.ndarray | None = None
    K_host: np.ndarray | None = None
    # [REPORT_SIZE] device tensor of value checks not yet read back (see prepare_inputs'
    # deferred_report); the renderer reads it with the intersection count and calls check_report.
    pending_report: torch.Tensor | None = None

    def host_camera(self) -> tuple[np.ndarray, np.ndarray]:
        """(viewmat, K) as float64 numpy arrays on the host."""
        if self.viewmat_host is None or self.K_host is None:
            self.viewmat_host = self.viewmat.detach().cpu().double().numpy()
            self.K_host = self.K.detach().cpu().double().numpy()
        return self.viewmat_host, self.K_host


def _host_matrix(value, name: str, size: int) -> np.ndarray | None:
    """value as a float64 [size, size] host array if it lives on the host, else None (a CUDA tensor)."""
    if isinstance(value, torch.Tensor):
        if value.device.type != "cpu":
            return None
        value = value.detach().double().numpy()
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (size, size):
        raise ValueError(f"{name}: expected shape [{size}, {size}], got {list(array.shape)}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    return array


def one_camera(cameras, name: str = "cameras") -> Cameras:
    """`cameras` when it is a Cameras holding exactly one camera; ValueError naming it otherwise."""
    if not isinstance(cameras, Cameras):
        raise ValueError(f"{name}: expected a vista.cameras.Cameras of one camera, got {type(cameras).__name__}")
    if len(cameras) != 1:
        raise ValueError(f"{name}: expected one camera (index the batch: cams[i]), got {len(cameras)}")
    return cameras


def view_matrix(camera: Cameras) -> torch.Tensor:
    """[4, 4] world-to-camera of a one-camera Cameras: the rigid inverse of its c2w, computed
    where c2w lies (no host sync)."""
    return invert_rigid(camera.c2w[0], check=False)


def _check_rigid(viewmat_host: np.ndarray, tolerance: float = 1e-3) -> None:
    """Cameras.check_rigid's rule on the host copy of the view matrix (R^T R = I iff R R^T = I)."""
    rotation = viewmat_host[:3, :3]
    if np.abs(rotation.T @ rotation - np.eye(3)).max() > tolerance:
        raise ValueError("cameras: c2w: rotation parts must be orthonormal (rigid camera-to-world poses)")


def prepare_inputs(
    means,
    quats,
    scales,
    opacities,
    colors,
    cameras: Cameras,
    *,
    sh_degree=None,
    features=None,
    background=None,
    near=0.01,
    far=1e10,
    device=None,
    value_report=None,
    deferred_report=None,
) -> SplatInputs:
    """Validate and convert the arguments of rasterize / fisher_diagonal.

    The device is `device` when given, else the device of `means` when it is a tensor, else
    vista.device.default(). Tensors that require grad keep their autograd graph. All value
    checks (NaN / inf, ranges) and the host copy of the camera share one device-to-host
    transfer (none with `deferred_report`, below).

    cameras: one camera (a Cameras of length 1, e.g. `cams[i]`); viewmat = its rigid inverse.

    value_report: the function that computes the report of the value checks (layout and rules:
        `value_report_torch`); the Warp renderer passes its one-kernel version, the default is
        the torch one.
    deferred_report: optional; when given and the camera is on the host (CPU tensors), it is
        checked on the host and stays there
        (`SplatInputs.viewmat` / `K` are CPU tensors then), and the other value checks are
        queued on the GPU by `deferred_report(means, quats, scales, opacities, colors, features,
        background)`, which returns the report as a device tensor without reading it: the
        caller reads it back with its next transfer and passes it to `check_report`, so the
        whole call costs one sync. Errors are the same, raised by that later check.

    Raises:
        ValueError naming the argument: not one camera, non-rigid c2w, wrong shape, NaN / inf,
        non-positive scales, opacities outside [0, 1], zero quaternions, inconsistent SH degree,
        bad clip planes.
    """
    cameras = one_camera(cameras)
    viewmat, K, width, height = view_matrix(cameras), cameras.K, cameras.width, cameras.height
    if device is None:
        device = str(means.device) if isinstance(means, torch.Tensor) else vista_device.default()
    else:
        device = vista_device.resolve(device)
    if device == "cuda":
        device = "cuda:0"
    # Conversion and shape checks only; the value checks below share one device-to-host copy.
    means = checks.as_tensor(means, "means", (None, 3), device=device, finite=False)
    n = means.shape[0]
    quats = checks.as_tensor(quats, "quats", (n, 4), device=device, finite=False)
    scales = checks.as_tensor(scales, "scales", (n, 3), device=device, finite=False)
    opacities = checks.as_tensor(opacities, "opacities", (n,), device=device, finite=False)
    viewmat_host = K_host = None
    if deferred_report is not None:
        viewmat_host, K_host = _host_matrix(viewmat, "viewmat", 4), _host_matrix(K, "K", 3)
        if viewmat_host is None or K_host is None:  # a camera on the GPU is read back with the checks
            viewmat_host = K_host = None
    camera_device = "cpu" if viewmat_host is not None else device
    viewmat = checks.as_tensor(viewmat, "viewmat", (4, 4), device=camera_device, finite=False)
    K = checks.as_tensor(K, "K", (3, 3), device=camera_device, finite=False)
    if not (math.isfinite(near) and near > 0):
        raise ValueError(f"near: expected a positive finite number, got {near!r}")
    if not (far > near):
        raise ValueError(f"far: expected a number greater than near={near}, got {far!r}")

    if not isinstance(colors, torch.Tensor):
        colors = torch.as_tensor(np.asarray(colors))
    if colors.ndim == 2:
        colors = checks.as_tensor(colors, "colors", (n, 3), device=device, finite=False)
        if sh_degree is not None:
            raise ValueError(f"sh_degree: given ({sh_degree}) but colors is [N, 3] RGB; pass SH [N, K, 3]")
    elif colors.ndim == 3:
        colors = checks.as_tensor(colors, "colors", (n, None, 3), device=device, finite=False)
        k = colors.shape[1]
        if sh_degree is None:
            degree = math.isqrt(k) - 1
            if (degree + 1) ** 2 != k or degree > 3:
                raise ValueError(f"colors: SH with K={k} coefficients; expected K in (1, 4, 9, 16) or sh_degree")
            sh_degree = degree
        elif num_sh_bases(sh_degree) > k:
            raise ValueError(f"colors: sh_degree={sh_degree} needs K >= {num_sh_bases(sh_degree)}, got K={k}")
    else:
        raise ValueError(f"colors: expected shape [N, 3] or [N, K, 3], got {list(colors.shape)}")
    if features is not None:
        features = checks.as_tensor(features, "features", (n, None), device=device, finite=False)
    if background is None:
        background = torch.zeros(3, device=device)
    else:
        background = checks.as_tensor(background, "background", (3,), device=device, finite=False)

    pending = None
    with torch.no_grad():
        if viewmat_host is not None:
            pending = deferred_report(means, quats, scales, opacities, colors, features, background)
        else:
            report = (value_report or value_report_torch)(means, quats, scales, opacities, colors, features,
                                                          background, viewmat, K)
            check_report(report)
            viewmat_host = report[NUM_FLAGS:NUM_FLAGS + 16].reshape(4, 4)
            K_host = report[NUM_FLAGS + 16:].reshape(3, 3)
    _check_rigid(viewmat_host)
    return SplatInputs(
        means, quats, scales, opacities, colors, viewmat, K, width, height, sh_degree, features,
        background, float(near), float(far), device, viewmat_host, K_host, pending,
    )
