"""Image files and resolution changes for posed-frame datasets.

Decisions:
- Colour is read with PIL into float32 [0, 1]. An alpha channel (RGBA, LA, PA) is composited
  on the given background, rgb = alpha * rgb + (1 - alpha) * background, in the stored (sRGB)
  values, as the NeRF-synthetic convention does.
- Depth PNGs hold unsigned 16-bit integers; metres = value * unit_scale (nerfstudio's
  `depth_unit_scale_factor`, default 1e-3, i.e. millimetres); 0 means "no measurement".
  `.npy` depth files hold metres directly.
- Label PNGs hold 16-bit (or 8-bit) integer ids.
- Downscaling by an integer k averages k x k blocks of colour (area filter). A size that is
  not a multiple of k loses its last rows / columns; pixel block boundaries then stay at
  multiples of k, so intrinsics scale exactly as fx' = fx / k, cx' = cx / k (pixel-centre
  convention: pixel j covers [j, j + 1)). Depth and labels take the sample of the block whose
  centre is nearest the block centre (no averaging across depth edges, which would invent
  "flying" points between a foreground and a background surface; no mixing of label ids).
- Files are written atomically (temp file in the same folder, then rename) so an interrupted
  writer never leaves a truncated file under the final name.
"""

from __future__ import annotations

import json
import logging
import os
import pathlib
import tempfile

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image

log = logging.getLogger(__name__)


def _open(path: pathlib.Path, what: str = "image") -> Image.Image:
    if not path.is_file():
        raise FileNotFoundError(f"{what} file {str(path)!r} does not exist")
    try:
        image = Image.open(path)
        image.load()
    except OSError as error:
        raise ValueError(f"{what} file {str(path)!r}: cannot be decoded ({error})") from error
    return image


def read_rgb_chw(path: str | os.PathLike, background=(1.0, 1.0, 1.0)) -> torch.Tensor:
    """Read a colour image as float32 [3, H, W] in [0, 1], compositing any alpha on `background`.

    Channel-first because resampling and pooling run fastest on that layout.
    """
    image = _open(pathlib.Path(path))
    if image.mode in ("I;16", "I;16B", "I;16L", "I"):
        gray = torch.from_numpy(np.asarray(image).astype(np.float32) / 65535.0)
        return gray[None].expand(3, -1, -1).contiguous()
    has_alpha = image.mode in ("RGBA", "LA", "PA", "RGBa", "La") or (
        image.mode == "P" and "transparency" in image.info
    )
    array = torch.from_numpy(np.array(image.convert("RGBA" if has_alpha else "RGB")))
    chw = torch.empty(array.shape[2], array.shape[0], array.shape[1], dtype=torch.float32)
    chw.copy_(array.permute(2, 0, 1))
    chw.mul_(1.0 / 255.0)
    if not has_alpha:
        return chw
    bg = np.asarray(background, dtype=np.float32).reshape(-1)
    if bg.shape != (3,) or not np.all(np.isfinite(bg)):
        raise ValueError(f"background: expected 3 finite values (r, g, b), got {background!r}")
    alpha = chw[3:4]
    return chw[:3] * alpha + torch.from_numpy(bg)[:, None, None] * (1.0 - alpha)


def read_rgb(path: str | os.PathLike, background=(1.0, 1.0, 1.0)) -> torch.Tensor:
    """Read a colour image as float32 [H, W, 3] in [0, 1], compositing any alpha on `background`."""
    return read_rgb_chw(path, background).permute(1, 2, 0).contiguous()


def _read_integer_png(path: pathlib.Path, what: str) -> np.ndarray:
    image = _open(path, what)
    if image.mode not in ("I;16", "I;16B", "I;16L", "I", "L", "P"):
        raise ValueError(f"{what} file {str(path)!r}: expected a single-channel integer PNG, got mode {image.mode}")
    return np.asarray(image).astype(np.int64)


