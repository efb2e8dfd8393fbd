"""Query relevance of embeddings: LERF's pairwise softmax against canonical negatives, or cosine.

LERF (Kerr et al. 2023) scores an embedding phi against a query q and canonical negatives
n_1..n_k as

    relevance = min_j  exp(t cos(phi, q)) / (exp(t cos(phi, q)) + exp(t cos(phi, n_j)))
              = min_j  sigmoid(t (cos(phi, q) - cos(phi, n_j))),

with t = 10 (LERF's temperature: its pairwise softmax is taken over 10 * cosine) and the
negatives "object", "things", "stuff", "texture". Relevance lies in (0, 1); 0.5 means "as close
to the query as to the closest negative". mode="cosine" gives the raw cosine in [-1, 1].

Changing the query is a text-encoder call and a matrix product: the field, its embeddings and
the voxel map's stored features do not change.

Decisions: features and query / negatives are L2-normalised here (an all-zero feature gets
cosine 0 with everything); M = 0 features give an empty result. `voxel_relevance` is the one
per-voxel relevance of a VoxelMap (the map stores values, it computes none).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from vista import device as vista_device
from vista.checks import as_tensor, check_positive

CANONICAL_NEGATIVES = ("object", "things", "stuff", "texture")
LERF_TEMPERATURE = 10.0
MODES = ("lerf", "cosine")


def _device_of(value, device) -> str:
    if device is not None:
        return vista_device.resolve(device)
    if isinstance(value, torch.Tensor):
        return vista_device.resolve(value.device)
    return vista_device.default()


def relevance(
    features,
    query,
    negatives=None,
    *,
    mode: str = "lerf",
    temperature: float = LERF_TEMPERATURE,
    device: str | None = None,
) -> torch.Tensor:
    """Relevance of every feature for a query embedding.

    Args:
        features: [M, l] embeddings (points, voxels, pixels).
        query: [l] query embedding (from the encoder's text side).
        negatives: [k, l] canonical negative embeddings; required for mode="lerf", ignored for
            "cosine". Use `encode_query` to embed the query and the negatives together.
        mode: "lerf" (pairwise softmax, min over negatives) or "cosine".
        temperature: t of the pairwise softmax (LERF: 10).
        device: default: the features' device (numpy input: vista.device.default()).

    Returns:
        [M] float32: relevance in (0, 1) (lerf) or cosine in [-1, 1].
    """
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {list(MODES)}, got {mode!r}")
    device = _device_of(features, device)
    features = as_tensor(features, "features", (None, None), device=device)
    dim = features.shape[1]
    query = as_tensor(query, "query", device=device)
    if query.dim() != 1 or query.shape[0] != dim:
        raise ValueError(f"query: expected shape [{dim}] (the features' width), got {list(query.shape)}")
    if not bool(query.abs().sum() > 0):
        raise ValueError("query: expected a non-zero embedding")
    features = F.normalize(features, dim=-1)
    cos_query = features @ F.normalize(query, dim=0)  # [M]
    if mode == "cosine":
        return cos_query
    check_positive(temperature, "temperature")
    if negatives is None:
        raise ValueError(
            "negatives: mode='lerf' needs canonical negative embeddings [k, l] "
            f"(e.g. of {list(CANONICAL_NEGATIVES)}, see encode_query), or use mode='cosine'"
        )
    negatives = as_tensor(negatives, "negatives", device=device)
    if negatives.dim() != 2 or negatives.shape[1] != dim or negatives.shape[0] == 0:
        raise ValueError(f"negatives: expected shape [k, {dim}] with k >= 1, got {list(negatives.shape)}")
    cos_negatives = features @ F.normalize(negatives, dim=-1).T  # [M, k]
    pairwise = torch.sigmoid(temperature * (cos_query[:, None] - cos_negatives))
    return pairwise.min(dim=1).values


@dataclass
class Query:
    """An embedded open-vocabulary query.

    Attributes:
        text: the query as typed.
        positive: [l] unit embedding of the query.
        negatives: [k, l] unit embeddings of the canonical negatives.
        negative_texts: the negatives' phrases.
    """

    text: str
    positive: torch.Tensor
    negatives: torch.Tensor
    negative_texts: tuple[str, ...]

    def relevance(self, features, *, mode: str = "lerf", temperature: float = LERF_TEMPERATURE) -> torch.Tensor:
        """`relevance(features, self.positive, self.negatives, mode=..., temperature=...)`."""
        return relevance(features, self.positive, self.negatives, mode=mode, temperature=temperature)


def encode_query(text_encoder, text: str, negatives: Sequence[str] = CANONICAL_NEGATIVES) -> Query:
    """Embed a query and its canonical negatives with `text_encoder` in one batch.

    Raises ValueError for an empty query or an empty / non-string negative.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"query: expected a non-empty string, got {text!r}")
    negatives = tuple(negatives)
    if not negatives:
        raise ValueError("negatives: expected at least one canonical negative phrase")
    if text in negatives:
        raise ValueError(f"query: {text!r} is one of the canonical negatives {list(negatives)}")
    embeddings = text_encoder.encode([text, *negatives])
    return Query(text=text, positive=embeddings[0], negatives=embeddings[1:], negative_texts=negatives)


