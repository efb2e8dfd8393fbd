"""The offline dense "vision-language" encoder: ground-truth label images described in words.

    image = LabelTextEncoder(scene.labels, text_encoder=MiniLMTextEncoder(), patch_size=8)
    features = image.encode(rgb, frame=frames)   # [B, ceil(H / 8), ceil(W / 8), 384]

Every patch gets the mean of the text embeddings of its pixels' label descriptions (one-hot
labels, average-pooled over patches, times the embedding matrix), plus optional seeded Gaussian
noise, re-normalised: a stand-in for a dense vision-language encoder whose open-vocabulary
behaviour comes from the text model. `object_weight` w > 1 weighs object pixels w times the
structural ones (descriptions in `structural`, default vista.labels.STRUCTURAL_DESCRIPTIONS:
nothing, wall, floor, ceiling, door frame) in that mean: CLIP's patch features are
object-centric (the paper's stated limitation), so a patch a third covered by a ladder reads
mostly "ladder".

- Patches: h = ceil(H / patch_size), w = ceil(W / patch_size) via adaptive average pooling, so
  any image size works; with H, W multiples of the patch size each cell is exactly one patch.
- A patch whose labels are all missing from the table is an error (ValueError naming the ids),
  not a silent zero: the scene's label table must cover its label image.
- Noise is added before re-normalisation, sigma per channel relative to unit-norm features
  (sigma ~ 1/sqrt(l) perturbs a feature by about its own length); seeded per encoder, advancing
  with every call (same seed, same call sequence -> same features).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping

import torch
import torch.nn.functional as F

from vista import device as vista_device
from vista.checks import as_tensor
from vista.labels import DEFAULT_LABELS, STRUCTURAL_DESCRIPTIONS
from vista.semantic.encoders.base import ImageEncoder, TextEncoder, check_rgb
from vista.semantic.encoders.minilm import MiniLMTextEncoder

__all__ = ["LabelTextEncoder"]


def _label_descriptions(labels) -> dict[int, str]:
    """{id: description} from a LabelTable / Mapping[int, Label | str] / iterable of Labels."""
    if labels is None:
        labels = DEFAULT_LABELS
    items = labels.items() if isinstance(labels, Mapping) else ((label.id, label) for label in labels)
    table = {}
    for key, value in items:
        text = value if isinstance(value, str) else getattr(value, "description", None)
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"labels: id {key!r} needs a non-empty description, got {value!r}")
        if isinstance(key, bool) or not isinstance(key, int) or key < 0:
            raise ValueError(f"labels: ids must be non-negative ints, got {key!r}")
        table[int(key)] = text
    if not table:
        raise ValueError("labels: expected at least one label, got an empty table")
    return table


class LabelTextEncoder(ImageEncoder):
    """Offline dense "vision-language" features from ground-truth label images.

    Args:
        labels: the scene's label table (vista.labels.LabelTable, a mapping id -> Label or
            id -> description, or Labels); default vista.labels.DEFAULT_LABELS.
        text_encoder: the text model for the descriptions (default MiniLMTextEncoder on `device`).
        patch_size: pixels per patch side.
        object_weight: weight of an object pixel against a structural one in a patch's mean, >= 1.
        structural: the descriptions of the structural labels (weight 1 whatever object_weight);
            default vista.labels.STRUCTURAL_DESCRIPTIONS (nothing, wall, floor, ceiling, door frame).
        noise: std of Gaussian noise added per channel before re-normalisation (0 = none).
        seed: seeds the noise.
        device: default vista.device.default().
    """

    name = "label-text"

    def __init__(
        self,
        labels=None,
        *,
        text_encoder: TextEncoder | None = None,
        patch_size: int = 8,
        object_weight: float = 1.0,
        structural: Collection[str] | None = None,
        noise: float = 0.0,
        seed: int = 0,
        device: str | None = None,
    ):
        self.device = vista_device.resolve(device)
        if not isinstance(patch_size, int) or isinstance(patch_size, bool) or patch_size < 1:
            raise ValueError(f"patch_size: expected a positive int, got {patch_size!r}")
        if not (noise >= 0.0):
            raise ValueError(f"noise: expected a non-negative std, got {noise!r}")
        if isinstance(object_weight, bool) or not (isinstance(object_weight, (int, float)) and object_weight >= 1.0
                                                   and math.isfinite(object_weight)):
            raise ValueError(f"object_weight: expected a finite number >= 1, got {object_weight!r}")
        self.patch_size = patch_size
        self.object_weight = float(object_weight)
        self.structural = frozenset(STRUCTURAL_DESCRIPTIONS if structural is None else structural)
        self.noise = float(noise)
        self.seed = int(seed)
        self._text = text_encoder if text_encoder is not None else MiniLMTextEncoder(device=self.device)
        self.dim = self._text.dim
        self.descriptions = _label_descriptions(labels)
        self._generator = None
        self._embeddings = None  # [n, l], cached
        self._lookup = None  # [max_id + 1] label id -> embedding row, -1 when absent

    def text_encoder(self) -> TextEncoder:
        return self._text

    def grid_size(self, height: int, width: int) -> tuple[int, int]:
        return -(-height // self.patch_size), -(-width // self.patch_size)

    def label_embeddings(self) -> torch.Tensor:
        """[n, l] unit embeddings of the table's descriptions, in id order (computed once)."""
        if self._embeddings is None:
            ids = sorted(self.descriptions)
            self._embeddings = self._text.encode([self.descriptions[i] for i in ids]).to(self.device)
            lookup = torch.full((ids[-1] + 1,), -1, dtype=torch.int64)
            lookup[torch.tensor(ids)] = torch.arange(len(ids))
            self._lookup = lookup.to(self.device)
            self._pixel_weights = torch.tensor(
                [1.0 if self.descriptions[i] in self.structural else self.object_weight for i in ids],
                device=self.device,
            )
        return self._embeddings

    def encode(self, rgb, frame=None) -> torch.Tensor:
        """Dense features from the label image(s).

        Args:
            rgb: [B, H, W, 3] (or [H, W, 3]); only its size is used.
            frame: the frame(s) the images come from, with `labels` [H, W] int32: a PosedFrame,
                a list of B PosedFrames, or a label tensor [B, H, W] / [H, W].

        Returns:
            [B, h, w, l] float32, unit norm, h = ceil(H / patch_size), w = ceil(W / patch_size).
        """
        rgb = check_rgb(rgb, self.device)
        batch, height, width = rgb.shape[:3]
        labels = self._frame_labels(frame, batch, height, width)
        embeddings = self.label_embeddings()
        lookup = self._lookup
        too_big = labels > lookup.shape[0] - 1
        rows = torch.where(too_big, -1, lookup[labels.clamp(max=lookup.shape[0] - 1)])
        unknown = rows < 0
        if bool(unknown.any()):
            ids = torch.unique(labels[unknown]).tolist()
            raise ValueError(f"frame: labels: ids {ids} are not in the label table (ids {sorted(self.descriptions)})")
        one_hot = F.one_hot(rows, num_classes=embeddings.shape[0]).to(torch.float32)  # [B, H, W, n]
        if self.object_weight != 1.0:
            one_hot = one_hot * self._pixel_weights
        fractions = F.adaptive_avg_pool2d(one_hot.permute(0, 3, 1, 2), self.grid_size(height, width))
        if self.object_weight != 1.0:
            fractions = fractions / fractions.sum(1, keepdim=True)  # each patch's weights sum to 1
        features = torch.einsum("bnhw,nl->bhwl", fractions, embeddings)
        if self.noise > 0.0:
            if self._generator is None:
                self._generator = torch.Generator(device=self.device).manual_seed(self.seed)
            features = features + self.noise * torch.randn(
                features.shape, generator=self._generator, device=self.device
            )
        return F.normalize(features, dim=-1)

    def _frame_labels(self, frame, batch: int, height: int, width: int) -> torch.Tensor:
        if frame is None:
            raise ValueError("frame: the label-text encoder needs the frame(s) with a label image, got None")
        if isinstance(frame, torch.Tensor) or hasattr(frame, "__array__"):
            labels = as_tensor(frame, "frame: labels", device=self.device, dtype=torch.int64)
            if labels.dim() == 2:
                labels = labels[None]
        else:
            frames = list(frame) if isinstance(frame, (list, tuple)) else [frame]
            for index, item in enumerate(frames):
                if getattr(item, "labels", None) is None:
                    raise ValueError(f"frame[{index}]: expected a frame with a label image (labels), got none")
            labels = torch.stack([item.labels for item in frames]).to(device=self.device, dtype=torch.int64)
        if tuple(labels.shape) != (batch, height, width):
            raise ValueError(f"frame: labels: expected shape [{batch}, {height}, {width}], got {list(labels.shape)}")
        if bool((labels < 0).any()):
            raise ValueError("frame: labels: expected non-negative label ids")
        return labels
