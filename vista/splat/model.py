"""The Gaussian model: parameter tensors, constructors, rendering and in-place growth / pruning.

Parameters (all `torch.nn.Parameter`, leading dimension N, on the model's device):

    means           [N, 3]      world-frame centres, metres
    quats           [N, 4]      rotations (w, x, y, z), unnormalised (normalised when rendering)
    log_scales      [N, 3]      log of the per-axis standard deviations, metres
    opacity_logits  [N]         logit of the opacity in (0, 1)
    sh0             [N, 1, 3]   SH DC coefficient (degree 0)
    shN             [N, K-1, 3] higher SH bands, K = (sh_degree + 1)^2 (zero-width for degree 0)
    features        [N, F]      optional per-Gaussian feature vector (rendered as extra channels)

SH DC and the higher bands are separate tensors because Inria's recipe gives them different
learning rates; `sh` concatenates them ([N, K, 3]). Colour from SH follows Inria / gsplat:
rgb = SH(view direction) + 0.5, clamped at 0 (`colors()` returns the DC part: C0 * sh0 + 0.5).

`save` / `load` use torch.save of `state_dict()`; `save_ply` / `load_ply` read and write the
Inria 3DGS PLY layout (what the usual splat viewers open).

`append` / `remove` / `keep` edit the parameters in place and, when given the torch Adam
optimizer built by `make_optimizer` (one param group per parameter name), grow or shrink the
Adam moments with them (new rows get zero moments), so densification never desynchronises the
optimizer.

The initial parameters (Inria's nearest-neighbour scales, points from depth or a box) are
computed in vista/splat/initialize.py, the PLY layout in vista/splat/ply.py, SH conversions in
vista/splat/sh.py; this module re-exports `knn_rms_distance`, `backproject_depth`, `SH_C0`,
`rgb_to_sh` and `sh_to_rgb` from there.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Callable, Sequence

import numpy as np
import torch

from vista import device as vista_device
from vista.cameras import Cameras
from vista.checks import as_tensor
from vista.splat.initialize import (
    backproject_depth, box_points, check_sh_degree, depth_points, knn_rms_distance, point_parameters,
)
from vista.splat.ply import read_ply, write_ply
from vista.splat.sh import SH_C0, rgb_to_sh, sh_to_rgb

__all__ = [
    "GaussianModel",
    "SH_C0",
    "default_rasterizer",
    "rgb_to_sh",
    "sh_to_rgb",
    "knn_rms_distance",
    "backproject_depth",
    "make_optimizer",
    "PARAM_NAMES",
]

PARAM_NAMES = ("means", "quats", "log_scales", "opacity_logits", "sh0", "shN", "features")


def default_rasterizer() -> Callable:
    """`vista.splat.renderer.rasterize` (Warp kernels), or the dense torch twin
    `vista.splat.reference.rasterize_reference` when the Warp renderer is not importable."""
    try:
        from vista.splat.renderer import rasterize
    except ImportError:
        from vista.splat.reference import rasterize_reference as rasterize
    return rasterize


def make_optimizer(model: "GaussianModel", lrs: dict[str, float], eps: float = 1e-15) -> torch.optim.Adam:
    """Adam with one param group per parameter name (group["name"]) and its learning rate.

    Parameters missing from `lrs` are not optimised (frozen). eps 1e-15 as in Inria's 3DGS.
    """
    groups = []
    for name, param in model.params().items():
        if name in lrs:
            groups.append({"params": [param], "lr": float(lrs[name]), "name": name})
    unknown = set(lrs) - set(model.params())
    if unknown:
        raise ValueError(f"lrs: unknown parameter names {sorted(unknown)}; expected a subset of {list(model.params())}")
    # The fused CUDA kernel updates all groups in a few launches; CPU uses the default loop.
    fused = str(model.device).startswith("cuda")
    return torch.optim.Adam(groups, lr=0.0, eps=eps, fused=fused)


class GaussianModel:
    """A set of anisotropic 3D Gaussians with SH colour and optional features.

    Build one with `from_points`, `from_depth`, `random_in_box` or `empty`.
    """

    def __init__(
        self,
        means,
        quats,
        log_scales,
        opacity_logits,
        sh0,
        shN=None,
        features=None,
        *,
        sh_degree: int | None = None,
        device: str | None = None,
        rasterizer: Callable | None = None,
    ):
        """Wrap parameter arrays (numpy or torch; shapes in the module docstring).

        sh_degree defaults to the degree implied by shN (0 when shN is None).
        rasterizer: a function with `vista.splat.renderer.rasterize`'s signature (default
        `default_rasterizer()`).
        """
        self.device = vista_device.resolve(device)
        means = as_tensor(means, "means", (None, 3), device=self.device)
        count = means.shape[0]
        quats = as_tensor(quats, "quats", (count, 4), device=self.device)
        log_scales = as_tensor(log_scales, "log_scales", (count, 3), device=self.device)
        opacity_logits = as_tensor(opacity_logits, "opacity_logits", (count,), device=self.device)
        sh0 = as_tensor(sh0, "sh0", (count, 1, 3), device=self.device)
        if shN is None:
            degree = 0 if sh_degree is None else sh_degree
            shN = torch.zeros(count, (degree + 1) ** 2 - 1, 3, device=self.device)
        shN = as_tensor(shN, "shN", (count, None, 3), device=self.device)
        bands = shN.shape[1] + 1
        implied = math.isqrt(bands) - 1
        if (implied + 1) ** 2 != bands or implied > 3:
            raise ValueError(f"shN: expected (d+1)^2 - 1 bands for a degree d in 0..3, got {shN.shape[1]}")
        if sh_degree is not None and sh_degree != implied:
            raise ValueError(f"sh_degree: expected {implied} to match shN's {shN.shape[1]} bands, got {sh_degree}")
        self.sh_degree = implied
        self._params: dict[str, torch.nn.Parameter] = {
            "means": torch.nn.Parameter(means),
            "quats": torch.nn.Parameter(quats),
            "log_scales": torch.nn.Parameter(log_scales),
            "opacity_logits": torch.nn.Parameter(opacity_logits),
            "sh0": torch.nn.Parameter(sh0),
            "shN": torch.nn.Parameter(shN),
        }
        if features is not None:
            features = as_tensor(features, "features", (count, None), device=self.device)
            self._params["features"] = torch.nn.Parameter(features)
        self._rasterizer = rasterizer

    # ----------------------------------------------------------------------------- constructors

    @classmethod
    def empty(
        cls,
        sh_degree: int = 3,
        feature_dim: int = 0,
        *,
        device: str | None = None,
        rasterizer: Callable | None = None,
    ) -> "GaussianModel":
        """A model with no Gaussians (the online mapper's start)."""
        check_sh_degree(sh_degree)
        dev = vista_device.resolve(device)
        bands = (sh_degree + 1) ** 2 - 1
        return cls(
            torch.zeros(0, 3), torch.zeros(0, 4), torch.zeros(0, 3), torch.zeros(0), torch.zeros(0, 1, 3),
            torch.zeros(0, bands, 3), torch.zeros(0, feature_dim) if feature_dim else None,
            device=dev, rasterizer=rasterizer,
        )

    @classmethod
    def from_points(
        cls,
        points,
        colors,
        *,
        sh_degree: int = 3,
        opacity: float = 0.1,
        scales=None,
        feature_dim: int = 0,
        device: str | None = None,
        rasterizer: Callable | None = None,
    ) -> "GaussianModel":
        """Isotropic Gaussians at `points` [N, 3] with RGB `colors` [N, 3] in [0, 1].

        Scale: `scales` [N] (standard deviation, metres) when given, else the RMS distance to
        the 3 nearest neighbours (Inria). Rotation identity, opacity `opacity`, higher SH bands zero,
        features zero.
        """
        params = point_parameters(points, colors, sh_degree=sh_degree, opacity=opacity, scales=scales,
                                  feature_dim=feature_dim, device=device)
        return cls(**params, device=device, rasterizer=rasterizer)

    @classmethod
    def from_depth(
        cls,
        frames: Sequence,
        *,
        stride: int = 4,
        max_points: int | None = None,
        seed: int | np.random.Generator = 0,
        sh_degree: int = 3,
        opacity: float = 0.1,
        feature_dim: int = 0,
        device: str | None = None,
        rasterizer: Callable | None = None,
    ) -> "GaussianModel":
        """Back-project the valid depth pixels (every `stride`-th row and column) of RGB-D
        `frames` (PosedFrame list) into Gaussians coloured by the frames' rgb.

        Raises ValueError when a frame has no depth or no pixel has valid depth.
        """
        points, colors = depth_points(frames, stride=stride, max_points=max_points, seed=seed, device=device)
        return cls.from_points(
            points, colors, sh_degree=sh_degree, opacity=opacity, feature_dim=feature_dim, device=device,
            rasterizer=rasterizer,
        )

    @classmethod
    def random_in_box(
        cls,
        lower,
        upper,
        count: int,
        seed: int | np.random.Generator = 0,
        *,
        sh_degree: int = 3,
        opacity: float = 0.1,
        feature_dim: int = 0,
        device: str | None = None,
        rasterizer: Callable | None = None,
    ) -> "GaussianModel":
        """`count` Gaussians uniform in the axis-aligned box [lower, upper] (each [3]) with
        uniform random colours (Inria's initialisation without SfM points)."""
        points, colors = box_points(lower, upper, count, seed)
        return cls.from_points(
            points, colors, sh_degree=sh_degree, opacity=opacity, feature_dim=feature_dim, device=device, rasterizer=rasterizer
        )

    # ----------------------------------------------------------------------------- accessors

    def params(self) -> dict[str, torch.nn.Parameter]:
        """The parameter tensors by name (the live objects; see the module docstring)."""
        return dict(self._params)

    def __len__(self) -> int:
        return int(self._params["means"].shape[0])

    @property
    def means(self) -> torch.nn.Parameter:
        return self._params["means"]

    @property
    def quats(self) -> torch.nn.Parameter:
        return self._params["quats"]

    @property
    def log_scales(self) -> torch.nn.Parameter:
        return self._params["log_scales"]

    @property
    def opacity_logits(self) -> torch.nn.Parameter:
        return self._params["opacity_logits"]

    @property
    def sh0(self) -> torch.nn.Parameter:
        return self._params["sh0"]

    @property
    def shN(self) -> torch.nn.Parameter:
        return self._params["shN"]

    @property
    def features(self) -> torch.nn.Parameter | None:
        return self._params.get("features")

    @property
    def feature_dim(self) -> int:
        return 0 if self.features is None else int(self.features.shape[1])

    @property
    def sh(self) -> torch.Tensor:
        """[N, K, 3] all SH coefficients (DC first)."""
        return torch.cat([self.sh0, self.shN], dim=1)

    def scales(self) -> torch.Tensor:
        """[N, 3] standard deviations (metres)."""
        return torch.exp(self.log_scales)

    def opacities(self) -> torch.Tensor:
        """[N] opacities in (0, 1)."""
        return torch.sigmoid(self.opacity_logits)

    def normalized_quats(self) -> torch.Tensor:
        """[N, 4] unit quaternions (w, x, y, z)."""
        return self.quats / self.quats.norm(dim=-1, keepdim=True).clamp(min=1e-12)

    def colors(self) -> torch.Tensor:
        """[N, 3] view-independent RGB in [0, 1] from the SH DC term (detached)."""
        return sh_to_rgb(self.sh0.detach()[:, 0, :], clamp=True)

    # ----------------------------------------------------------------------------- rendering

    @property
    def rasterizer(self) -> Callable:
        if self._rasterizer is None:
            self._rasterizer = default_rasterizer()
        return self._rasterizer

    def render(
        self,
        camera: Cameras,
        background=None,
        *,
        sh_degree: int | None = None,
        with_features: bool = False,
    ):
        """Render the model from one camera.

        Args:
            camera: a vista.cameras.Cameras of one camera (`cams[i]`), passed to the rasterizer
                where it lies: a host (CPU) camera costs no extra host sync on a GPU.
            background: [3] RGB behind the Gaussians, or None (black).
            sh_degree: SH degree to evaluate (<= the model's; Inria's progressive schedule),
                default the model's.
            with_features: also render the feature channels (needs features).

        Returns:
            The rasterizer's RenderOutput (rgb [H, W, 3], depth [H, W] accumulated sum of
            w_i z_i, alpha [H, W], features [H, W, F] or None), differentiable w.r.t. the
            parameters.
        """
        degree = self.sh_degree if sh_degree is None else int(sh_degree)
        if not 0 <= degree <= self.sh_degree:
            raise ValueError(f"sh_degree: expected 0..{self.sh_degree}, got {sh_degree}")
        if with_features and self.features is None:
            raise ValueError("with_features: the model has no features")
        if background is not None:
            background = as_tensor(background, "background", (3,), device=self.device)
        return self.render_checked(camera, background, degree, with_features)

    def render_checked(
        self,
        camera: Cameras,
        background: torch.Tensor | None,
        sh_degree: int,
        with_features: bool = False,
    ):
        """`render` for inputs already validated (background a finite float32 tensor on the
        model's device or None, sh_degree in range): no host synchronisation of its own, for
        training loops (which pass a host camera, so the rasterizer adds none either)."""
        bands = (sh_degree + 1) ** 2
        return self.rasterizer(
            self.means,
            self.normalized_quats(),
            self.scales(),
            self.opacities(),
            self.sh[:, :bands, :],
            camera,
            sh_degree=sh_degree,
            features=self.features if with_features else None,
            background=background,
        )

    # ----------------------------------------------------------------------------- state

    def state_dict(self) -> dict:
        """Detached copies of every parameter plus `sh_degree` (for `load_state_dict`/torch.save)."""
        state = {name: param.detach().clone() for name, param in self._params.items()}
        state["sh_degree"] = self.sh_degree
        return state

    def load_state_dict(self, state: dict) -> None:
        """Replace every parameter with the tensors in `state` (any size N), on this device.

        Optimizers built before this call refer to the old tensors: build a new one.
        """
        required = {"means", "quats", "log_scales", "opacity_logits", "sh0", "shN"}
        missing = required - set(state)
        if missing:
            raise ValueError(f"state: missing entries {sorted(missing)}")
        other = GaussianModel(
            state["means"], state["quats"], state["log_scales"], state["opacity_logits"], state["sh0"],
            state["shN"], state.get("features"), device=self.device, rasterizer=self._rasterizer,
        )
        self._params = other._params
        self.sh_degree = other.sh_degree

    def to(self, device: str) -> "GaussianModel":
        """A copy on `device` (parameters copied; no optimizer state)."""
        state = self.state_dict()
        return GaussianModel(
            state["means"], state["quats"], state["log_scales"], state["opacity_logits"], state["sh0"],
            state["shN"], state.get("features"), device=device, rasterizer=self._rasterizer,
        )

    def __repr__(self) -> str:
        features = f", features={self.feature_dim}" if self.features is not None else ""
        return f"GaussianModel(count={len(self)}, sh_degree={self.sh_degree}{features}, device={self.device!r})"

    def save(self, path) -> None:
        """Write `state_dict()` with torch.save (CPU tensors)."""
        state = {key: v.cpu() if isinstance(v, torch.Tensor) else v for key, v in self.state_dict().items()}
        torch.save(state, pathlib.Path(path))

    @classmethod
    def load(cls, path, *, device: str | None = None, rasterizer: Callable | None = None) -> "GaussianModel":
        """Read a model written by `save`. Raises FileNotFoundError naming a missing file."""
        path = pathlib.Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"path: no saved GaussianModel at {path}")
        state = torch.load(path, map_location="cpu", weights_only=True)
        model = cls.empty(sh_degree=int(state.get("sh_degree", 0)), device=device, rasterizer=rasterizer)
        model.load_state_dict(state)
        return model

    def save_ply(self, path) -> None:
        """Write the Inria 3DGS PLY layout (binary little-endian; x y z, nx ny nz, f_dc_0..2,
        f_rest_* channel-major, opacity logit, log scale_0..2, rot_0..3 as w x y z), which the
        common splat viewers read. Features are not stored."""
        write_ply(self, path)

    @classmethod
    def load_ply(cls, path, *, device: str | None = None, rasterizer: Callable | None = None) -> "GaussianModel":
        """Read an Inria-layout 3DGS PLY (as written by `save_ply` or Inria / gsplat exports).

        Raises FileNotFoundError for a missing file and ValueError naming what is wrong with
        the header (not binary little-endian float vertices, missing properties).
        """
        return cls(**read_ply(path), device=device, rasterizer=rasterizer)

    # ----------------------------------------------------------------------------- editing

    def _replace(
        self,
        name: str,
        new_value: torch.Tensor,
        optimizer: torch.optim.Optimizer | None,
        edit_state: Callable[[torch.Tensor], torch.Tensor],
    ) -> None:
        """Swap parameter `name` for `new_value`, editing the optimizer's moments with `edit_state`."""
        old = self._params[name]
        new = torch.nn.Parameter(new_value.detach().contiguous())
        if optimizer is not None:
            for group in optimizer.param_groups:
                for slot, param in enumerate(group["params"]):
                    if param is old:
                        group["params"][slot] = new
                        state = optimizer.state.pop(old, None)
                        if state:
                            for key, value in state.items():
                                # Per-row moments (exp_avg, exp_avg_sq); scalars such as "step" stay.
                                per_row = isinstance(value, torch.Tensor) and value.ndim == old.ndim
                                if per_row and value.shape[:1] == old.shape[:1]:
                                    state[key] = edit_state(value)
                            optimizer.state[new] = state
        self._params[name] = new

    @torch.no_grad()
    def append(self, new: dict[str, torch.Tensor], optimizer: torch.optim.Optimizer | None = None) -> None:
        """Append Gaussians given as a dict of parameter rows (every name of `params()`; the
        optional "features" defaults to zeros). New rows get zero Adam moments."""
        missing = [name for name in self._params if name not in new and name != "features"]
        if missing:
            raise ValueError(f"new: missing parameter rows {missing}")
        count = None
        for name, param in list(self._params.items()):
            if name == "features" and "features" not in new:
                rows = torch.zeros((_rows(new["means"]), param.shape[1]), device=self.device)
            else:
                rows = as_tensor(new[name], f"new[{name!r}]", (None,) + tuple(param.shape[1:]), device=self.device)
            count = rows.shape[0] if count is None else count
            if rows.shape[0] != count:
                raise ValueError(f"new[{name!r}]: expected {count} rows, got {rows.shape[0]}")
            self._replace(
                name,
                torch.cat([param.detach(), rows]),
                optimizer,
                lambda moment, rows=rows: torch.cat([moment, moment.new_zeros((rows.shape[0],) + moment.shape[1:])]),
            )

    @torch.no_grad()
    def keep(self, index: torch.Tensor, optimizer: torch.optim.Optimizer | None = None) -> None:
        """Keep only the Gaussians `index` (bool mask [N] or integer indices), moments alike."""
        index = torch.as_tensor(index, device=self.device)
        if index.dtype == torch.bool and index.shape != (len(self),):
            raise ValueError(f"index: expected a bool mask of shape [{len(self)}], got {list(index.shape)}")
        for name, param in list(self._params.items()):
            self._replace(name, param.detach()[index], optimizer, lambda moment: moment[index])

    def remove(self, mask, optimizer: torch.optim.Optimizer | None = None) -> None:
        """Delete the Gaussians where `mask` [N] (bool) is True, moments alike."""
        mask = torch.as_tensor(mask, device=self.device)
        if mask.dtype != torch.bool or mask.shape != (len(self),):
            raise ValueError(f"mask: expected a bool tensor of shape [{len(self)}], got {mask.dtype} {list(mask.shape)}")
        self.keep(~mask, optimizer)

    @torch.no_grad()
    def set_opacities(self, values, optimizer: torch.optim.Optimizer | None = None, reset_moments: bool = True) -> None:
        """Overwrite opacities [N] (in (0, 1)); zero their Adam moments when `reset_moments`."""
        values = as_tensor(values, "values", (len(self),), device=self.device).clamp(1e-6, 1.0 - 1e-6)
        logits = torch.log(values / (1.0 - values))
        edit = torch.zeros_like if reset_moments else (lambda moment: moment)
        self._replace("opacity_logits", logits, optimizer, edit)


def _rows(value) -> int:
    return int(value.shape[0])