@dataclass(frozen=True)
class RelevanceConfig:
    """configs/semantic's `relevance`: `mode` ("lerf" or "cosine"), LERF's `temperature` and the
    canonical `negatives` (phrases, embedded with the query by `encode_query`)."""

    mode: str = "lerf"
    temperature: float = LERF_TEMPERATURE
    negatives: tuple[str, ...] = CANONICAL_NEGATIVES

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"relevance.mode: expected one of {list(MODES)}, got {self.mode!r}")
        t = self.temperature
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (math.isfinite(t) and t > 0):
            raise ValueError(f"relevance.temperature: expected a positive number, got {t!r}")
        if isinstance(self.negatives, str) or not self.negatives or not all(isinstance(n, str) and n.strip() for n in self.negatives):
            raise ValueError(f"relevance.negatives: expected non-empty phrases, got {list(self.negatives)!r}")


def voxel_relevance(
    voxel_map,
    query,
    negatives=None,
    *,
    mode: str = "lerf",
    temperature: float = LERF_TEMPERATURE,
) -> torch.Tensor:
    """Per-voxel relevance from the map's stored features, handed to `voxel_map.set_relevance`:
    the one relevance of a VoxelMap (the online mapper, the NBV scorer and the tests use it).

    Each voxel is scored by the direction of its mean feature (the sum of its points' features:
    the same direction without the division). A voxel whose features have no direction (no
    feature, or features that cancel) scores 0: it has no cosine to compare, and LERF would give
    it 0.5, as close to the query as to the negatives.

    Args:
        voxel_map: a vista.map VoxelMap (its `feature_sums` [N, l] of the occupied voxels, or
            None, and `set_relevance(values [N])`).
        query: a `Query` (its negatives are used) or a query embedding [l].
        negatives: [k, l] negatives when `query` is an embedding (mode="lerf").
        mode, temperature: as `relevance`.

    Returns:
        [N] the values set: LERF relevance in (0, 1), or cosine clamped at 0 (so irrelevant
        voxels never subtract from the semantic gain); 0 for voxels without a feature direction.
    """
    sums = voxel_map.feature_sums
    if sums is None:
        raise ValueError("voxel_map: the map has no features; integrate_points(..., features=...) first")
    if isinstance(query, Query):
        query, negatives = query.positive, query.negatives
    values = relevance(sums, query, negatives, mode=mode, temperature=temperature)
    if mode == "cosine":
        values = values.clamp(min=0.0)
    values = torch.where(sums.abs().sum(dim=1) > 0, values, torch.zeros_like(values))
    voxel_map.set_relevance(values)
    return values


def voxel_relevance_from_points(voxel_map, points, values) -> torch.Tensor:
    """Per-voxel relevance as the mean relevance of the points inside each occupied voxel.

    For maps built without features: compute point relevance (e.g. `relevance` of the
    snapshot's per-point features, or a label test) and hand the voxel means to
    `voxel_map.set_relevance`. Points are assigned to voxels by `voxel_map.locate`, the rule
    `integrate_points` uses.

    Args:
        voxel_map: a vista.map VoxelMap (uses `locate`, `num_occupied` and `set_relevance`).
        points: [M, 3] world points; points outside the grid or in unoccupied voxels are ignored.
        values: [M] their relevance.

    Returns:
        [N] the values set, in the order of `occupied_indices()`; occupied voxels without any
        of the points get 0.
    """
    device = vista_device.resolve(voxel_map.device)
    points = as_tensor(points, "points", (None, 3), device=device)
    values = as_tensor(values, "values", (points.shape[0],), device=device)
    slots = voxel_map.locate(points)
    keep = slots >= 0
    n = voxel_map.num_occupied
    sums = torch.zeros(n, device=device).index_add_(0, slots[keep], values[keep])
    counts = torch.zeros(n, device=device).index_add_(0, slots[keep], torch.ones_like(values[keep]))
    per_voxel = torch.where(counts > 0, sums / counts.clamp(min=1.0), torch.zeros_like(sums))
    voxel_map.set_relevance(per_voxel)
    return per_voxel
