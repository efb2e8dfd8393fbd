"""Online mapping: train the splat while RGB-D frames arrive, and publish MapSnapshots.

`StreamingTrainer` reads a `StreamingDataset` (vista.data.streaming). For every new frame it

1. renders the current model at the frame's camera and adds one isotropic Gaussian per selected
   pixel where the map does not explain the observation (SplaTAM's rule): rendered alpha <
   `alpha_threshold` (0.5), or the observed depth lies in front of the rendered expected depth
   (accumulated depth / alpha) by more than `depth_margin`;
2. runs `iterations_per_frame` training steps (Trainer.step: L1 + D-SSIM + depth L1, Adam,
   Inria densify / prune with the online schedule of `configs/splat/default.yaml`).

Driven synchronously, `poll()` does both for every frame that arrived since the last call and
returns; the same seed and the same sequence of `append` / `poll` calls give the same model on
one device. `start()` / `stop()` run the same loop in a background thread that keeps training
between frames (`train_when_idle`); `snapshot()` and `poll()` take a lock, so a snapshot is
consistent.

Decisions where the spec is silent:
- New Gaussians: selected pixels are every `add_stride`-th row and column with valid depth;
  each gets mean = the back-projected pixel, standard deviation `add_scale` x stride x depth /
  mean focal length (SplaTAM's projective scale for stride 1: one pixel's footprint), identity
  rotation, opacity `add_opacity` (SplaTAM 0.5), colour = the pixel's rgb (SH DC), higher SH
  bands and features zero. Frames must carry depth (ValueError otherwise).
- Training-frame sampling: each step draws, from the trainer's seeded generator, one of the
  `recent_window` newest frames with probability `recent_fraction` and otherwise any frame
  uniformly; the first step after a frame arrives always trains on that frame.
- Scene extent: max(1.1 x the camera centres' largest distance from their centroid, median
  observed depth of the first frame), updated as frames arrive (or fixed by `train.scene_extent`).
- The FeatureFieldTrainer gets, each step, [the trained frame] and [its rendered expected
  depth, detached]: accumulated depth / alpha where alpha > 0.5, else 0 (= no depth, the
  project's convention).
- The snapshot publishes every Gaussian (no opacity filter); `features` = the field trainer's
  embedding at the means, or None without a field trainer; cameras via
  `dataset.sample_poses(max_cameras, seed)`.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import numpy as np
import torch

from vista import device as vista_device
from vista.cameras import Cameras
from vista.data.frame import PosedFrame
from vista.data.streaming import StreamingDataset
from vista.splat.model import GaussianModel, backproject_depth, rgb_to_sh
from vista.splat.snapshot import FeatureFieldTrainer, MapSnapshot
from vista.splat.strategy import StrategyConfig
from vista.config import to_config
from vista.splat.trainer import TrainConfig, Trainer, scene_extent_of

__all__ = ["StreamingConfig", "StreamingTrainer", "PollResult", "online_train_config"]


def online_train_config() -> TrainConfig:
    """Training settings scaled for online use (`StreamingConfig.train`'s default):
    no learning-rate decay of the means, refinement forever every 100 steps from step 100,
    no opacity reset (it would blank the live map), size pruning from step 500."""
    return TrainConfig(
        lr_means_final=1.6e-4,
        init="depth",
        sh_degree=3,
        sh_degree_interval=500,
        strategy=StrategyConfig(refine_start=100, refine_stop=None, refine_every=100, reset_every=0, prune_size_start=500),
    )


@dataclass
class StreamingConfig:
    """Online mapping settings (see the module docstring)."""

    iterations_per_frame: int = 20
    recent_window: int = 4
    recent_fraction: float = 0.5
    min_frames: int = 1  # training starts once this many frames have arrived
    add_stride: int = 2
    add_scale: float = 1.0
    add_opacity: float = 0.5
    alpha_threshold: float = 0.5
    depth_margin: float = 0.1  # metres
    max_gaussians: int | None = None  # no new frame Gaussians beyond this model size
    train_when_idle: bool = True  # background thread: keep training between frames
    train: TrainConfig = field(default_factory=online_train_config)

    def __post_init__(self) -> None:
        for name in ("iterations_per_frame", "min_frames"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: expected >= 0, got {getattr(self, name)}")
        if self.recent_window < 1:
            raise ValueError(f"recent_window: expected >= 1, got {self.recent_window}")
        if not 0.0 <= self.recent_fraction <= 1.0:
            raise ValueError(f"recent_fraction: expected a value in [0, 1], got {self.recent_fraction}")
        if self.add_stride < 1:
            raise ValueError(f"add_stride: expected a positive integer, got {self.add_stride}")
        if not 0.0 < self.add_opacity < 1.0:
            raise ValueError(f"add_opacity: expected a value in (0, 1), got {self.add_opacity}")
        if not (self.add_scale > 0):
            raise ValueError(f"add_scale: expected a positive number, got {self.add_scale}")
        if self.depth_margin < 0:
            raise ValueError(f"depth_margin: expected >= 0 metres, got {self.depth_margin}")


@dataclass
class PollResult:
    """What one `poll()` did: frames integrated, Gaussians added per frame, steps run, the last
    step's loss terms."""

    new_frames: int = 0
    added: list[int] = field(default_factory=list)
    steps: int = 0
    last: dict = field(default_factory=dict)


class StreamingTrainer:
    """Online splat training from a growing StreamingDataset (see the module docstring)."""

    def __init__(
        self,
        dataset: StreamingDataset,
        config: StreamingConfig | dict | None = None,
        device: str | None = None,
        seed: int = 0,
        field_trainer: FeatureFieldTrainer | None = None,
    ):
        if not isinstance(dataset, StreamingDataset):
            raise ValueError(f"dataset: expected a StreamingDataset, got {type(dataset).__name__}")
        self.dataset = dataset
        self.config = to_config(StreamingConfig, config, "streaming")
        self.device = vista_device.resolve(device)
        self.seed = int(seed)
        self.field_trainer = field_trainer
        self.model = GaussianModel.empty(self.config.train.sh_degree, device=self.device)
        self.trainer: Trainer | None = None
        self.consumed = 0  # frames of the dataset integrated so far
        self.history: list[int] = []  # frame index trained on at every step
        self._first_depth = 1.0
        self._pending_new: int | None = None
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    # ----------------------------------------------------------------------------- integration

    @property
    def step_count(self) -> int:
        return 0 if self.trainer is None else self.trainer.step_count

    def _check_frame(self, frame: PosedFrame, index: int) -> None:
        if frame.depth is None:
            raise ValueError(f"dataset[{index}]: frame {frame.name!r} has no depth; the StreamingTrainer needs RGB-D frames")
        if self.trainer is not None:
            first = self.trainer.views[0]
            if (frame.height, frame.width) != (first.height, first.width):
                raise ValueError(
                    f"dataset[{index}]: expected a {first.height}x{first.width} image like the first frame, "
                    f"got {frame.height}x{frame.width}"
                )

    @torch.no_grad()
    def unmapped_pixels(self, frame: PosedFrame) -> torch.Tensor:
        """[H, W] bool: pixels with valid depth (on the add stride) that the current model does
        not explain: rendered alpha < alpha_threshold, or observed depth in front of the
        rendered expected depth by more than depth_margin."""
        cfg = self.config
        depth = frame.depth.to(self.device)
        stride_mask = torch.zeros_like(depth, dtype=torch.bool)
        stride_mask[:: cfg.add_stride, :: cfg.add_stride] = True
        valid = stride_mask & (depth > 0)
        if len(self.model) == 0:
            return valid
        output = self.model.render(frame.camera)
        alpha = output.alpha
        expected = output.depth / alpha.clamp(min=1e-6)
        silhouette = alpha < cfg.alpha_threshold
        in_front = (~silhouette) & (expected - depth > cfg.depth_margin)
        return valid & (silhouette | in_front)

    @torch.no_grad()
    def _add_gaussians(self, frame: PosedFrame) -> int:
        cfg = self.config
        mask = self.unmapped_pixels(frame)
        K = frame.K.to(self.device)
        points, index = backproject_depth(frame.depth.to(self.device), K, frame.c2w.to(self.device), mask)
        count = points.shape[0]
        if cfg.max_gaussians is not None and count > cfg.max_gaussians - len(self.model):
            # Near the cap: an evenly spaced subset of the selected pixels, not the top rows.
            budget = max(cfg.max_gaussians - len(self.model), 0)
            keep = torch.linspace(0, count - 1, budget, device=self.device).round().long()
            points, index, count = points[keep], index[keep], budget
        if count == 0:
            return 0
        depth = frame.depth.to(self.device).reshape(-1)[index]
        focal = 0.5 * (K[0, 0] + K[1, 1])
        sigma = (cfg.add_scale * cfg.add_stride * depth / focal).clamp(min=1e-7)
        colors = frame.rgb.to(self.device).reshape(-1, 3)[index]
        quats = torch.zeros(count, 4, device=self.device)
        quats[:, 0] = 1.0
        logit = math.log(cfg.add_opacity / (1.0 - cfg.add_opacity))
        rows = {
            "means": points,
            "quats": quats,
            "log_scales": torch.log(sigma)[:, None].repeat(1, 3),
            "opacity_logits": torch.full((count,), logit, device=self.device),
            "sh0": rgb_to_sh(colors.clamp(0.0, 1.0))[:, None, :],
            "shN": torch.zeros(count, self.model.shN.shape[1], 3, device=self.device),
        }
        optimizer = None if self.trainer is None else self.trainer.optimizer
        self.model.append(rows, optimizer)
        if self.trainer is not None:
            self.trainer.strategy_state.grow(count)
        return count

    def _integrate(self, frame: PosedFrame, index: int) -> int:
        """Add the frame's unmapped pixels as Gaussians and make it a training view."""
        self._check_frame(frame, index)
        added = self._add_gaussians(frame)
        if self.trainer is None:
            valid = frame.depth[frame.depth > 0]
            self._first_depth = float(valid.median()) if valid.numel() else 1.0
            self.trainer = Trainer(self.model, [frame], self.config.train, device=self.device, seed=self.seed)
        else:
            self.trainer.add_view(frame)
        if not self.config.train.scene_extent:
            poses = torch.stack([view.frame.c2w for view in self.trainer.views])
            self.trainer.set_extent(max(scene_extent_of(poses, 0.0), self._first_depth))
        self._pending_new = len(self.trainer.views) - 1
        return added

    # ----------------------------------------------------------------------------- training

    def _sample_view(self) -> int:
        """The next training frame (see the module docstring)."""
        if self._pending_new is not None:
            index, self._pending_new = self._pending_new, None
            return index
        count = len(self.trainer.views)
        rng = self.trainer.rng
        if rng.random() < self.config.recent_fraction:
            window = min(self.config.recent_window, count)
            return int(count - 1 - rng.integers(window))
        return int(rng.integers(count))

    def _train_step(self) -> dict:
        index = self._sample_view()
        result = self.trainer.step(index)
        self.history.append(index)
        if self.field_trainer is not None:
            output = self.trainer.last_output
            alpha = output.alpha.detach()
            depth = torch.where(alpha > 0.5, output.depth.detach() / alpha.clamp(min=1e-6), torch.zeros_like(alpha))
            terms = self.field_trainer.step([self.trainer.views[index].frame], [depth])
            numbers = {key: value for key, value in (terms or {}).items() if isinstance(value, (int, float, torch.Tensor))}
            result.update({f"field_{key}": float(value) for key, value in numbers.items()})
        return result

    def _ready(self) -> bool:
        return self.trainer is not None and len(self.trainer.views) >= max(self.config.min_frames, 1) and len(self.model) > 0

    def poll(self) -> PollResult:
        """Integrate every frame that arrived since the last call, training
        `iterations_per_frame` steps after each (once `min_frames` frames have arrived)."""
        result = PollResult()
        with self._lock:
            frames = self.dataset.frames()
            for index in range(self.consumed, len(frames)):
                result.added.append(self._integrate(frames[index], index))
                self.consumed = index + 1
                result.new_frames += 1
                if self._ready():
                    for _ in range(self.config.iterations_per_frame):
                        result.last = self._train_step()
                        result.steps += 1
        return result

    def train(self, iterations: int) -> list[dict]:
        """Extra training steps on the frames integrated so far (no new frames consumed)."""
        if iterations < 0:
            raise ValueError(f"iterations: expected >= 0, got {iterations}")
        with self._lock:
            if not self._ready():
                raise ValueError("train: no frames integrated yet (call poll() after frames arrive)")
            return [self._train_step() for _ in range(iterations)]

    # ----------------------------------------------------------------------------- background

    def start(self) -> None:
        """Run poll() (and idle training) in a background thread until `stop()`."""
        if self._thread is not None and self._thread.is_alive():
            raise RuntimeError("start: the background thread is already running")
        self._stop.clear()
        self._error = None
        self._thread = threading.Thread(target=self._loop, name="vista-streaming-trainer", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        try:
            while not self._stop.is_set():
                if len(self.dataset) > self.consumed:
                    self.poll()
                elif self.config.train_when_idle and self._ready():
                    with self._lock:
                        self._train_step()
                else:
                    self.dataset.wait_for(self.consumed + 1, timeout=0.05)
        except BaseException as error:  # surfaced by stop()
            self._error = error

    def stop(self, timeout: float | None = None) -> None:
        """Stop the background thread; re-raises an exception it died with."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        if self._error is not None:
            error, self._error = self._error, None
            raise RuntimeError("StreamingTrainer background thread failed") from error

    # ----------------------------------------------------------------------------- publishing

    @torch.no_grad()
    def snapshot(self, max_cameras: int = 20, seed: int | np.random.Generator = 0) -> MapSnapshot:
        """The map for the voxel grid: every Gaussian's mean, colour, opacity, semantic
        features (field trainer) and up to `max_cameras` training cameras."""
        if max_cameras < 1:
            raise ValueError(f"max_cameras: expected a positive number, got {max_cameras}")
        with self._lock:
            if self.trainer is None:
                raise ValueError("snapshot: no frames integrated yet (call poll() after frames arrive)")
            means = self.model.means.detach().clone()
            colors = self.model.colors().clone()
            opacities = self.model.opacities().detach().clone()
            features = None
            if self.field_trainer is not None:
                features = torch.as_tensor(self.field_trainer.embed(means)).to(self.device)
            first = self.trainer.views[0]
            c2w, _ = self.dataset.sample_poses(max_cameras, seed)
            cameras = Cameras(first.frame.K.clone(), c2w, first.width, first.height)  # checked on the host
            return MapSnapshot(means=means, colors=colors, opacities=opacities, features=features,
                               cameras=cameras.to(self.device))
