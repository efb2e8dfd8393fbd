"""The semantic field f: R^3 -> R^l (hash grid + MLP) and its trainer, run jointly with the splat.

`SemanticField(lower, upper, out_dim, config, device, seed)` maps world points to embeddings:
points are normalised per axis to the unit cube of the bounds (nerfstudio's SceneBox
convention), encoded by the multi-resolution hash grid (vista.semantic.hashgrid, Warp kernels)
and decoded by a small ReLU MLP (torch). `embed(points)` evaluates it without gradients in
chunks and returns unit-norm embeddings.

`FieldTrainer(field, encoder, config, device, seed)` implements vista.splat.snapshot's
FeatureFieldTrainer: each `step(frames, rendered_depths)` samples pixels of the frames, lifts
them to 3D with the splat's rendered depth (the paper: points back-projected from the
predicted depth), looks up the encoder's dense features at those pixels (bilinear in the h x w
grid at the pixel centres) and takes `iterations` Adam steps on

    loss = mse_weight * ||f(p) - t||^2 + cosine_weight * (1 - cos(f(p), t)),

averaged over valid points. Its optimizer and learning rates (grid, MLP) are its own. The
targets (lift, bounds test, bilinear lookup, weight) are one Warp kernel per frame,
`distillation_targets` (vista_kernels/semantic_targets.py); `distillation_targets_torch` is its
torch twin (grid_sample), used with `FieldConfig.backend="torch"` and by the tests.

Decisions:
- "MSE" is the per-point squared L2 distance (summed over the l channels, averaged over
  points), so that for unit targets it is on the scale of 2 (1 - cos) instead of 1/l of it.
- Invalid samples (rendered depth <= 0 or non-finite, or the lifted point outside the field's
  bounds) keep their slot with weight 0 (fixed shapes, no host sync); their count is reported
  as `semantic_dropped` in the step's stats.
- Encoder features are computed once per frame and cached (LRU over `feature_cache` frames,
  keyed by frame identity while the cache holds the frame), as the paper encodes each
  incoming image once.
- The targets kernel runs on every device, the CPU included (why: docs/decisions.md,
  vista/semantic/field.py).
- `rendered_depths=None` falls back to each frame's sensor depth, for training without a splat.
- `embed` clamps points outside the bounds to the box (the grid's edge values); the first call
  that meets such points logs a warning, later ones log at DEBUG; the total is `field.outside_count`.
- The MLP is initialised from `seed` (torch's default Linear initialisation under a forked RNG)
  and the table uniform in [-1e-4, 1e-4] (Instant-NGP).
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from dataclasses import dataclass

import torch
import torch.nn.functional as F

import warp as wp

from vista_kernels import semantic_targets as target_kernels
from vista_kernels.camera import Pinhole
from vista import device as vista_device
from vista.config import to_config
from vista.checks import as_tensor, check_positive, check_shape
from vista.semantic.hashgrid import HashGridEncoding, HashGridLayout

log = logging.getLogger(__name__)


@dataclass
class FieldConfig:
    """Hash grid + MLP hyper-parameters (configs/semantic/default.yaml: field).

    Attributes:
        levels: L, hash-grid levels.
        features_per_level: F, features per level.
        log2_table_size: log2 T, rows per hashed level.
        base_resolution: N_min, cells per axis of the coarsest level.
        max_resolution: N_max, cells per axis of the finest level.
        hidden_dim: width of the MLP's hidden layers.
        hidden_layers: number of hidden layers (ReLU).
        backend: "warp" (kernels: hash grid and distillation targets) or "torch" (their twins,
            for checks).
    """

    levels: int = 16
    features_per_level: int = 2
    log2_table_size: int = 19
    base_resolution: int = 16
    max_resolution: int = 1024
    hidden_dim: int = 64
    hidden_layers: int = 2
    backend: str = "warp"


@dataclass
class TrainerConfig:
    """Semantic-field training hyper-parameters (configs/semantic/default.yaml: trainer).

    Attributes:
        rays_per_frame: pixels sampled per frame per step.
        iterations: Adam steps per splat step.
        grid_lr: learning rate of the hash table.
        mlp_lr: learning rate of the MLP.
        mse_weight: weight of the squared-distance term.
        cosine_weight: weight of the (1 - cosine) term.
        feature_cache: frames whose encoder features are kept (float32 h x w x l each: 7.4 MB for
            label-text at 640 x 480, patch 8, l = 384).
        embed_chunk: points per chunk in `embed`.
    """

    rays_per_frame: int = 4096
    iterations: int = 1
    grid_lr: float = 1e-2
    mlp_lr: float = 3e-3
    mse_weight: float = 1.0
    cosine_weight: float = 1.0
    feature_cache: int = 256
    embed_chunk: int = 1 << 18


class SemanticField(torch.nn.Module):
    """f: R^3 -> R^l over an axis-aligned box.

    Args:
        lower, upper: [3] world bounds (metres), upper > lower.
        out_dim: l, the embedding width (the encoder's `dim`).
        config: FieldConfig, a mapping of its fields (vista.config.to_config) or None.
        device: default vista.device.default().
        seed: seeds the table and MLP initialisation.
    """

    def __init__(
        self,
        lower,
        upper,
        out_dim: int,
        config: FieldConfig | dict | None = None,
        device: str | None = None,
        seed: int = 0,
    ):
        super().__init__()
        self.device = vista_device.resolve(device)
        self.config = to_config(FieldConfig, config, "semantic.field")
        if not isinstance(out_dim, int) or isinstance(out_dim, bool) or out_dim < 1:
            raise ValueError(f"out_dim: expected a positive int, got {out_dim!r}")
        lower = as_tensor(lower, "lower", (3,), device=self.device)
        upper = as_tensor(upper, "upper", (3,), device=self.device)
        if not bool((upper > lower).all()):
            raise ValueError(
                f"upper: expected upper > lower on every axis, got lower={lower.tolist()} upper={upper.tolist()}"
            )
        self.register_buffer("lower", lower)
        self.register_buffer("upper", upper)
        self.out_dim = out_dim
        cfg = self.config
        layout = HashGridLayout.create(
            cfg.levels, cfg.features_per_level, cfg.log2_table_size, cfg.base_resolution, cfg.max_resolution
        )
        self.encoding = HashGridEncoding(layout, device=self.device, seed=seed, backend=cfg.backend)
        if cfg.hidden_layers < 0 or cfg.hidden_dim < 1:
            raise ValueError(
                "field config: expected hidden_layers >= 0 and hidden_dim >= 1, "
                f"got {cfg.hidden_layers}, {cfg.hidden_dim}"
            )
        widths = [layout.output_dim] + [cfg.hidden_dim] * cfg.hidden_layers + [out_dim]
        layers: list[torch.nn.Module] = []
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(seed) + 1)
            for index in range(len(widths) - 1):
                layers.append(torch.nn.Linear(widths[index], widths[index + 1]))
                if index < len(widths) - 2:
                    layers.append(torch.nn.ReLU())
        self.mlp = torch.nn.Sequential(*layers).to(self.device)
        self.outside_count = 0

    def normalize(self, points: torch.Tensor) -> torch.Tensor:
        """World points [N, 3] -> unit-cube coordinates [N, 3] (per-axis box normalisation)."""
        return (points - self.lower) / (self.upper - self.lower)

    def inside(self, points: torch.Tensor) -> torch.Tensor:
        """[N] bool, points within the bounds."""
        return ((points >= self.lower) & (points <= self.upper)).all(dim=-1)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """Raw (unnormalised) embeddings [N, l] of world points [N, 3] (differentiable)."""
        return self.mlp(self.encoding(self.normalize(points)))

    @torch.no_grad()
    def embed(self, points, chunk: int = 1 << 18) -> torch.Tensor:
        """Unit-norm embeddings [M, l] of world points [M, 3] (numpy or torch), on the field's device."""
        points = as_tensor(points, "points", (None, 3), device=self.device)
        outside = int((~self.inside(points)).sum()) if points.shape[0] else 0
        if outside:
            # An online map calls this every replan with the whole splat: warn once, count always.
            first = self.outside_count == 0
            self.outside_count += outside
            log.log(logging.WARNING if first else logging.DEBUG,
                    "semantic field: %d of %d points lie outside the field bounds; clamped to the box%s",
                    outside, points.shape[0], " (later calls log at DEBUG; the total is in outside_count)" if first else "")
        out = torch.empty(points.shape[0], self.out_dim, device=self.device)
        for start in range(0, points.shape[0], chunk):
            out[start : start + chunk] = F.normalize(self(points[start : start + chunk]), dim=-1)
        return out


def bilinear_lookup(
    features: torch.Tensor, rows: torch.Tensor, cols: torch.Tensor, height: int, width: int
) -> torch.Tensor:
    """Features of a dense grid at pixel centres (torch; part of the targets' twin).

    Args:
        features: [h, w, l] grid whose cell (a, b) is centred at pixel ((b + 0.5) W / w, (a + 0.5) H / h).
        rows, cols: [R] integer pixel indices of an H x W image (sampled at (col + 0.5, row + 0.5)).

    Returns:
        [R, l], bilinear between cell centres, edge cells extended (border padding).
    """
    x = (cols.to(torch.float32) + 0.5) / width * 2.0 - 1.0
    y = (rows.to(torch.float32) + 0.5) / height * 2.0 - 1.0
    grid = torch.stack([x, y], dim=-1).view(1, 1, -1, 2)
    sampled = F.grid_sample(
        features.permute(2, 0, 1)[None], grid, mode="bilinear", padding_mode="border", align_corners=False
    )  # [1, l, 1, R]
    return sampled[0, :, 0, :].T


def backproject(
    depth: torch.Tensor, rows: torch.Tensor, cols: torch.Tensor, K: torch.Tensor, c2w: torch.Tensor
) -> torch.Tensor:
    """World points [R, 3] of pixels (rows, cols) at z-depth `depth` [R] (OpenCV camera, pixel centres)."""
    x = (cols.to(torch.float32) + 0.5 - K[0, 2]) / K[0, 0] * depth
    y = (rows.to(torch.float32) + 0.5 - K[1, 2]) / K[1, 1] * depth
    camera = torch.stack([x, y, depth], dim=-1)
    return camera @ c2w[:3, :3].T + c2w[:3, 3]


# Feature channels per thread of gather_distillation_targets by device type (None: all l, one
# thread per sample, as suits the CPU's one Warp thread). On a GPU, 1 puts a warp's loads and
# stores on 32 neighbouring channels.
CHANNELS_PER_THREAD = {"cpu": None, "cuda": 1}

_view = vista_device.warp_view


def distillation_targets(
    depth: torch.Tensor,
    pixels: torch.Tensor,
    features: torch.Tensor,
    K,
    c2w,
    lower: torch.Tensor,
    upper: torch.Tensor,
    *,
    out: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Distillation targets of R sampled pixels of one frame, in one Warp kernel
    (vista_kernels/semantic_targets.py; conventions there). Twin: `distillation_targets_torch`.

    Args:
        depth: [H, W] float32 rendered z-depth in metres (<= 0 or non-finite: invalid sample).
        pixels: [R] int32 (int64 is converted) flat pixel indices row * W + col in [0, H * W);
            an index outside gets weight 0, target 0 and point 0 (the trainer draws in range).
        features: [h, w, l] float32 dense image features.
        K: [3, 3] intrinsics and c2w: [4, 4] camera-to-world (OpenCV), read on the host (a
            PosedFrame keeps them on the CPU; CUDA tensors cost a host sync).
        lower, upper: [3] float32, the field's box (closed).
        out: optional contiguous float32 (points [R, 3], targets [R, l], weights [R]) to write.
            depth, pixels, features, lower, upper and out on one device.

    Returns:
        (points [R, 3]: world points, the camera centre where the depth is invalid;
         targets [R, l]: the features at the pixel centres; weights [R]: 1 valid, 0 invalid).
    """
    check_shape(depth, "depth", (None, None))
    check_shape(pixels, "pixels", (None,))
    check_shape(features, "features", (None, None, None))
    check_shape(lower, "lower", (3,))
    check_shape(upper, "upper", (3,))
    if 0 in features.shape or 0 in depth.shape:
        raise ValueError(
            f"depth, features: expected a non-empty image and grid, got {list(depth.shape)} and {list(features.shape)}"
        )
    if depth.dtype != torch.float32 or features.dtype != torch.float32:
        raise ValueError(f"depth, features: expected float32, got {depth.dtype} and {features.dtype}")
    if pixels.dtype not in (torch.int32, torch.int64):
        raise ValueError(f"pixels: expected int32 or int64 flat pixel indices, got {pixels.dtype}")
    device = depth.device
    if not (pixels.device == features.device == lower.device == upper.device == device):
        raise ValueError(
            "depth, pixels, features, lower, upper: expected one device, got "
            f"{[str(t.device) for t in (depth, pixels, features, lower, upper)]}"
        )
    count, channels = pixels.shape[0], features.shape[2]
    if out is None:
        out = (
            torch.empty(count, 3, device=device),
            torch.empty(count, channels, device=device),
            torch.empty(count, device=device),
        )
    points, targets, weights = out
    for tensor, name, shape in ((points, "out points", (count, 3)), (targets, "out targets", (count, channels)),
                                (weights, "out weights", (count,))):
        check_shape(tensor, name, shape)
        if tensor.dtype != torch.float32 or not tensor.is_contiguous() or tensor.device != device:
            raise ValueError(f"{name}: expected a contiguous float32 tensor on {device}")
    K = torch.as_tensor(K)
    c2w = torch.as_tensor(c2w)
    check_shape(K, "K", (3, 3))
    check_shape(c2w, "c2w", (4, 4))
    if count == 0:
        return points, targets, weights
    fx, _, cx, _, fy, cy, _, _, _ = K.detach().reshape(-1).tolist()
    frame = target_kernels.TargetFrame()
    camera = Pinhole()
    camera.fx, camera.fy, camera.cx, camera.cy = fx, fy, cx, cy
    camera.height, camera.width = depth.shape
    frame.camera = camera
    frame.c2w = wp.mat44(*c2w.detach().reshape(-1).tolist())
    frame.depth = _view(depth.contiguous())
    frame.features = _view(features.contiguous())
    frame.lower = _view(lower.contiguous().view(1, 3), wp.vec3)
    frame.upper = _view(upper.contiguous().view(1, 3), wp.vec3)
    pixels = pixels.to(torch.int32).contiguous()
    per_thread = min(CHANNELS_PER_THREAD[device.type] or channels, channels)
    name = vista_device.warp_device(device).alias
    with vista_device.torch_stream(name):
        wp.launch(
            target_kernels.gather_distillation_targets,
            dim=(count, (channels + per_thread - 1) // per_thread),
            inputs=[frame, _view(pixels, wp.int32), per_thread],
            outputs=[_view(points, wp.vec3), _view(targets), _view(weights)],
            device=name,
        )
    return points, targets, weights


def distillation_targets_torch(
    depth: torch.Tensor,
    pixels: torch.Tensor,
    features: torch.Tensor,
    K: torch.Tensor,
    c2w: torch.Tensor,
    lower: torch.Tensor,
    upper: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Torch twin of `distillation_targets` (torch ops, `grid_sample`): same arguments (all on one
    device, pixels in range) and the same (points, targets, weights), contiguous."""
    width = depth.shape[1]
    pixels = pixels.to(torch.int64)
    rows, cols = pixels // width, pixels % width
    z = depth.reshape(-1)[pixels]
    valid = torch.isfinite(z) & (z > 0)
    z = torch.where(valid, z, torch.zeros_like(z))
    world = backproject(z, rows, cols, K, c2w)
    valid = valid & ((world >= lower) & (world <= upper)).all(dim=-1)
    targets = bilinear_lookup(features, rows, cols, depth.shape[0], width).contiguous()
    return world, targets, valid.to(torch.float32)


class FieldTrainer:
    """Trains a SemanticField against an ImageEncoder's dense features (FeatureFieldTrainer).

    Args:
        field: the SemanticField; its out_dim must equal encoder.dim.
        encoder: the ImageEncoder whose features are distilled (e.g. "label-text", "clip").
        config: TrainerConfig, a mapping of its fields (vista.config.to_config) or None.
        device: default: the field's device.
        seed: seeds the pixel sampling.
    """

    def __init__(
        self,
        field: SemanticField,
        encoder,
        config: TrainerConfig | dict | None = None,
        device: str | None = None,
        seed: int = 0,
    ):
        self.device = vista_device.resolve(device if device is not None else field.device)
        if self.device != field.device:
            raise ValueError(f"device: expected the field's device {field.device!r}, got {self.device!r}")
        if int(encoder.dim) != field.out_dim:
            raise ValueError(
                f"encoder / field: feature dimension mismatch: the {getattr(encoder, 'name', type(encoder).__name__)} "
                f"encoder gives {encoder.dim}-d features, the field outputs {field.out_dim}-d; build the field with "
                f"out_dim={encoder.dim}"
            )
        self.config = to_config(TrainerConfig, config, "semantic.trainer")
        cfg = self.config
        for name in ("rays_per_frame", "iterations", "feature_cache", "embed_chunk"):
            check_positive(getattr(cfg, name), name)
        for name in ("grid_lr", "mlp_lr"):
            check_positive(getattr(cfg, name), name)
        if cfg.mse_weight < 0 or cfg.cosine_weight < 0 or cfg.mse_weight + cfg.cosine_weight <= 0:
            raise ValueError(
                "mse_weight, cosine_weight: expected non-negative weights with a positive sum, "
                f"got {cfg.mse_weight}, {cfg.cosine_weight}"
            )
        self.field = field
        self.encoder = encoder
        self.optimizer = torch.optim.Adam(
            [
                {"params": [field.encoding.table], "lr": cfg.grid_lr, "eps": 1e-15},
                {"params": list(field.mlp.parameters()), "lr": cfg.mlp_lr},
            ],
            # One fused kernel for the whole (large, dense) table update on the GPU.
            fused=self.device.startswith("cuda"),
        )
        self.generator = torch.Generator(device=self.device).manual_seed(int(seed))
        self._cache: OrderedDict[int, tuple[object, torch.Tensor]] = OrderedDict()
        self.steps = 0

    def features_of(self, frame) -> torch.Tensor:
        """The encoder's dense features [h, w, l] of one frame (cached)."""
        key = id(frame)
        hit = self._cache.get(key)
        if hit is not None and hit[0] is frame:
            self._cache.move_to_end(key)
            return hit[1]
        features = self.encoder.encode(frame.rgb.to(self.device)[None], frame=frame)[0].contiguous()
        self._cache[key] = (frame, features)
        while len(self._cache) > self.config.feature_cache:
            self._cache.popitem(last=False)
        return features

    def sample(self, frames: list, rendered_depths: list | None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Training points [N, 3], target features [N, l] and weights [N] (0 = invalid sample)."""
        if not isinstance(frames, (list, tuple)) or not frames:
            raise ValueError("frames: expected a non-empty list of PosedFrames")
        if rendered_depths is not None and len(rendered_depths) != len(frames):
            raise ValueError(
                f"rendered_depths: expected {len(frames)} depth images (one per frame), got {len(rendered_depths)}"
            )
        count = self.config.rays_per_frame
        total = count * len(frames)
        points = torch.empty(total, 3, device=self.device)
        targets = torch.empty(total, self.field.out_dim, device=self.device)
        weights = torch.empty(total, device=self.device)
        lower, upper = self.field.lower, self.field.upper
        with vista_device.torch_stream(self.device):  # one stream scope for every frame's launch
            for index, frame in enumerate(frames):
                height, width = frame.height, frame.width
                depth = rendered_depths[index] if rendered_depths is not None else frame.depth
                if depth is None:
                    raise ValueError(f"frames[{index}]: no rendered depth given and the frame has no depth")
                depth = as_tensor(
                    depth, f"rendered_depths[{index}]", (height, width), device=self.device, finite=False
                )
                features = self.features_of(frame)
                pixels = torch.randint(
                    0, height * width, (count,), generator=self.generator, device=self.device, dtype=torch.int32
                )
                span = slice(index * count, (index + 1) * count)
                if self.field.config.backend == "warp":
                    distillation_targets(
                        depth, pixels, features, frame.K, frame.c2w, lower, upper,
                        out=(points[span], targets[span], weights[span]),
                    )
                else:
                    K, c2w = frame.K.to(self.device), frame.c2w.to(self.device)
                    points[span], targets[span], weights[span] = distillation_targets_torch(
                        depth, pixels, features, K, c2w, lower, upper
                    )
        return points, targets, weights

    def loss(
        self, points: torch.Tensor, targets: torch.Tensor, weights: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loss, mean squared distance, mean cosine) over the weighted points."""
        prediction = self.field(points)
        squared = ((prediction - targets) ** 2).sum(dim=-1)
        cosine = F.cosine_similarity(prediction, targets, dim=-1, eps=1e-8)
        total = weights.sum().clamp(min=1.0)
        mse = (weights * squared).sum() / total
        mean_cos = (weights * cosine).sum() / total
        loss = self.config.mse_weight * mse + self.config.cosine_weight * (1.0 - mean_cos)
        return loss, mse, mean_cos

    def step(self, frames: list, rendered_depths: list[torch.Tensor] | None) -> dict[str, float]:
        """One training round on `frames` lifted with `rendered_depths` ([H, W] each, detached).

        Returns:
            {"semantic_loss", "semantic_mse", "semantic_cosine", "semantic_points",
             "semantic_dropped"} of the last iteration.
        """
        points, targets, weights = self.sample(frames, rendered_depths)
        self.field.train()
        for _ in range(self.config.iterations):
            loss, mse, cosine = self.loss(points, targets, weights)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
        self.steps += 1
        valid = weights.sum()
        values = torch.stack([loss.detach(), mse.detach(), cosine.detach(), valid, weights.numel() - valid]).tolist()
        keys = ("semantic_loss", "semantic_mse", "semantic_cosine", "semantic_points", "semantic_dropped")
        return dict(zip(keys, values))

    def embed(self, points) -> torch.Tensor:
        """Unit-norm embeddings [M, l] of world points [M, 3] (the MapSnapshot's features)."""
        self.field.eval()
        return self.field.embed(points, chunk=self.config.embed_chunk)


def make_field_trainer(
    lower,
    upper,
    encoder,
    field_config: FieldConfig | dict | None = None,
    trainer_config: TrainerConfig | dict | None = None,
    *,
    device: str | None = None,
    seed: int = 0,
) -> FieldTrainer:
    """A FieldTrainer for a new SemanticField over [lower, upper] sized to `encoder.dim`."""
    field = SemanticField(lower, upper, int(encoder.dim), field_config, device=device, seed=seed)
    return FieldTrainer(field, encoder, trainer_config, device=field.device, seed=seed)
