"""Offline 3DGS training: Adam with Inria's per-parameter learning rates, L1 + D-SSIM + depth L1.

One `step()` renders one training frame (Inria's batch size of 1), computes

    loss = (1 - ssim_weight) L1(rgb) + ssim_weight (1 - SSIM(rgb)) + depth_weight L1(depth),

backpropagates, lets the `Strategy` accumulate statistics and densify / prune, and takes an
Adam step. `train(iterations)` repeats it; `evaluate(frames)` gives mean PSNR / SSIM.

Decisions where the spec is silent:
- Scene extent (scales the means' learning rate and the strategy's size thresholds) is Inria's
  1.1 x the largest distance of a training camera centre from their centroid; when the cameras
  (almost) coincide, or `scene_extent` is set, see `scene_extent_of`.
- Frame order: a fresh random permutation of the training frames per epoch (Inria), drawn from
  the trainer's numpy Generator, so a run is reproducible for a seed on one device.
- The depth term compares the rasterizer's accumulated depth (sum_i w_i z_i) with the observed
  depth on valid pixels (depth > 0): where a surface was measured this also asks for full
  coverage, as SplaTAM's depth loss does.
- Random background (optional, `random_background`): one uniform RGB colour per step, drawn from
  the trainer's generator; evaluation uses `background`.
- SH degree grows by one every `sh_degree_interval` steps up to the model's degree (Inria);
  0 renders the full degree from the first step (fine-tuning a loaded model).
- Initialisation (`init`): "depth" back-projects every `init_stride`-th pixel of the RGB-D
  frames (at most `init_max_points`); "random" draws `init_random_count` points in `scene_box`
  (default: `look_at_box`, the region the cameras look at); "auto" picks "depth" when every
  frame has depth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from vista import device as vista_device
from vista.cameras import Cameras
from vista.data.frame import PosedFrame, check_same_size
from vista.metrics.image import dssim_loss, psnr, ssim
from vista.splat.model import GaussianModel, make_optimizer
from vista.config import to_config
from vista.splat.strategy import RefineStats, Strategy, StrategyConfig

__all__ = ["TrainConfig", "Trainer", "scene_extent_of", "TrainView"]


@dataclass
class TrainConfig:
    """Training hyper-parameters (Inria 3DGS defaults; learning rates per parameter group)."""

    lr_means: float = 1.6e-4  # x scene extent, decayed exponentially to lr_means_final
    lr_means_final: float = 1.6e-6  # x scene extent
    lr_means_steps: int = 30000
    lr_sh0: float = 2.5e-3
    lr_shN: float = 2.5e-3 / 20.0
    lr_opacity: float = 0.05
    lr_scales: float = 5e-3
    lr_quats: float = 1e-3
    lr_features: float = 2.5e-3
    ssim_weight: float = 0.2
    depth_weight: float = 0.1  # 0 disables the depth term
    random_background: bool = False
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sh_degree: int = 3  # of a model the trainer initialises
    sh_degree_interval: int = 1000  # 0: full degree from the first step
    scene_extent: float | None = None  # None: from the cameras (see scene_extent_of)
    init: str = "auto"  # "auto" | "depth" | "random"
    init_stride: int = 4
    init_max_points: int | None = 100_000
    init_random_count: int = 100_000
    init_opacity: float = 0.1
    scene_box: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    optimize: tuple[str, ...] | None = None  # parameter groups to train (None: all)
    strategy: StrategyConfig = field(default_factory=StrategyConfig)

    def __post_init__(self) -> None:
        if self.init not in ("auto", "depth", "random"):
            raise ValueError(f"init: expected 'auto', 'depth' or 'random', got {self.init!r}")
        if not 0.0 <= self.ssim_weight <= 1.0:
            raise ValueError(f"ssim_weight: expected a value in [0, 1], got {self.ssim_weight}")
        if self.depth_weight < 0:
            raise ValueError(f"depth_weight: expected >= 0, got {self.depth_weight}")
        if len(self.background) != 3:
            raise ValueError(f"background: expected 3 values (RGB), got {self.background!r}")
        if self.sh_degree_interval < 0:
            raise ValueError(
                f"sh_degree_interval: expected >= 0 steps (0: full degree from the start), got {self.sh_degree_interval}"
            )

    def learning_rates(self, extent: float) -> dict[str, float]:
        """Initial learning rate per parameter name."""
        return {
            "means": self.lr_means * extent,
            "quats": self.lr_quats,
            "log_scales": self.lr_scales,
            "opacity_logits": self.lr_opacity,
            "sh0": self.lr_sh0,
            "shN": self.lr_shN,
            "features": self.lr_features,
        }


def scene_extent_of(c2w: torch.Tensor, fallback: float = 1.0) -> float:
    """Inria's scene extent: 1.1 x the largest camera-centre distance from the centroid.

    c2w: [B, 4, 4]. When that radius is below 1e-6 m (one camera, or cameras at one spot)
    `fallback` is returned (the trainers pass the median observed depth when they have depth).
    """
    centres = c2w[:, :3, 3]
    radius = float((centres - centres.mean(dim=0)).norm(dim=1).max()) * 1.1 if centres.shape[0] else 0.0
    return radius if radius > 1e-6 else float(fallback)


def look_at_box(frames: Sequence[PosedFrame]) -> tuple[list[float], list[float]]:
    """The cube the cameras look at: for a random initialisation without SfM points.

    Centre: the point closest (least squares) to every camera's optical axis. Half-size: the
    median camera distance to it times the tangent of the half field of view (the smaller of the
    horizontal and vertical), i.e. what fills a median camera's image; for lego (cameras at
    4.03 m, 40 degree field of view) 1.45 m against Inria's known 1.3 m. When the axes are close
    to parallel (forward-facing captures) the centre is ill-defined and the cube is the camera
    centroid +- `scene_extent_of` (the extent of the cameras themselves).
    """
    c2w = torch.stack([frame.c2w for frame in frames]).double()
    origins, axes = c2w[:, :3, 3], c2w[:, :3, 2]  # OpenCV: the camera looks along +z
    projector = torch.eye(3, dtype=torch.float64) - axes[:, :, None] * axes[:, None, :]
    normal = projector.sum(dim=0)
    # The smallest eigenvalue is ~ sum of sin^2 of the axes' angles to their common direction.
    if float(torch.linalg.eigvalsh(normal)[0]) < 0.05 * len(frames):
        centre = origins.mean(dim=0)
        half = scene_extent_of(c2w)
    else:
        centre = torch.linalg.solve(normal, (projector @ origins[:, :, None]).sum(dim=0))[:, 0]
        fov = [math.atan2(min(f.K[0, 2], f.width - f.K[0, 2]), f.K[0, 0]) for f in frames]
        fov += [math.atan2(min(f.K[1, 2], f.height - f.K[1, 2]), f.K[1, 1]) for f in frames]
        distance = float((origins - centre).norm(dim=1).median())
        half = distance * math.tan(min(float(a) for a in fov))
    return (centre - half).tolist(), (centre + half).tolist()


@dataclass
class TrainView:
    """A training frame moved to the trainer's device once.

    rgb [H, W, 3] and depth [H, W] (or None) on the device; camera: the frame's camera (a
    Cameras of one camera) built once on the host, which the rasterizer reads without a sync.
    """

    rgb: torch.Tensor
    depth: torch.Tensor | None
    camera: Cameras
    frame: PosedFrame

    @classmethod
    def of(cls, frame: PosedFrame, device: str) -> "TrainView":
        return cls(
            rgb=frame.rgb.to(device),
            depth=None if frame.depth is None else frame.depth.to(device),
            camera=frame.camera,
            frame=frame,
        )

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])


def _median_depth(frames: Sequence[PosedFrame]) -> float:
    values = [frame.depth[frame.depth > 0] for frame in frames if frame.depth is not None]
    values = [v for v in values if v.numel()]
    return float(torch.cat(values).median()) if values else 1.0


class Trainer:
    """Trains a GaussianModel on posed frames (see the module docstring)."""

    def __init__(
        self,
        model: GaussianModel | None,
        frames: Sequence[PosedFrame],
        config: TrainConfig | dict | None = None,
        device: str | None = None,
        seed: int = 0,
    ):
        """
        Args:
            model: the model to train, or None to initialise one from `frames` (config.init).
            frames: training frames (PosedFrame), all of one image size.
            config: TrainConfig or a mapping of its fields.
            device: "cpu" / "cuda:0" (default vista.device.default()); the model moves there.
            seed: seeds frame order, random background, random init and split sampling.
        """
        self.config = to_config(TrainConfig, config, "train")
        self.device = vista_device.resolve(device)
        frames = list(frames)
        if not frames:
            raise ValueError("frames: expected at least one training frame, got none")
        for index, frame in enumerate(frames):
            if not isinstance(frame, PosedFrame):
                raise ValueError(f"frames[{index}]: expected a PosedFrame, got {type(frame).__name__}")
        check_same_size(frames)
        self.rng = np.random.default_rng(seed)
        self.seed = int(seed)
        self.views = [TrainView.of(frame, self.device) for frame in frames]
        poses = torch.stack([frame.c2w for frame in frames])
        if self.config.scene_extent:
            self.extent = float(self.config.scene_extent)
        else:
            self.extent = scene_extent_of(poses, _median_depth(frames))
        if model is None:
            model = self._initial_model(frames)
        self.model = model if model.device == self.device else model.to(self.device)
        self.strategy = Strategy(self.config.strategy, scene_extent=self.extent, seed=seed)
        self._setup_optimizer()
        self.step_count = 0
        self._order: list[int] = []
        self._fixed_background: torch.Tensor | None = None
        self.last_output = None

    # ----------------------------------------------------------------------------- set-up

    def _initial_model(self, frames: list[PosedFrame]) -> GaussianModel:
        cfg = self.config
        mode = cfg.init
        if mode == "auto":
            mode = "depth" if all(frame.depth is not None for frame in frames) else "random"
        if mode == "depth":
            return GaussianModel.from_depth(
                frames, stride=cfg.init_stride, max_points=cfg.init_max_points, seed=self.rng,
                sh_degree=cfg.sh_degree, opacity=cfg.init_opacity, device=self.device,
            )
        lower, upper = cfg.scene_box if cfg.scene_box is not None else look_at_box(frames)
        return GaussianModel.random_in_box(
            lower, upper, cfg.init_random_count, seed=self.rng, sh_degree=cfg.sh_degree,
            opacity=cfg.init_opacity, device=self.device,
        )

    def _setup_optimizer(self) -> None:
        lrs = self.config.learning_rates(self.extent)
        names = set(self.model.params())
        if self.config.optimize is not None:
            unknown = set(self.config.optimize) - set(lrs)
            if unknown:
                raise ValueError(f"optimize: unknown parameter groups {sorted(unknown)}; expected some of {sorted(lrs)}")
            names &= set(self.config.optimize)
        self.optimizer = make_optimizer(self.model, {name: lrs[name] for name in names})
        self.strategy_state = self.strategy.initial_state(self.model)

    def set_extent(self, extent: float) -> None:
        """Change the scene extent (means' learning rate and the strategy's size thresholds)."""
        if not (extent > 0 and math.isfinite(extent)):
            raise ValueError(f"extent: expected a positive finite number, got {extent!r}")
        self.extent = float(extent)
        self.strategy.scene_extent = self.extent
        self._update_learning_rate()

    def _update_learning_rate(self) -> None:
        cfg = self.config
        t = min(self.step_count / max(cfg.lr_means_steps, 1), 1.0)
        lr = math.exp((1.0 - t) * math.log(cfg.lr_means) + t * math.log(cfg.lr_means_final)) * self.extent
        for group in self.optimizer.param_groups:
            if group["name"] == "means":
                group["lr"] = lr

    def add_view(self, frame: PosedFrame) -> int:
        """Add a training frame (same image size); returns its index in `views`."""
        if not isinstance(frame, PosedFrame):
            raise ValueError(f"frame: expected a PosedFrame, got {type(frame).__name__}")
        if (frame.height, frame.width) != (self.views[0].height, self.views[0].width):
            first = self.views[0]
            raise ValueError(f"frame: expected a {first.height}x{first.width} image, got {frame.height}x{frame.width}")
        self.views.append(TrainView.of(frame, self.device))
        return len(self.views) - 1

    # ----------------------------------------------------------------------------- training

    def active_sh_degree(self) -> int:
        """SH degree rendered at the current step (0 = full degree at once)."""
        interval = self.config.sh_degree_interval
        if interval == 0:
            return self.model.sh_degree
        return min(self.model.sh_degree, self.step_count // interval)

    def next_view_index(self) -> int:
        """Inria's order: a random permutation of all frames per epoch."""
        if not self._order:
            self._order = self.rng.permutation(len(self.views)).tolist()
        return self._order.pop()

    def loss(
        self,
        view: TrainView,
        background: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, dict[str, float], object]:
        """Render `view` and return (loss, its terms as floats, the RenderOutput)."""
        cfg = self.config
        degree = self.active_sh_degree()
        output = self.model.render_checked(view.camera, background, degree)
        l1 = (output.rgb - view.rgb).abs().mean()
        loss = (1.0 - cfg.ssim_weight) * l1
        terms = {"l1": l1}
        if cfg.ssim_weight > 0:
            d_ssim = dssim_loss(output.rgb, view.rgb)
            loss = loss + cfg.ssim_weight * d_ssim
            terms["dssim"] = d_ssim
        if cfg.depth_weight > 0 and view.depth is not None:
            # Masked mean without a host sync; a frame without valid depth contributes 0.
            valid = (view.depth > 0).to(output.depth.dtype)
            depth_l1 = ((output.depth - view.depth).abs() * valid).sum() / valid.sum().clamp(min=1.0)
            loss = loss + cfg.depth_weight * depth_l1
            terms["depth_l1"] = depth_l1
        terms["loss"] = loss
        return loss, terms, output

    def _background(self) -> torch.Tensor:
        if self.config.random_background:
            return torch.as_tensor(self.rng.uniform(0.0, 1.0, size=3), dtype=torch.float32, device=self.device)
        if self._fixed_background is None:
            self._fixed_background = torch.tensor(self.config.background, dtype=torch.float32, device=self.device)
        return self._fixed_background

    def step(self, view_index: int | None = None) -> dict[str, float]:
        """One optimisation step on one frame (default: the next in the epoch's permutation).

        Returns the loss terms (floats), the frame index, the model size and what the strategy
        did (cloned / split / pruned counts).
        """
        return self._to_host([self._step(view_index)])[0]

    def _step(self, view_index: int | None) -> tuple[dict, dict]:
        """One step; the loss terms stay on the device (see _to_host)."""
        index = self.next_view_index() if view_index is None else int(view_index)
        if not 0 <= index < len(self.views):
            raise ValueError(f"view_index: expected 0..{len(self.views) - 1}, got {view_index}")
        view = self.views[index]
        self._update_learning_rate()
        stats, terms, output = self._optimise(view)
        self.step_count += 1
        self.last_output = output
        return terms, dict(view=index, num_gaussians=len(self.model), cloned=stats.cloned, split=stats.split,
                           pruned=stats.pruned)

    @staticmethod
    def _to_host(pending: list[tuple[dict, dict]]) -> list[dict[str, float]]:
        """The results of several steps with one device-to-host copy for all their loss terms."""
        if not pending:
            return []
        values = torch.stack([value.float() for terms, _ in pending for value in terms.values()]).tolist()
        results, at = [], 0
        for terms, meta in pending:
            result = dict(zip(terms, values[at:at + len(terms)]))
            at += len(terms)
            result.update(meta)
            results.append(result)
        return results

    def _optimise(self, view: TrainView) -> tuple[RefineStats, dict, object]:
        if len(self.model) == 0:
            raise ValueError("model: no Gaussians to train")
        step = self.step_count
        background = self._background()
        loss, terms, output = self.loss(view, background)
        self.strategy.step_pre_backward(self.model, self.strategy_state, step, output, view.camera)
        loss.backward()
        stats = self.strategy.step_post_backward(self.model, self.optimizer, self.strategy_state, step)
        self.optimizer.step()
        # Frozen groups (config.optimize) get gradients too: clear every parameter's.
        for param in self.model.params().values():
            param.grad = None
        return stats, {k: v.detach() for k, v in terms.items()}, output

    def train(self, iterations: int) -> list[dict[str, float]]:
        """Run `iterations` steps; returns each step's result."""
        if iterations < 0:
            raise ValueError(f"iterations: expected >= 0, got {iterations}")
        # One host sync for the whole run instead of one per step (GPU launches queue ahead).
        return self._to_host([self._step(None) for _ in range(iterations)])

    # ----------------------------------------------------------------------------- evaluation

    @torch.no_grad()
    def render_frame(self, frame: PosedFrame):
        """Render the model at a frame's camera with the evaluation background (full SH degree)."""
        background = torch.tensor(self.config.background, dtype=torch.float32, device=self.device)
        return self.model.render(frame.camera, background=background)

    @torch.no_grad()
    def evaluate(self, frames: Sequence[PosedFrame]) -> tuple[float, float]:
        """Mean PSNR (dB) and SSIM of the renders (clamped to [0, 1]) against `frames`."""
        frames = list(frames)
        if not frames:
            raise ValueError("frames: expected at least one evaluation frame, got none")
        psnrs, ssims = [], []
        for frame in frames:
            rgb = self.render_frame(frame).rgb.clamp(0.0, 1.0)
            target = frame.rgb.to(self.device)
            psnrs.append(float(psnr(rgb, target)))
            ssims.append(float(ssim(rgb, target)))
        return float(np.mean(psnrs)), float(np.mean(ssims))