def read_depth(path: str | os.PathLike, unit_scale: float = 1e-3) -> torch.Tensor:
    """Read a depth image as float32 [H, W] metres (0 = no measurement)."""
    path = pathlib.Path(path)
    if path.suffix.lower() == ".npy":
        if not path.is_file():
            raise FileNotFoundError(f"depth file {str(path)!r} does not exist")
        depth = np.load(path).astype(np.float32)
        if depth.ndim == 3 and depth.shape[-1] == 1:
            depth = depth[..., 0]
        if depth.ndim != 2:
            raise ValueError(f"depth file {str(path)!r}: expected a [H, W] array, got shape {list(depth.shape)}")
        invalid = ~np.isfinite(depth)
        if invalid.any():
            log.warning("%s: %d non-finite depth values read as 0 (no depth)", path, int(invalid.sum()))
            depth[invalid] = 0.0
        return torch.from_numpy(depth)
    raw = _read_integer_png(path, "depth")
    return torch.from_numpy((raw * float(unit_scale)).astype(np.float32))


def read_labels(path: str | os.PathLike) -> torch.Tensor:
    """Read a label-id image as int32 [H, W]."""
    return torch.from_numpy(_read_integer_png(pathlib.Path(path), "label").astype(np.int32))


def downscale_area(image: torch.Tensor, factor: int, channels_first: bool = False) -> torch.Tensor:
    """Average k x k blocks: [H, W, C] (or [C, H, W] with channels_first) -> [H // k, W // k, C]
    (trailing rows / columns dropped)."""
    hw = image.shape[1:3] if channels_first else image.shape[:2]
    if factor == 1:
        return image.permute(1, 2, 0).contiguous() if channels_first else image
    if hw[0] // factor == 0 or hw[1] // factor == 0:
        raise ValueError(f"downscale: factor {factor} is larger than the image ({list(hw)})")
    chw = image if channels_first else image.permute(2, 0, 1)
    pooled = F.avg_pool2d(chw[None].float(), factor, stride=factor)
    return pooled[0].permute(1, 2, 0).contiguous()


def downscale_nearest(image: torch.Tensor, factor: int) -> torch.Tensor:
    """Pick the sample at offset k // 2 of every k x k block: [H, W] -> [H // k, W // k]."""
    if factor == 1:
        return image
    height, width = image.shape[0] // factor, image.shape[1] // factor
    if height == 0 or width == 0:
        raise ValueError(f"downscale: factor {factor} is larger than the image ({list(image.shape[:2])})")
    offset = factor // 2
    return image[offset : height * factor : factor, offset : width * factor : factor].contiguous()


def _atomic(path: pathlib.Path, write) -> None:
    """Run `write(temp_path)` then move the temp file onto `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(handle)
    try:
        write(temp)
        os.replace(temp, path)
    except BaseException:
        if os.path.exists(temp):
            os.unlink(temp)
        raise


def write_rgb(path: pathlib.Path, rgb: torch.Tensor) -> None:
    """Write float [H, W, 3] in [0, 1] as an 8-bit PNG (values clipped to [0, 1] first)."""
    array = (rgb.detach().cpu().clamp(0.0, 1.0).numpy() * 255.0 + 0.5).astype(np.uint8)
    _atomic(path, lambda temp: Image.fromarray(array, mode="RGB").save(temp, format="PNG"))


def write_uint16(path: pathlib.Path, array: np.ndarray) -> None:
    """Write an integer [H, W] array in [0, 65535] as a 16-bit grayscale PNG."""
    data = np.ascontiguousarray(array.astype(np.uint16))
    _atomic(path, lambda temp: Image.fromarray(data).save(temp, format="PNG"))


def write_json(path: pathlib.Path, content) -> None:
    """Write `content` as indented JSON, atomically."""

    def write(temp: str) -> None:
        with open(temp, "w", encoding="utf-8") as stream:
            json.dump(content, stream, indent=2)
            stream.write("\n")

    _atomic(path, write)


def read_json(path: pathlib.Path):
    """Parse a JSON file; ValueError naming the file, line and column when it is malformed."""
    if not path.is_file():
        raise FileNotFoundError(f"{str(path)!r} does not exist")
    text = path.read_text(encoding="utf-8")
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(
            f"{str(path)!r}: malformed JSON at line {error.lineno}, column {error.colno} "
            f"(char {error.pos}): {error.msg}"
        ) from error
