"""Densification and pruning (Inria 3DGS rules), kept out of the renderer.

Use:

    strategy = Strategy(StrategyConfig(), scene_extent=extent, seed=0)
    state = strategy.initial_state(model)
    for step in ...:
        output = model.render(camera)                          # camera: a Cameras of one camera
        strategy.step_pre_backward(model, state, step, output, camera)
        loss(output).backward()
        stats = strategy.step_post_backward(model, optimizer, state, step)   # may grow / prune
        optimizer.step(); optimizer.zero_grad(set_to_none=True)

`step_post_backward` reads the parameters' `.grad`, so it must run after `backward()` and before
the gradients are cleared; when it refines, the edited parameters are new tensors without a
gradient, which Adam skips for that one step (exactly as in Inria's loop, where densification
runs between backward and `optimizer.step()`).

Rules (Inria defaults; every number in `StrategyConfig`):
- Statistics (while `step < refine_stop`): for each Gaussian visible in the step's view, add the
  norm of its view-space 2D mean gradient in NDC units (pixel gradient x (W/2, H/2)), count the
  view, and keep the largest screen radius seen.
- Every `refine_every` steps in [refine_start, refine_stop): Gaussians whose mean gradient
  norm >= `grad_threshold` (0.0002) are cloned when their largest scale <= `percent_dense`
  x extent, else split into 2 samples drawn from the Gaussian itself with scales divided by 1.6
  (the original is removed). Then prune opacity < `prune_opacity` (0.005) and, once
  `step > reset_every` (or `prune_size_start`), screen radius > `prune_screen_size` px or largest scale >
  `prune_world_size` x extent. Statistics restart after each refinement.
- Every `reset_every` steps (3000; 0 = never) while `step < refine_stop`: opacities set to
  min(opacity, `reset_opacity`) and their Adam moments zeroed.

The view-space gradient is the gradient of the rasterizer's projected means (`means2d`, in
pixels, retained in the autograd graph; `radii` gives visibility and screen size), exactly
Inria's statistic. Fallback for a rasterizer whose output has no `means2d`, or whose `means2d`
receives no gradient (the dense torch twin returns a masked copy outside its render graph): the view-space
gradient is recovered from the 3D mean gradient g (world) as the least-squares pixel gradient
    g_px = (A A^T)^-1 A R g,   A = d(pixel)/d(camera point) = [[fx/z, 0, -fx x/z^2], [0, fy/z, -fy y/z^2]]
with R the world-to-camera rotation. When the loss depends on the mean only through its
projected position this equals the true 2D gradient exactly (g = R^T A^T g_px); the remaining
part of g (along the viewing ray: depth, sort order, covariance projection) is discarded.
In the fallback, visibility and screen radii are computed in torch as the rasterizer defines
them (EWA 2D covariance + 0.3 with the 1.3 x fov Jacobian clamp, radius ceil(3 sqrt(lambda_max)),
centre in front of `near`, 3-sigma box overlapping the image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from vista.cameras import Cameras
from vista.checks import check_positive
from vista.geometry import quat_to_rotmat
from vista.splat.inputs import one_camera, view_matrix
from vista.splat.model import GaussianModel

__all__ = [
    "StrategyConfig",
    "StrategyState",
    "RefineStats",
    "Strategy",
    "screen_radii",
    "pixel_gradients",
    "projection_jacobian",
]


@dataclass
class StrategyConfig:
    """Densify / prune schedule and thresholds (steps count from 0; sizes as named)."""

    refine_start: int = 500
    refine_stop: int | None = 15000  # None: keep refining forever (online mapping)
    refine_every: int = 100
    reset_every: int = 3000  # 0: never reset opacities
    grad_threshold: float = 0.0002  # NDC units, mean over views
    percent_dense: float = 0.01  # clone / split boundary, fraction of the scene extent
    split_samples: int = 2
    split_scale_divisor: float = 1.6  # = 0.8 * split_samples in Inria
    prune_opacity: float = 0.005
    prune_screen_size: float = 20.0  # pixels (screen radius); <= 0 disables
    prune_world_size: float = 0.1  # fraction of the scene extent; <= 0 disables
    prune_size_start: int | None = None  # size pruning from this step on (None: after the first reset, as Inria)
    reset_opacity: float = 0.01
    near: float = 0.01  # metres: Gaussians closer to the camera are not visible
    max_gaussians: int | None = None  # cap on the model size after densification (None: no cap)

    def __post_init__(self) -> None:
        if self.refine_every < 1:
            raise ValueError(f"refine_every: expected a positive number of steps, got {self.refine_every}")
        if self.reset_every < 0:
            raise ValueError(f"reset_every: expected >= 0 (0 = never), got {self.reset_every}")
        if self.split_samples < 1:
            raise ValueError(f"split_samples: expected >= 1, got {self.split_samples}")
        check_positive(self.grad_threshold, "grad_threshold")
        check_positive(self.split_scale_divisor, "split_scale_divisor")
        if not 0.0 < self.reset_opacity < 1.0:
            raise ValueError(f"reset_opacity: expected a value in (0, 1), got {self.reset_opacity}")


@dataclass
class StrategyState:
    """Per-Gaussian statistics between refinements (all on the model's device).

    Attributes:
        grad_sum: [N] sum over views of the NDC-space 2D mean gradient norm.
        count: [N] number of views in which the Gaussian was visible.
        max_radii: [N] largest screen radius seen (pixels).
        visible: [N] bool, visibility in the current step's view (set by step_pre_backward).
        means2d: [N, 2] the current render's projected means (gradient retained), or None.
        view: the current step's camera (a Cameras of one camera, where the caller keeps it), or None.
    """

    grad_sum: torch.Tensor
    count: torch.Tensor
    max_radii: torch.Tensor
    visible: torch.Tensor | None = None
    means2d: torch.Tensor | None = None
    view: Cameras | None = None

    def grow(self, count: int) -> None:
        """Append zero statistics for `count` Gaussians added to the end of the model."""
        device = self.grad_sum.device
        pad = torch.zeros(count, device=device)
        self.grad_sum = torch.cat([self.grad_sum, pad])
        self.count = torch.cat([self.count, pad])
        self.max_radii = torch.cat([self.max_radii, pad])
        self.visible = None
        self.means2d = None

    def resize(self, size: int) -> None:
        """Restart the statistics for `size` Gaussians."""
        device = self.grad_sum.device
        self.grad_sum = torch.zeros(size, device=device)
        self.count = torch.zeros(size, device=device)
        self.max_radii = torch.zeros(size, device=device)
        self.visible = None
        self.means2d = None


@dataclass
class RefineStats:
    """What one `step_post_backward` did (counts of Gaussians)."""

    cloned: int = 0
    split: int = 0
    pruned: int = 0
    reset_opacity: bool = False
    refined: bool = False
    extra: dict = field(default_factory=dict)


def _view_matrices(camera: Cameras, device: str) -> tuple[torch.Tensor, torch.Tensor]:
    """(viewmat [4, 4], K [3, 3]) of a one-camera Cameras on `device`; the view matrix is
    computed where the camera lies (a host camera: on the host) and then moved."""
    return view_matrix(camera).to(device), camera.K.to(device)


def _camera_points(means: torch.Tensor, viewmat: torch.Tensor) -> torch.Tensor:
    return means @ viewmat[:3, :3].T + viewmat[:3, 3]


def screen_radii(model: GaussianModel, camera: Cameras, near: float = 0.01) -> tuple[torch.Tensor, torch.Tensor]:
    """Screen radius (pixels) and visibility of every Gaussian in one camera (a Cameras of
    length 1), as the rasterizer defines them.

    Returns:
        (radii [N] float, 0 where invisible; visible [N] bool).
    """
    camera = one_camera(camera, "camera")
    viewmat, K = _view_matrices(camera, model.device)
    width, height = camera.size
    with torch.no_grad():
        means = model.means.detach()
        cam = _camera_points(means, viewmat)
        x, y, z = cam[:, 0], cam[:, 1], cam[:, 2]
        front = z > near
        zs = torch.where(front, z, torch.ones_like(z))
        fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        lim_x = 1.3 * 0.5 * width / fx
        lim_y = 1.3 * 0.5 * height / fy
        jac = torch.zeros(means.shape[0], 2, 3, device=means.device)
        jac[:, 0, 0] = fx / zs
        jac[:, 0, 2] = -fx * torch.clamp(x / zs, -lim_x, lim_x) / zs
        jac[:, 1, 1] = fy / zs
        jac[:, 1, 2] = -fy * torch.clamp(y / zs, -lim_y, lim_y) / zs
        q = model.normalized_quats().detach()
        rot = quat_to_rotmat(q, normalize=False)
        scales = model.scales().detach()
        m = rot * scales[:, None, :]
        cov_world = m @ m.transpose(1, 2)
        w = viewmat[:3, :3]
        t = jac @ w
        cov2d = t @ cov_world @ t.transpose(1, 2)
        a = cov2d[:, 0, 0] + 0.3
        b = cov2d[:, 0, 1]
        c = cov2d[:, 1, 1] + 0.3
        mid = 0.5 * (a + c)
        lam = mid + torch.sqrt(torch.clamp(mid * mid - (a * c - b * b), min=0.01))
        radius = torch.ceil(3.0 * torch.sqrt(lam))
        px = fx * x / zs + cx
        py = fy * y / zs + cy
        inside = (px + radius > 0) & (px - radius < width) & (py + radius > 0) & (py - radius < height)
        visible = front & inside & (a * c - b * b > 0)
        return torch.where(visible, radius, torch.zeros_like(radius)), visible


def projection_jacobian(means: torch.Tensor, viewmat: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """d(pixel)/d(world mean) [M, 2, 3] of a pinhole camera at world points `means` [M, 3]."""
    cam = _camera_points(means, viewmat)
    z = cam[:, 2]
    jac = torch.zeros(means.shape[0], 2, 3, device=means.device, dtype=means.dtype)
    jac[:, 0, 0] = K[0, 0] / z
    jac[:, 0, 2] = -K[0, 0] * cam[:, 0] / (z * z)
    jac[:, 1, 1] = K[1, 1] / z
    jac[:, 1, 2] = -K[1, 1] * cam[:, 1] / (z * z)
    return jac @ viewmat[:3, :3]


def pixel_gradients(mean_grads: torch.Tensor, pixel_jacobian: torch.Tensor) -> torch.Tensor:
    """Least-squares 2D (pixel) gradients [M, 2] from 3D mean gradients [M, 3] and the
    projection Jacobians J = d(pixel)/d(world mean) [M, 2, 3]: (J J^T)^-1 J g."""
    jg = (pixel_jacobian @ mean_grads[:, :, None])[:, :, 0]
    jjt = pixel_jacobian @ pixel_jacobian.transpose(1, 2)
    a, b, d = jjt[:, 0, 0], jjt[:, 0, 1], jjt[:, 1, 1]
    det = (a * d - b * b).clamp(min=1e-30)
    gx = (d * jg[:, 0] - b * jg[:, 1]) / det
    gy = (a * jg[:, 1] - b * jg[:, 0]) / det
    return torch.stack([gx, gy], dim=-1)


class Strategy:
    """Inria-style adaptive density control for a GaussianModel and its Adam optimizer."""

    def __init__(self, config: StrategyConfig | None = None, scene_extent: float = 1.0, seed: int = 0):
        self.config = config or StrategyConfig()
        check_positive(scene_extent, "scene_extent")
        self.scene_extent = float(scene_extent)
        self._seed = int(seed)
        self._generators: dict[str, torch.Generator] = {}

    def _generator(self, device: str) -> torch.Generator:
        if device not in self._generators:
            generator = torch.Generator(device=device)
            generator.manual_seed(self._seed)
            self._generators[device] = generator
        return self._generators[device]

    def initial_state(self, model: GaussianModel) -> StrategyState:
        """Zero statistics for the model's current size."""
        zeros = lambda: torch.zeros(len(model), device=model.device)  # noqa: E731
        return StrategyState(grad_sum=zeros(), count=zeros(), max_radii=zeros())

    def _collecting(self, step: int) -> bool:
        stop = self.config.refine_stop
        return stop is None or step < stop

    def step_pre_backward(
        self,
        model: GaussianModel,
        state: StrategyState,
        step: int,
        output,
        camera: Cameras,
    ) -> None:
        """Record this step's view: call after rendering `output` from `camera` (a Cameras of one
        camera; kept as given, so a host camera costs no transfer) and before backward.

        With a rasterizer output that carries `means2d` (in the autograd graph) and `radii`,
        the screen-space gradient is read from `means2d.grad` (Inria); otherwise, or when
        `means2d` receives no gradient, it is recovered from the 3D mean gradient (see the
        module docstring).
        """
        if state.grad_sum.shape[0] != len(model):
            raise ValueError(
                f"state: statistics for {state.grad_sum.shape[0]} Gaussians, model has {len(model)}; "
                "call state.resize after editing the model"
            )
        state.visible = None
        state.means2d = None
        state.view = None
        if not self._collecting(step):
            return
        state.view = one_camera(camera, "camera")
        means2d = getattr(output, "means2d", None)
        radii = getattr(output, "radii", None)
        if means2d is not None and radii is not None:
            if means2d.requires_grad:
                means2d.retain_grad()
                state.means2d = means2d
            with torch.no_grad():
                radii = radii.to(state.max_radii.dtype)
                visible = radii > 0
        else:
            radii, visible = screen_radii(model, camera, self.config.near)
        with torch.no_grad():
            state.max_radii = torch.maximum(state.max_radii, radii)
        state.visible = visible

    @torch.no_grad()
    def view_space_gradients(self, model: GaussianModel, state: StrategyState) -> torch.Tensor | None:
        """[N, 2] pixel-space mean gradients in the recorded view (zero rows for invisible
        Gaussians): `means2d.grad` when the rasterizer provided it, else the least-squares
        recovery from `means.grad`; None when there is no gradient."""
        visible = state.visible
        if visible is None or state.view is None:
            return None
        if state.means2d is not None and state.means2d.grad is not None:
            grad = state.means2d.grad
        elif model.means.grad is not None:
            viewmat, K = _view_matrices(state.view, model.device)
            means = model.means.detach()
            # Invisible rows may sit behind the camera: give them a harmless depth, mask after.
            rotation, translation = viewmat[:3, :3], viewmat[:3, 3]
            on_axis = (means.new_tensor([0.0, 0.0, 1.0]) - translation) @ rotation  # camera point (0, 0, 1)
            safe = torch.where(visible[:, None], means, on_axis)
            grad = pixel_gradients(model.means.grad, projection_jacobian(safe, viewmat, K))
        else:
            return None
        return torch.where(visible[:, None], grad, torch.zeros_like(grad))

    @torch.no_grad()
    def step_post_backward(
        self,
        model: GaussianModel,
        optimizer: torch.optim.Optimizer | None,
        state: StrategyState,
        step: int,
    ) -> RefineStats:
        """Accumulate this step's gradient statistics, then refine / reset when scheduled.

        Call after backward and before the optimizer step (the means must be those rendered).
        Outside refinement steps this runs without a host synchronisation.
        """
        stats = RefineStats()
        if not self._collecting(step):
            return stats
        g_px = self.view_space_gradients(model, state)
        if g_px is not None:
            width, height = state.view.size
            norms = torch.sqrt((g_px[:, 0] * 0.5 * width) ** 2 + (g_px[:, 1] * 0.5 * height) ** 2)
            state.grad_sum += norms
            state.count += state.visible.to(state.count.dtype)
        state.means2d = None
        cfg = self.config
        if step >= cfg.refine_start and step > 0 and step % cfg.refine_every == 0:
            stats = self.refine(model, optimizer, state, step)
        if cfg.reset_every > 0 and step > 0 and step % cfg.reset_every == 0:
            self.reset_opacities(model, optimizer)
            stats.reset_opacity = True
        return stats

    @torch.no_grad()
    def refine(
        self,
        model: GaussianModel,
        optimizer: torch.optim.Optimizer | None,
        state: StrategyState,
        step: int,
    ) -> RefineStats:
        """Clone, split and prune from the accumulated statistics, then restart them."""
        cfg = self.config
        extent = self.scene_extent
        count = len(model)
        mean_grad = state.grad_sum / state.count.clamp(min=1.0)  # 0 where never visible
        candidates = mean_grad >= cfg.grad_threshold
        max_scale = model.scales().detach().max(dim=1).values if count else torch.zeros(0, device=model.device)
        small = max_scale <= cfg.percent_dense * extent
        clone = candidates & small
        split = candidates & ~small
        if cfg.max_gaussians is not None:
            clone, split = self._cap(mean_grad, clone, split, count, cfg.max_gaussians, cfg.split_samples)
        n_clone, n_split = int(clone.sum()), int(split.sum())

        # Split samples are drawn before anything moves, from the Gaussians as they are now.
        params = model.params()
        new_rows = None
        if n_split:
            reps = cfg.split_samples
            scales = model.scales().detach()[split].repeat(reps, 1)
            rot = quat_to_rotmat(model.normalized_quats().detach()[split], normalize=False).repeat(reps, 1, 1)
            noise = torch.randn(scales.shape, device=model.device, generator=self._generator(model.device)) * scales
            new_rows = {
                name: param.detach()[split].repeat((reps,) + (1,) * (param.ndim - 1)) for name, param in params.items()
            }
            new_rows["means"] = new_rows["means"] + (rot @ noise[:, :, None])[:, :, 0]
            new_rows["log_scales"] = torch.log(scales / cfg.split_scale_divisor)
        if n_clone or n_split:
            # One append (one copy of every parameter and moment) for clones and samples.
            rows = {name: param.detach()[clone] for name, param in params.items()}
            if new_rows is not None:
                rows = {name: torch.cat([rows[name], new_rows[name]]) for name in rows}
            model.append(rows, optimizer)
        # Originals of the split Gaussians go; clones and split samples are appended after them.
        added = n_clone + n_split * cfg.split_samples
        remove = torch.cat([split, torch.zeros(added, dtype=torch.bool, device=model.device)])
        opacity = model.opacities().detach()
        prune = opacity < cfg.prune_opacity
        size_start = cfg.prune_size_start
        if size_start is None and cfg.reset_every > 0:
            size_start = cfg.reset_every
        if size_start is not None and step > size_start:
            radii = torch.cat([state.max_radii, torch.zeros(added, device=model.device)])
            if cfg.prune_screen_size > 0:
                prune |= radii > cfg.prune_screen_size
            if cfg.prune_world_size > 0:
                prune |= model.scales().detach().max(dim=1).values > cfg.prune_world_size * extent
        n_pruned = int((prune & ~remove).sum())
        if bool((remove | prune).any()):
            model.remove(remove | prune, optimizer)
        state.resize(len(model))
        return RefineStats(cloned=n_clone, split=n_split, pruned=n_pruned, refined=True)

    @staticmethod
    def _cap(
        score: torch.Tensor,
        clone: torch.Tensor,
        split: torch.Tensor,
        count: int,
        limit: int,
        samples: int,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Keep the highest-gradient candidates whose growth fits in `limit` Gaussians: a clone
        adds one, a split adds samples - 1."""
        budget = max(limit - count, 0)
        cost = torch.where(clone, 1.0, torch.where(split, float(samples - 1), 0.0))
        if float(cost.sum()) <= budget:
            return clone, split
        ranked = torch.where(clone | split, score, torch.full_like(score, -math.inf))
        order = torch.argsort(ranked, descending=True, stable=True)
        fits = torch.cumsum(cost[order], dim=0) <= budget
        keep = torch.zeros_like(clone)
        keep[order[fits]] = True
        return clone & keep, split & keep

    @torch.no_grad()
    def reset_opacities(self, model: GaussianModel, optimizer: torch.optim.Optimizer | None) -> None:
        """Opacity <- min(opacity, reset_opacity), Adam moments of the opacities zeroed."""
        if len(model) == 0:
            return
        model.set_opacities(torch.clamp(model.opacities().detach(), max=self.config.reset_opacity), optimizer)
