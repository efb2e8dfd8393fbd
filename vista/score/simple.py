"""Baselines that ignore the splat: random selection and uniform (farthest-point) coverage.

NeRF Director (CVPR 2024) found uniform coverage of the candidate poses hard to beat, so it is the
baseline every information metric should clear.

Decisions (the spec is silent):
- Camera distance for uniform coverage. For cameras a, b with centres p and unit optical axes
  (OpenCV +z) f,
      d(a, b) = ||p_a - p_b|| / L  +  angle_weight * acos(clamp(f_a . f_b, -1, 1)) / pi
  with L the diagonal of the axis-aligned box around every camera centre (training cameras and
  candidates), so both terms lie in [0, 1] whatever the scene's size; angle_weight = 1 by default
  (a camera on the other side of the room and a camera looking the other way count alike).
  L falls back to 1 when all centres coincide (pure rotation pools), where only angle matters.
- Coverage score of a candidate = min over the reference set (training cameras plus the views
  picked so far in this batch) of d. `select` is greedy farthest-point sampling: pick the
  highest-scoring candidate, add it to the reference set, repeat k times. With no training camera
  the first pick is the candidate farthest from the pool's centroid in the same metric.
- Random selection draws from a numpy Generator seeded once at construction, so a run's sequence
  of selections is a function of the seed; ties of `select` follow the Scorer rule.
"""

from __future__ import annotations

import numpy as np
import torch

from vista.cameras import Cameras
from vista.checks import check_positive
from vista.score.base import Scorer, ScoringState


def _centres_axes(c2w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """[B, 4, 4] OpenCV camera-to-world -> centres [B, 3], unit optical axes [B, 3] (float64)."""
    c2w = c2w.detach().double()
    axes = c2w[:, :3, 2]
    return c2w[:, :3, 3], axes / axes.norm(dim=1, keepdim=True).clamp_min(1e-12)


def camera_distance(
    centres_a: torch.Tensor,
    axes_a: torch.Tensor,
    centres_b: torch.Tensor,
    axes_b: torch.Tensor,
    scale: float,
    angle_weight: float = 1.0,
) -> torch.Tensor:
    """Pairwise camera distance (module docstring) between sets A [A, 3] and B [B, 3] -> [A, B]."""
    position = torch.cdist(centres_a, centres_b) / scale
    cosine = (axes_a @ axes_b.T).clamp(-1.0, 1.0)
    return position + angle_weight * torch.arccos(cosine) / np.pi


def scene_scale(*centres: torch.Tensor) -> float:
    """Diagonal of the bounding box of all given camera centres; 1 for a degenerate box."""
    points = torch.cat([c for c in centres if c.numel()], dim=0)
    diagonal = float((points.max(dim=0).values - points.min(dim=0).values).norm())
    return diagonal if diagonal > 1e-9 else 1.0


class RandomScorer(Scorer):
    """Uniformly random scores from a seeded numpy Generator (each call draws fresh values)."""

    name = "random"

    def __init__(self, seed: int | np.random.Generator = 0):
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    def score(self, state: ScoringState, candidates: Cameras) -> torch.Tensor:
        """[B] i.i.d. uniform scores on the candidates' device."""
        values = self.rng.random(len(candidates))
        return torch.as_tensor(values, dtype=torch.float32, device=candidates.c2w.device)


class UniformScorer(Scorer):
    """Farthest-point coverage of candidate positions and viewing directions.

    Args:
        angle_weight: weight of the (angle / pi) term against the scene-normalised distance.
    """

    name = "uniform"

    def __init__(self, angle_weight: float = 1.0):
        check_positive(angle_weight, "angle_weight")
        self.angle_weight = float(angle_weight)

    def _coverage(self, ref_p, ref_f, cand_p, cand_f, scale) -> torch.Tensor:
        if ref_p.shape[0] == 0:
            centroid_p = cand_p.mean(dim=0, keepdim=True)
            mean_f = cand_f.mean(dim=0, keepdim=True)
            norm = mean_f.norm()
            # A pool whose axes cancel has no mean direction; position alone then decides.
            centroid_f = mean_f / norm if norm > 1e-9 else cand_f[:1]
            weight = self.angle_weight if norm > 1e-9 else 0.0
            return camera_distance(cand_p, cand_f, centroid_p, centroid_f, scale, weight)[:, 0]
        return camera_distance(cand_p, cand_f, ref_p, ref_f, scale, self.angle_weight).min(dim=1).values

    def score(self, state: ScoringState, candidates: Cameras) -> torch.Tensor:
        """[B] distance of each candidate to its nearest training camera (module docstring)."""
        ref_p, ref_f = _centres_axes(state.train.c2w)
        cand_p, cand_f = _centres_axes(candidates.c2w)
        scale = scene_scale(ref_p, cand_p)
        scores = self._coverage(ref_p, ref_f, cand_p, cand_f, scale)
        return scores.float().to(candidates.c2w.device)

    def select(self, state: ScoringState, candidates: Cameras, k: int) -> list[int]:
        """Greedy farthest-point sampling of k candidates; ties break towards the lower index."""
        if k > len(candidates):
            raise ValueError(f"k: asked for {k} views from a pool of {len(candidates)}")
        ref_p, ref_f = _centres_axes(state.train.c2w)
        cand_p, cand_f = _centres_axes(candidates.c2w)
        scale = scene_scale(ref_p, cand_p)
        nearest = self._coverage(ref_p, ref_f, cand_p, cand_f, scale)
        self.last_scores = nearest.clone()
        picked: list[int] = []
        for _ in range(k):
            masked = nearest.clone()
            if picked:
                masked[picked] = -np.inf
            best = int(torch.argmax(masked))  # argmax returns the first maximum: lower index wins
            picked.append(best)
            new = camera_distance(cand_p, cand_f, cand_p[best : best + 1], cand_f[best : best + 1], scale, self.angle_weight)
            nearest = torch.minimum(nearest, new[:, 0])
        return picked
