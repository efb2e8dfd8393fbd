"""CLIP image / text encoders from local weights, with dense MaskCLIP-style patch features.

Backends:
- "transformers" (default): a Hugging Face `CLIPModel` directory (config.json plus
  model.safetensors / pytorch_model.bin, as written by `save_pretrained`), and its tokenizer
  (CLIPTokenizer files) in the same directory for the text side. Needs no torchvision.
- "open_clip": an OpenCLIP ViT from a checkpoint file plus `model_name` (e.g. "ViT-B-16");
  imported lazily, as open_clip needs torchvision, which the CPU wheel set of this project lacks.

Dense features (MaskCLIP, Zhou et al. 2022, as used by F3RM): run the vision transformer up to
the input x of its last block; then, for every patch token, take the last block's value
embedding of LN1(x) through the attention's output projection, out_proj(v_proj(LN1(x))) -- the
attention output a token would get if it attended only to itself; no residual and no MLP --
followed by the vision tower's post-LayerNorm and the visual projection into the joint space.
That keeps each patch's own content (query-key attention in the last block is what pools every
token into the CLS summary) while staying in the space text embeddings live in.

Decisions:
- Input resolution: the image is resized (bilinear, antialiased) so its short side is the
  model's `image_size` (or `short_side`), both sides rounded to multiples of the patch size;
  position embeddings are interpolated (bicubic) to that grid. The grid is h = H_in / p,
  w = W_in / p patches.
- Normalisation: mean / std from `preprocessor_config.json` when the directory has one, else
  OpenAI CLIP's constants.
- Model and tokenizer are loaded once per (path, device, backend) and shared by the image and
  text encoders.
"""

from __future__ import annotations

import functools
import json
import math
import pathlib

import torch
import torch.nn.functional as F

from vista import device as vista_device
from vista.checks import check_positive
from vista.semantic.encoders.base import ImageEncoder, TextEncoder, check_rgb, set_offline_environment

OPENAI_MEAN = (0.48145466, 0.4578275, 0.40821073)
OPENAI_STD = (0.26862954, 0.26130258, 0.27577711)
BACKENDS = ("transformers", "open_clip")

__all__ = ["BACKENDS", "CLIPImageEncoder", "CLIPTextEncoder"]


def _check_path(path, backend: str) -> pathlib.Path:
    if path is None:
        raise ValueError("clip: path: expected the local CLIP weights (a directory or a checkpoint file), got None")
    path = pathlib.Path(path).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"clip: model weights not found at {path} (CLIP weights are never downloaded)")
    if backend == "transformers":
        if path.is_file():
            path = path.parent  # a weights file inside a save_pretrained directory
        if not (path / "config.json").exists():
            raise FileNotFoundError(
                f"clip: {path / 'config.json'} not found; expected a CLIPModel save_pretrained directory"
            )
    elif not path.is_file():
        raise FileNotFoundError(f"clip: expected an OpenCLIP checkpoint file at {path}, found a directory")
    return path


class _Loaded:
    """A loaded CLIP model with what both encoders need."""

    def __init__(self, model, tokenizer, mean, std, image_size, patch_size, context_length, backend):
        self.model = model
        self.tokenizer = tokenizer
        self.mean = mean
        self.std = std
        self.image_size = image_size
        self.patch_size = patch_size
        self.context_length = context_length
        self.backend = backend


@functools.cache
def _load(path: str, device: str, backend: str, model_name: str | None) -> _Loaded:
    set_offline_environment()
    if backend == "transformers":
        from transformers import CLIPModel

        model = CLIPModel.from_pretrained(path, local_files_only=True).to(device).eval()
        tokenizer = None
        vocab = pathlib.Path(path)
        if (vocab / "tokenizer.json").exists() or (vocab / "vocab.json").exists():
            from transformers import CLIPTokenizer

            tokenizer = CLIPTokenizer.from_pretrained(path, local_files_only=True)
        mean, std = OPENAI_MEAN, OPENAI_STD
        preprocessor = vocab / "preprocessor_config.json"
        if preprocessor.exists():
            settings = json.loads(preprocessor.read_text())
            mean = tuple(settings.get("image_mean", mean))
            std = tuple(settings.get("image_std", std))
        vision = model.config.vision_config
        return _Loaded(
            model, tokenizer, mean, std, int(vision.image_size), int(vision.patch_size),
            int(model.config.text_config.max_position_embeddings), backend,
        )
    try:
        import open_clip
    except ImportError as error:
        raise ImportError(
            "clip: backend='open_clip' needs the open_clip_torch package (and torchvision); "
            "use backend='transformers' with a CLIPModel directory instead"
        ) from error
    if not model_name:
        raise ValueError("clip: model_name: expected an OpenCLIP architecture name (e.g. 'ViT-B-16'), got none")
    model, _, _ = open_clip.create_model_and_transforms(model_name, pretrained=path, device=device)
    model.eval()
    visual = model.visual
    patch = visual.conv1.kernel_size[0]
    size = visual.image_size[0] if isinstance(visual.image_size, (tuple, list)) else int(visual.image_size)
    return _Loaded(
        model, open_clip.get_tokenizer(model_name), OPENAI_MEAN, OPENAI_STD, size, patch,
        int(getattr(model, "context_length", 77)), backend,
    )


