"""The two encoder interfaces, their input checks, and the offline environment.

`ImageEncoder.encode(rgb [B, H, W, 3], frame=None) -> [B, h, w, l]` gives an L2-normalised
dense feature grid (cell (a, b) covers the pixels of patch (a, b); its centre sits at pixel
coordinates ((b + 0.5) W / w, (a + 0.5) H / h), the convention `F.grid_sample(...,
align_corners=False)` uses); `TextEncoder.encode(texts) -> [n, l]` gives L2-normalised text
embeddings in the same space as the matching image encoder.
"""

from __future__ import annotations

import abc
import os
from collections.abc import Sequence

import torch
import torch.nn.functional as F

from vista.checks import as_tensor

__all__ = ["ImageEncoder", "TextEncoder", "check_rgb", "check_texts", "set_offline_environment"]

# USE_HUB_KERNELS=NO: transformers must not look for Hugging Face hub kernels (downloads).
_OFFLINE_ENV = {"HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1", "USE_HUB_KERNELS": "NO"}


def set_offline_environment() -> None:
    """Make Hugging Face libraries offline (no hub look-ups, no hub kernels) unless told otherwise."""
    for key, value in _OFFLINE_ENV.items():
        os.environ.setdefault(key, value)


class TextEncoder(abc.ABC):
    """Text -> L2-normalised embeddings [n, l] on `self.device`."""

    name: str = ""
    device: str
    dim: int

    @abc.abstractmethod
    def _encode(self, texts: list[str]) -> torch.Tensor:
        """Embeddings [n, l] of validated texts (any norm; `encode` normalises)."""

    def encode(self, texts: Sequence[str]) -> torch.Tensor:
        """Embed `texts`.

        Args:
            texts: non-empty list of non-empty strings.

        Returns:
            [n, l] float32, unit L2 norm, on `self.device`.
        """
        texts = check_texts(texts)
        with torch.no_grad():
            embeddings = self._encode(texts)
        return F.normalize(embeddings.to(device=self.device, dtype=torch.float32).clone(), dim=-1)


def check_texts(texts, name: str = "texts") -> list[str]:
    """Validate a list of query strings; a bare string is an error (it would embed characters)."""
    if isinstance(texts, str) or not isinstance(texts, Sequence):
        raise ValueError(f"{name}: expected a list of strings, got {type(texts).__name__}")
    if len(texts) == 0:
        raise ValueError(f"{name}: expected at least one string, got an empty list")
    for index, text in enumerate(texts):
        if not isinstance(text, str):
            raise ValueError(f"{name}[{index}]: expected a string, got {type(text).__name__}")
        if not text.strip():
            raise ValueError(f"{name}[{index}]: expected a non-empty query, got {text!r}")
    return list(texts)


class ImageEncoder(abc.ABC):
    """Images -> L2-normalised dense feature grids [B, h, w, l] on `self.device`."""

    name: str = ""
    device: str
    dim: int

    @abc.abstractmethod
    def encode(self, rgb, frame=None) -> torch.Tensor:
        """Dense features of `rgb` [B, H, W, 3] in [0, 1]; returns [B, h, w, l], unit norm."""

    @abc.abstractmethod
    def text_encoder(self) -> TextEncoder:
        """The text encoder whose embeddings live in this encoder's feature space."""

    @abc.abstractmethod
    def grid_size(self, height: int, width: int) -> tuple[int, int]:
        """(h, w) of the feature grid for an H x W image."""


def check_rgb(rgb, device: str) -> torch.Tensor:
    """rgb as float32 [B, H, W, 3] on `device` (a single [H, W, 3] image gets B = 1)."""
    rgb = as_tensor(rgb, "rgb", device=device)
    if rgb.dim() == 3:
        rgb = rgb[None]
    if rgb.dim() != 4 or rgb.shape[-1] != 3 or rgb.shape[1] == 0 or rgb.shape[2] == 0 or rgb.shape[0] == 0:
        raise ValueError(f"rgb: expected shape [B, H, W, 3] with B, H, W > 0, got {list(rgb.shape)}")
    return rgb
