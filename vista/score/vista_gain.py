"""VistaScorer: VISTA's view-diversity gain as the next-best-view `Scorer` (paper Sec. IV-C).

It keeps a VoxelMap of the current splat and its training cameras in `state.extras` and scores
candidates by G_I (plus c-weighted semantics when asked; the gain itself is vista/score/gain.py);
with `batch_aware=True` its `select` counts each pick of a round as seen before scoring the next
(vista/score/pending.py); `coverage` reports how much of the test views' unobserved space a
round's picks look at (vista/map/coverage.py).

Decisions where the spec is silent:
- The scorer's grid covers the points' bounding box grown on every side by `padding` times its
  longest side (the authors use the object's bounding box); without a voxel size, the longest
  side of that box gets `resolution` voxels (default 100, the authors' 100^3).
- The cached map is updated recursively when only new training cameras arrive (the carving and
  the direction bit masks do not depend on camera order, so this equals a rebuild exactly) and
  rebuilt when the points change (fingerprint: count, sum and sum of squares of the means).
- Batch-aware selection (off by default: the paper scores every candidate against the training
  views alone and takes the top k): k rounds of scoring every candidate in one launch, picking
  the best not yet picked (ties as `tie_break`, one draw per pick) and adding it to a
  PendingViews. Its first pick and `last_scores` equal the paper's; with k = 1 the whole
  selection does. Only G_I changes; the semantic gain G_S is the paper's.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch

from vista.cameras import Cameras
from vista.checks import as_tensor, check_positive
from vista.map.coverage import UnobservedCoverage, unobserved_coverage
from vista.map.voxel_map import VoxelMap
from vista.score.base import Scorer, ScoringState, top_k
from vista.score.gain import image_gains
from vista.score.pending import PendingViews

_CACHE_KEY = "vista_map"
log = logging.getLogger(__name__)


@dataclass
class _Cached:
    vmap: VoxelMap
    fingerprint: tuple
    cameras: torch.Tensor  # [n, 4, 4] training poses already integrated
    K: torch.Tensor
    size: tuple[int, int]
    config: tuple  # the building scorer's parameters: another scorer's map is never reused


class VistaScorer(Scorer):
    """VISTA's geometric (and optionally semantic) gain of candidate cameras.

    Args:
        voxel_size: voxel side (m); None: longest side of the box / `resolution`.
        far: draw distance (m) for candidate rays (None: to the grid boundary).
        pixel_stride: stride of candidate rays; train_pixel_stride: of training rays (default same).
        semantic: add G_S to c * G_I (needs a relevance in the map, e.g. a MapSnapshot with features
            and `query`); default False scores G_I alone, as in the paper's NBV study.
        query: optional [l] query embedding: cosine relevance of the voxels' features
            (vista.semantic.voxel_relevance, clamped at 0).
        min_opacity: drop splat points below this opacity (MapSnapshot.opacities or the model's
            `opacities()`); 0 keeps every point. Default 0.3: an RGB-only splat's random
            initialisation (opacity 0.1, untouched where no training view looks) would otherwise
            fill the grid with occupied voxels no training ray reached (docs/nbv.md). When none
            passes, the map has no occupied voxel (free and unobserved space only, in the box of
            every point) and a warning says so.
        bounds: optional ([3], [3]) grid box instead of the points' bounding box.
        tie_break: "random" (default): equal gains in a seeded random order (G_I saturates at 1
            for every candidate that sees only unobserved space, and the lowest index would mean
            pool order, i.e. neighbouring frames); "index": the lowest index first.
        seed: seed or numpy Generator of the random tie order.
        batch_aware: in `select`, count each pick as seen (from its rays' directions, in the voxels
            they stop in, unobserved ones included) before scoring the next; default False is the
            paper's top-k of the gains.
    """

    name = "vista"

    def __init__(self, voxel_size: float | None = None, far: float | None = None, pixel_stride: int = 1, *,
                 resolution: int = 100, padding: float = 0.05, train_pixel_stride: int | None = None,
                 max_directions: int = 486, semantic: bool = False, c: float = 1.0, query=None,
                 min_opacity: float = 0.3, bounds=None, tie_break: str = "random",
                 seed: int | np.random.Generator = 0, batch_aware: bool = False, device=None):
        if tie_break not in ("random", "index"):
            raise ValueError(f"tie_break: expected 'random' or 'index', got {tie_break!r}")
        self.tie_break = (seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)) if tie_break == "random" else None
        if voxel_size is not None:
            check_positive(voxel_size, "voxel_size")
        if far is not None:
            check_positive(far, "far")
        if resolution <= 0:
            raise ValueError(f"resolution: expected a positive voxel count, got {resolution!r}")
        self.voxel_size = voxel_size
        self.far = far
        self.pixel_stride = pixel_stride
        self.train_pixel_stride = pixel_stride if train_pixel_stride is None else train_pixel_stride
        self.resolution = int(resolution)
        self.padding = float(padding)
        self.max_directions = max_directions
        self.semantic = semantic
        self.c = float(c)
        self.query = query
        self.min_opacity = float(min_opacity)
        self.bounds = bounds
        if not isinstance(batch_aware, bool):
            raise ValueError(f"batch_aware: expected true or false, got {batch_aware!r}")
        self.batch_aware = batch_aware
        self.device = device

    def _config(self) -> tuple:
        query = None if self.query is None else tuple(np.asarray(torch.as_tensor(self.query).cpu()).ravel().tolist())
        bounds = None if self.bounds is None else tuple(tuple(float(x) for x in b) for b in self.bounds)
        return (self.voxel_size, self.resolution, self.padding, self.max_directions, self.train_pixel_stride,
                self.min_opacity, bounds, query, self.device)

    # The points, colours, features and cameras the map is built from.
    def _sources(self, state: ScoringState):
        snapshot = state.extras.get("snapshot")
        if snapshot is not None:
            keep = torch.as_tensor(snapshot.opacities) >= self.min_opacity
            features = None if snapshot.features is None else snapshot.features[keep]
            return snapshot.means[keep], snapshot.means, snapshot.colors[keep], features, snapshot.cameras
        means = getattr(state.model, "means", None)
        if means is None:
            raise ValueError("state: expected state.model.means or a MapSnapshot in state.extras['snapshot']")
        every = means = means.detach()
        opacities = getattr(state.model, "opacities", None)  # GaussianModel.opacities(): [N] in (0, 1)
        if callable(opacities):
            opacities = opacities()
        if self.min_opacity > 0 and opacities is not None:
            means = means[opacities.detach().to(means.device) >= self.min_opacity]
        return means, every, None, None, state.train

    def voxel_map(self, state: ScoringState) -> VoxelMap:
        """The VoxelMap of `state` (built, updated with new training cameras, or rebuilt; cached)."""
        means, every, colors, features, cameras = self._sources(state)
        device = self.device
        source_device = str(means.device) if isinstance(means, torch.Tensor) else "cpu"
        means = as_tensor(means, "means", (None, 3), device=source_device)
        every = as_tensor(every, "means", (None, 3), device=source_device)
        if every.shape[0] == 0:
            raise ValueError("state: the model has no points (empty point cloud)")
        # No Gaussian opaque enough yet: a map of free and unobserved space only, in the box of
        # every Gaussian (a legal map; the short runs of the tests and the CPU demo meet it).
        # The fingerprint covers the points that set the box, which are the mapped ones unless
        # none is mapped; the mapped count tells the two cases apart.
        boxed = means if means.shape[0] else every
        b64 = boxed.double()
        fingerprint = (int(means.shape[0]), int(boxed.shape[0]), float(b64.sum()), float((b64 * b64).sum()))
        cameras = cameras.to("cpu")  # the cache compares the cameras on the host
        K, c2w, size = cameras.K, cameras.c2w, cameras.size
        cached: _Cached | None = state.extras.get(_CACHE_KEY)
        config = self._config()
        if (cached is not None and cached.config == config and cached.fingerprint == fingerprint and cached.size == size
                and torch.equal(cached.K, K) and c2w.shape[0] >= cached.cameras.shape[0]
                and torch.equal(c2w[: cached.cameras.shape[0]], cached.cameras)):
            done = cached.cameras.shape[0]
            if c2w.shape[0] > done:
                cached.vmap.integrate_cameras(cameras[done:], pixel_stride=self.train_pixel_stride)
                cached.cameras = c2w.clone()
            return cached.vmap
        if self.bounds is not None:
            lower, upper = (np.asarray(b, dtype=np.float64) for b in self.bounds)
        else:
            lo, hi = b64.min(0).values.cpu().numpy(), b64.max(0).values.cpu().numpy()
            margin = self.padding * np.maximum(hi - lo, 1e-3).max()
            lower, upper = lo - margin, hi + margin
        step = self.voxel_size or float(np.max(upper - lower)) / self.resolution
        vmap = VoxelMap(lower, upper, step, device=device, max_directions=self.max_directions)
        if means.shape[0]:
            vmap.integrate_points(means, colors, features)
        else:
            log.warning("VistaScorer: none of the %d Gaussians has opacity >= min_opacity=%g; the map has no "
                        "occupied voxels", every.shape[0], self.min_opacity)
        if self.query is not None and means.shape[0]:
            from vista.semantic.relevance import voxel_relevance

            voxel_relevance(vmap, self.query, mode="cosine")
        vmap.integrate_cameras(cameras, pixel_stride=self.train_pixel_stride)
        state.extras[_CACHE_KEY] = _Cached(vmap, fingerprint, c2w.clone(), K.clone(), size, config)
        return vmap

    def score(self, state: ScoringState, candidates: Cameras) -> torch.Tensor:
        """[B] G_I of each candidate (c * G_I + G_S when `semantic`)."""
        return self._score_map(self.voxel_map(state), candidates)

    def _score_map(self, vmap: VoxelMap, candidates: Cameras, pending: PendingViews | None = None) -> torch.Tensor:
        gains, semantics = image_gains(vmap, candidates, far=self.far, pixel_stride=self.pixel_stride, pending=pending)
        return self.c * gains + semantics if self.semantic else gains

    def select(self, state: ScoringState, candidates: Cameras, k: int) -> list[int]:
        """k candidates: the top k of `score` (paper), or batch-aware picks (`batch_aware`)."""
        if not self.batch_aware:
            return super().select(state, candidates, k)
        if k > len(candidates):
            raise ValueError(f"k: asked for {k} views from a pool of {len(candidates)}")
        vmap = self.voxel_map(state)
        pending = PendingViews(vmap)
        picked: list[int] = []
        for step in range(k):
            scores = self._score_map(vmap, candidates, pending).detach().double().cpu()
            if step == 0:
                self.last_scores = scores.clone()
            scores[picked] = -torch.inf
            best = top_k(scores, 1, self.tie_break)[0]
            picked.append(best)
            if step + 1 < k:
                pending.add(candidates[best], far=self.far, pixel_stride=self.pixel_stride)
        return picked

    def coverage(self, state: ScoringState, test: Cameras, picks: Cameras) -> UnobservedCoverage:
        """Share of the test views' pixels that end in unobserved voxels of `state`'s map, and how
        much of it the `picks` cover (vista/map/coverage.py; the scorer's far and pixel stride)."""
        return unobserved_coverage(self.voxel_map(state), test, picks, far=self.far, pixel_stride=self.pixel_stride)