def _first(output):
    """A transformer layer's hidden states whether it returns a tensor or a tuple."""
    return output[0] if isinstance(output, (tuple, list)) else output


def _pooled(output) -> torch.Tensor:
    """get_text_features / get_image_features output as a tensor across transformers versions."""
    if isinstance(output, torch.Tensor):
        return output
    return output.pooler_output


class CLIPImageEncoder(ImageEncoder):
    """Dense CLIP features (MaskCLIP value path, see the module docstring).

    Args:
        path: a CLIPModel save_pretrained directory (transformers) or a checkpoint file
            (open_clip). Missing -> FileNotFoundError naming it.
        backend: "transformers" or "open_clip".
        model_name: OpenCLIP architecture (open_clip backend only).
        short_side: input short side in pixels (default: the model's image_size).
        batch_size: images per forward pass.
        device: default vista.device.default().
    """

    name = "clip"

    def __init__(
        self,
        path=None,
        *,
        backend: str = "transformers",
        model_name: str | None = None,
        short_side: int | None = None,
        batch_size: int = 8,
        device: str | None = None,
    ):
        if backend not in BACKENDS:
            raise ValueError(f"clip: backend: expected one of {list(BACKENDS)}, got {backend!r}")
        self.device = vista_device.resolve(device)
        self.path = _check_path(path, backend)
        self.backend = backend
        self.model_name = model_name
        self._loaded = _load(str(self.path), self.device, backend, model_name)
        self.short_side = int(short_side) if short_side is not None else self._loaded.image_size
        check_positive(self.short_side, "short_side")
        self.batch_size = int(batch_size)
        check_positive(self.batch_size, "batch_size")
        model = self._loaded.model
        self.dim = int(model.config.projection_dim) if backend == "transformers" else int(model.visual.output_dim)

    @property
    def patch_size(self) -> int:
        return self._loaded.patch_size

    def text_encoder(self) -> CLIPTextEncoder:
        return CLIPTextEncoder(self.path, backend=self.backend, model_name=self.model_name, device=self.device)

    def input_size(self, height: int, width: int) -> tuple[int, int]:
        """(H_in, W_in) the image is resized to: short side `short_side`, multiples of the patch."""
        scale = self.short_side / min(height, width)
        patch = self.patch_size
        return (
            max(patch, int(round(height * scale / patch)) * patch),
            max(patch, int(round(width * scale / patch)) * patch),
        )

    def grid_size(self, height: int, width: int) -> tuple[int, int]:
        h_in, w_in = self.input_size(height, width)
        return h_in // self.patch_size, w_in // self.patch_size

    def encode(self, rgb, frame=None) -> torch.Tensor:
        """Dense features [B, h, w, l] (unit norm) of rgb [B, H, W, 3] in [0, 1]; `frame` unused."""
        rgb = check_rgb(rgb, self.device)
        height, width = rgb.shape[1:3]
        size = self.input_size(height, width)
        mean = torch.tensor(self._loaded.mean, device=self.device).view(1, 3, 1, 1)
        std = torch.tensor(self._loaded.std, device=self.device).view(1, 3, 1, 1)
        outputs = []
        with torch.no_grad():
            for start in range(0, rgb.shape[0], self.batch_size):
                images = rgb[start : start + self.batch_size].permute(0, 3, 1, 2)
                if tuple(images.shape[2:]) != size:
                    images = F.interpolate(images, size=size, mode="bilinear", align_corners=False, antialias=True)
                pixels = (images - mean) / std
                tokens = self._dense_tokens(pixels)  # [b, h * w, l]
                grid = (size[0] // self.patch_size, size[1] // self.patch_size)
                outputs.append(tokens.reshape(pixels.shape[0], grid[0], grid[1], -1))
        return F.normalize(torch.cat(outputs).to(torch.float32), dim=-1)

    def _dense_tokens(self, pixels: torch.Tensor) -> torch.Tensor:
        if self.backend == "transformers":
            return self._dense_transformers(pixels)
        return self._dense_open_clip(pixels)

    def _dense_transformers(self, pixels: torch.Tensor) -> torch.Tensor:
        model = self._loaded.model
        vision = getattr(model.vision_model, "vision_model", model.vision_model)
        hidden = vision.embeddings(pixels, interpolate_pos_encoding=True)
        hidden = vision.pre_layrnorm(hidden)
        layers = vision.encoder.layers
        for layer in layers[:-1]:
            hidden = _first(layer(hidden, None))
        last = layers[-1]
        attention = last.self_attn
        values = attention.out_proj(attention.v_proj(last.layer_norm1(hidden)))
        patches = vision.post_layernorm(values[:, 1:, :])
        return model.visual_projection(patches)

    def _dense_open_clip(self, pixels: torch.Tensor) -> torch.Tensor:
        visual = self._loaded.model.visual
        x = visual.conv1(pixels.to(visual.conv1.weight.dtype))  # [b, width, gh, gw]
        grid_h, grid_w = x.shape[2:]
        x = x.flatten(2).transpose(1, 2)
        cls = visual.class_embedding.to(x.dtype).expand(x.shape[0], 1, -1)
        x = torch.cat([cls, x], dim=1)
        pos = visual.positional_embedding.to(x.dtype)
        side = int(math.isqrt(pos.shape[0] - 1))
        patch_pos = pos[1:].reshape(1, side, side, -1).permute(0, 3, 1, 2)
        patch_pos = F.interpolate(patch_pos, size=(grid_h, grid_w), mode="bicubic", align_corners=False)
        pos = torch.cat([pos[:1], patch_pos.permute(0, 2, 3, 1).reshape(grid_h * grid_w, -1)])
        x = visual.ln_pre(x + pos)
        blocks = visual.transformer.resblocks
        batch_first = getattr(visual.transformer, "batch_first", True)
        if not batch_first:
            x = x.transpose(0, 1)
        for block in blocks[:-1]:
            x = block(x)
        if not batch_first:
            x = x.transpose(0, 1)
        last = blocks[-1]
        width = x.shape[-1]
        weight = last.attn.in_proj_weight[2 * width :]
        bias = last.attn.in_proj_bias[2 * width :]
        values = F.linear(last.ln_1(x), weight, bias)
        values = last.attn.out_proj(values)
        patches = visual.ln_post(values[:, 1:, :])
        return patches @ visual.proj


class CLIPTextEncoder(TextEncoder):
    """CLIP text tower (pooled EOS token through the text projection), from local weights.

    Args: path, backend, model_name, device as `CLIPImageEncoder`; the transformers backend needs
    the tokenizer files (vocab.json + merges.txt or tokenizer.json) in the model directory.
    """

    name = "clip"

    def __init__(
        self, path=None, *, backend: str = "transformers", model_name: str | None = None, device: str | None = None
    ):
        if backend not in BACKENDS:
            raise ValueError(f"clip: backend: expected one of {list(BACKENDS)}, got {backend!r}")
        self.device = vista_device.resolve(device)
        self.path = _check_path(path, backend)
        self.backend = backend
        self._loaded = _load(str(self.path), self.device, backend, model_name)
        if self._loaded.tokenizer is None:
            raise FileNotFoundError(
                f"clip: no tokenizer files (vocab.json + merges.txt or tokenizer.json) in {self.path}"
            )
        model = self._loaded.model
        self.dim = int(model.config.projection_dim) if backend == "transformers" else int(model.visual.output_dim)

    def tokenize(self, texts: list[str]) -> dict[str, torch.Tensor]:
        """Token ids [n, T] and attention mask [n, T] (transformers backend)."""
        batch = self._loaded.tokenizer(
            texts, padding=True, truncation=True, max_length=self._loaded.context_length, return_tensors="pt"
        )
        return {key: value.to(self.device) for key, value in batch.items() if key in ("input_ids", "attention_mask")}

    def _encode(self, texts: list[str]) -> torch.Tensor:
        model = self._loaded.model
        if self.backend == "transformers":
            return _pooled(model.get_text_features(**self.tokenize(texts)))
        tokens = self._loaded.tokenizer(texts).to(self.device)
        return model.encode_text(tokens)
