"""Bayes' Rays (Goli et al., CVPR 2024) on a Gaussian splat: Laplace uncertainty of a deformation grid.

A zero-initialised deformation field over the scene box, one level with R = 2^lod vertices per
axis and trilinear interpolation, moves every Gaussian mean: mu_i' = mu_i + sum_c w_ic delta_c
(c the 8 corners of the cell holding mu_i). The Hessian diagonal of the photometric likelihood
at delta = 0 is

    H[v] = sum over training rays p, colour channels ch, offset components k of (dI_p,ch / d delta_v,k)^2
    sigma_v^2 = 1 / (H[v] / N + lambda),  N = number of training rays,  lambda = 1e-4 / R^3
    per Gaussian: u_i = log10 sqrt(sum_c w_ic^2 sigma_c^2)
    per ray: U = sum_i w_i u_i + (1 - sum_i w_i) * (-3), clipped to [-3, 6], scaled to [0, 1]

U is rendered through the splat as a one-channel feature (weights w_i of the compositing); the
candidate's score is the mean of U over its image.

Decisions:
- Per-pixel gradients. dI/d delta_v = sum_i w_iv dI/d mu_i, so the exact H[v] needs the per-pixel
  sum over the Gaussians sharing vertex v before squaring. The product path uses the rasterizer's
  Fisher backward (per-pixel squared gradients per Gaussian mean, Σ_p g_pi^2) and drops the
  cross terms between different Gaussians of the same vertex:
      H[v] ~= sum_i w_iv^2 sum_{p, ch, k} (dI_p,ch / d mu_i,k)^2.
  It is exact when, at every pixel, at most one Gaussian touching v has a non-zero gradient;
  with many overlapping Gaussians per cell it underestimates H (the cross terms of same-sign
  gradients), i.e. it is conservative about certainty. `exact=True` computes the true H by
  autograd through the dense torch twin (one backward per pixel): small sizes only, for checks.
- Per-channel squares: the renderer's Fisher diagonal squares the channel-summed gradient, so
  H is accumulated from three passes, each with the colours (and background) of one channel
  only; the sum of the three squared gradients is the per-channel sum the method defines.
- Colours are the splat's SH evaluated at the training view and held fixed: the deformation moves
  geometry, not the view direction fed to SH (as Bayes' Rays perturbs sample positions and not
  view directions).
- Empty rays are certain. A ray that meets no Gaussian takes the floor (-3), as in the method;
  on a splat grown from depth, unexplored space has no Gaussians, so the score rewards views of
  what is already mapped (measured: docs/decisions.md, vista/score/bayesrays.py). Kept as the
  method defines it.
- Scene box: the axis-aligned box of the Gaussian means, padded by 1% of its diagonal (and at
  least 1e-3 m) so that every mean lies strictly inside; Gaussians are assigned once per scoring.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from vista.cameras import Cameras
from vista.score.base import Scorer, ScoringState
from vista.score.fisherrf import default_fisher, model_inputs

LOG_FLOOR = -3.0
LOG_CEIL = 6.0


@dataclass
class DeformationGrid:
    """Trilinear assignment of points to a grid of R^3 vertices over a box.

    Attributes:
        lower, upper: [3] box corners (metres).
        resolution: R, vertices per axis (>= 2).
        corners: [N, 8] int64 flat vertex index of each point's 8 cell corners.
        weights: [N, 8] trilinear weights (sum to 1 per point).
    """

    lower: torch.Tensor
    upper: torch.Tensor
    resolution: int
    corners: torch.Tensor
    weights: torch.Tensor

    @property
    def vertex_count(self) -> int:
        return self.resolution**3

    @classmethod
    def build(cls, points: torch.Tensor, resolution: int) -> "DeformationGrid":
        """Box around `points` [N, 3] (module docstring) and the trilinear corners / weights."""
        if resolution < 2:
            raise ValueError(f"resolution: expected at least 2 vertices per axis, got {resolution}")
        points = points.detach().float()
        if points.shape[0] == 0:
            raise ValueError("points: expected at least one Gaussian mean to span the grid")
        lo, hi = points.min(dim=0).values, points.max(dim=0).values
        pad = max(0.01 * float((hi - lo).norm()), 1e-3)
        lower, upper = lo - pad, hi + pad
        return cls.assign(points, lower, upper, resolution)

    @classmethod
    def assign(cls, points: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor, resolution: int) -> "DeformationGrid":
        """Corners and weights of `points` inside the given box (points outside are clamped to it)."""
        cells = resolution - 1
        pos = (points - lower) / (upper - lower) * cells
        base = torch.clamp(torch.floor(pos), 0, cells - 1)
        frac = torch.clamp(pos - base, 0.0, 1.0)
        base = base.long()
        offsets = torch.tensor([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)], device=points.device)
        idx = base[:, None, :] + offsets[None, :, :]  # [N, 8, 3]
        corners = (idx[..., 0] * resolution + idx[..., 1]) * resolution + idx[..., 2]
        w = torch.where(offsets[None].bool(), frac[:, None, :], 1.0 - frac[:, None, :]).prod(dim=-1)
        return cls(lower, upper, resolution, corners, w)

    def displace(self, points: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
        """points + trilinear(offsets) for vertex offsets [R^3, 3] (differentiable in offsets)."""
        return points + (self.weights[..., None] * offsets[self.corners]).sum(dim=1)


def _view_colors(inputs: dict, camera: Cameras) -> torch.Tensor:
    from vista.splat.inputs import view_matrix
    from vista.splat.sh import sh_to_color

    viewmat = view_matrix(camera)
    rot, trans = viewmat[:3, :3], viewmat[:3, 3]
    dirs = inputs["means"] - (-(rot.T @ trans))
    dirs = dirs / dirs.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    return sh_to_color(inputs["sh_degree"], inputs["colors"], dirs).detach()


class BayesRaysScorer(Scorer):
    """Bayes' Rays spatial uncertainty rendered at candidate views (module docstring).

    Args:
        lod: grid resolution 2^lod vertices per axis (Bayes' Rays default 8).
        exact: exact per-pixel Hessian through the dense torch twin (tiny sizes only).
        fisher: Fisher-diagonal function (default `default_fisher()`).
        rasterizer: renderer for the uncertainty image (default the model's).
    """

    name = "bayesrays"

    def __init__(self, lod: int = 8, exact: bool = False, fisher: Callable | None = None, rasterizer: Callable | None = None):
        if not isinstance(lod, int) or not 1 <= lod <= 10:
            raise ValueError(f"lod: expected an integer in 1..10 (grid 2^lod per axis), got {lod!r}")
        self.lod = lod
        self.resolution = 2**lod
        self.regularizer = 1e-4 / float(self.resolution) ** 3
        self.exact = bool(exact)
        self.fisher = fisher or default_fisher()
        self.rasterizer = rasterizer

    # ------------------------------------------------------------------------------ Hessian

    def hessian(self, state: ScoringState, grid: DeformationGrid | None = None) -> tuple[torch.Tensor, DeformationGrid, int]:
        """(H [R^3], the grid, N rays) accumulated over the training cameras."""
        inputs = model_inputs(state.model)
        grid = grid or DeformationGrid.build(inputs["means"], self.resolution)
        train = state.train
        per_gaussian = torch.zeros(inputs["means"].shape[0], device=inputs["means"].device)
        hessian = torch.zeros(grid.vertex_count, device=inputs["means"].device)
        for index in range(len(train)):  # one camera per rasterizer call
            camera = train[index].to(inputs["means"].device)
            if self.exact:
                hessian += self._exact_view_hessian(inputs, grid, camera)
            else:
                per_gaussian += self._mean_fisher(inputs, camera)
        if not self.exact:
            hessian.index_add_(0, grid.corners.reshape(-1), (grid.weights.square() * per_gaussian[:, None]).reshape(-1))
        rays = len(train) * train.width * train.height
        return hessian, grid, rays

    def _mean_fisher(self, inputs: dict, camera: Cameras) -> torch.Tensor:
        """[N] sum over pixels, channels and components of (dI / d mu_i)^2 for one camera."""
        colors = _view_colors(inputs, camera)
        device = colors.device
        total = torch.zeros(colors.shape[0], device=device)
        for channel in range(3):
            mask = torch.zeros(3, device=device)
            mask[channel] = 1.0
            diag = self.fisher(
                inputs["means"], inputs["quats"], inputs["scales"], inputs["opacities"], colors * mask, camera,
                background=torch.zeros(3, device=device),
            )
            total += diag["means"].sum(dim=1)
        return total

    def _exact_view_hessian(self, inputs: dict, grid: DeformationGrid, camera: Cameras) -> torch.Tensor:
        from vista.splat.reference import rasterize_reference

        colors = _view_colors(inputs, camera)
        offsets = torch.zeros(grid.vertex_count, 3, device=colors.device, requires_grad=True)
        means = grid.displace(inputs["means"], offsets)
        image = rasterize_reference(
            means, inputs["quats"], inputs["scales"], inputs["opacities"], colors, camera,
        ).rgb.reshape(-1)
        eye = torch.eye(image.numel(), device=image.device)
        (grads,) = torch.autograd.grad(image, offsets, grad_outputs=eye, is_grads_batched=True)
        return grads.square().sum(dim=(0, 2))

    # ------------------------------------------------------------------------------ scoring

    def gaussian_uncertainty(self, state: ScoringState) -> torch.Tensor:
        """[N] per-Gaussian log10 sigma (before the per-ray clipping)."""
        hessian, grid, rays = self.hessian(state)
        variance = 1.0 / (hessian / rays + self.regularizer)
        return 0.5 * torch.log10((grid.weights.square() * variance[grid.corners]).sum(dim=1))

    def images(self, state: ScoringState, candidates: Cameras) -> torch.Tensor:
        """[B, H, W] uncertainty images in [0, 1] at the candidates."""
        model = state.model
        log_sigma = self.gaussian_uncertainty(state)
        rasterize = self.rasterizer or model.rasterizer
        inputs = model_inputs(model)
        out = []
        for b in range(len(candidates)):
            render = rasterize(
                inputs["means"], inputs["quats"], inputs["scales"], inputs["opacities"], inputs["colors"],
                candidates[b].to(log_sigma.device), sh_degree=inputs["sh_degree"], features=log_sigma[:, None],
            )
            ray = render.features[..., 0] + (1.0 - render.alpha) * LOG_FLOOR
            out.append((ray.clamp(LOG_FLOOR, LOG_CEIL) - LOG_FLOOR) / (LOG_CEIL - LOG_FLOOR))
        if not out:
            return torch.zeros(0, candidates.height, candidates.width, device=log_sigma.device)
        return torch.stack(out).detach()

    def score(self, state: ScoringState, candidates: Cameras) -> torch.Tensor:
        """[B] mean uncertainty over each candidate's image."""
        return self.images(state, candidates).mean(dim=(1, 2))


__all__ = ["BayesRaysScorer", "DeformationGrid", "LOG_CEIL", "LOG_FLOOR"]
