"""`load_dataset`: posed frames from nerfstudio / instant-ngp, Blender NeRF and simulator folders.

Format detection, for `path` a folder (or a transforms JSON file inside one):
- `transforms.json` present: nerfstudio / instant-ngp (also the simulator's captures, which
  add per-frame "label_file_path" label PNGs and a labels.json table, see
  `vista.data.nerfstudio`).
- else `transforms_<split>.json` files: a Blender NeRF folder (NeRF-synthetic).

Decisions:
- Poses are used as stored (no re-centring, re-orientation or scaling); `transform_matrix` is
  an OpenGL camera-to-world and becomes OpenCV with `vista.geometry.opengl_to_opencv`. A
  matrix that is not rigid (|R^T R - I| > 1e-3, a reflection, or a last row other than
  0 0 0 1) is an error naming the frame.
- Intrinsics: fl_x / fl_y / cx / cy / w / h at the top level, overridden per frame; without
  fl_x the focal length comes from camera_angle_x (fl_x = w / (2 tan(angle_x / 2))), without
  fl_y from camera_angle_y, else fl_y = fl_x; cx / cy default to the image centre. A w / h that
  disagrees with the image file is an error, as are frames of different sizes when no w / h
  says so.
- Camera models: PINHOLE / SIMPLE_PINHOLE, OPENCV (also assumed when camera_model is absent,
  as in instant-ngp files) with k1 k2 k3 k4 p1 p2, and OPENCV_FISHEYE with k1..k4; distorted
  images are undistorted at full resolution by `vista.data.undistort` (K becomes the
  undistorted camera's, same image size). Other models (EQUIRECTANGULAR, FISHEYE624, ...)
  raise ValueError: they are not supported.
- Frames are ordered by file name in natural order (r_2 before r_10).
- Splits of a nerfstudio folder: its "train_filenames" / "val_filenames" / "test_filenames"
  lists when present; otherwise split="test" is every 8th frame (index % 8 == 0 in file-name
  order), "train" the rest, and "all" everything. Blender folders read transforms_<split>.json,
  and "all" concatenates every split file (train, val, test, then any others).
- A frame whose image file is missing is skipped with one logged warning giving the count
  when missing_images="warn" (the default); missing_images="error" raises FileNotFoundError.
  The nerfstudio train/test split is taken over the frames whose images exist. No image at all
  is always an error.
- Depth: "depth_file_path" 16-bit PNG times depth_unit_scale_factor (default 1e-3: millimetres)
  or .npy in metres. `load_dataset` returns it with the frames; `with_depth(frames, use_depth)`
  decides whether a consumer sees it (the next-best-view study's `data.use_depth`: RGB-D
  folders then train as the simulated scenes do, with depth initialisation, depth loss and
  growth; RGB-only folders stay RGB-only).
- timestamp: the frame's "timestamp" when present, else its index in file-name order.
- Image decoding runs in a small thread pool (PIL releases the GIL while decoding).
"""

from __future__ import annotations

import logging
import math
import os
import pathlib
import re
import dataclasses
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import torch

from vista import device as vista_device
from vista.data.frame import PosedFrame
from vista.data.images import (
    downscale_area,
    downscale_nearest,
    read_depth,
    read_json,
    read_labels,
    read_rgb_chw,
)
from vista.data.undistort import Distortion, sampling_grid, undistort_image, undistorted_camera
from vista.geometry import opengl_to_opencv

log = logging.getLogger(__name__)

_PINHOLE_MODELS = {"PINHOLE", "SIMPLE_PINHOLE"}
_DISTORTED_MODELS = {"OPENCV", "OPENCV_FISHEYE"}
_SUPPORTED = sorted(_PINHOLE_MODELS | _DISTORTED_MODELS)
_CAMERA_KEYS = ("fl_x", "fl_y", "cx", "cy", "w", "h", "k1", "k2", "k3", "k4", "p1", "p2",
                "camera_model", "camera_angle_x", "camera_angle_y")
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".PNG", ".JPG", ".JPEG")
_SPLIT_ORDER = ("train", "val", "test")


def natural_key(text: str) -> tuple:
    """Sort key that orders embedded numbers by value ("r_2" < "r_10")."""
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", text))


@dataclass
class _FrameSpec:
    """Everything about one frame known before its image is decoded."""

    json_path: pathlib.Path
    index: int
    image: pathlib.Path
    c2w: torch.Tensor
    camera: dict
    depth: pathlib.Path | None = None
    labels: pathlib.Path | None = None
    timestamp: float = 0.0
    name: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        return f"{str(self.json_path)!r}: frame {self.name!r}"


def _resolve_image(base: pathlib.Path, file_path: str) -> pathlib.Path:
    path = base / file_path
    if path.suffix == "" and not path.is_file():
        for suffix in _IMAGE_SUFFIXES:
            if path.with_name(path.name + suffix).is_file():
                return path.with_name(path.name + suffix)
        return path.with_name(path.name + ".png")
    return path


def _pose(raw, where: str) -> torch.Tensor:
    try:
        matrix = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where}: transform_matrix: expected a 4x4 array of numbers") from error
    if matrix.shape == (3, 4):
        matrix = np.vstack([matrix, [0.0, 0.0, 0.0, 1.0]])
    if matrix.shape != (4, 4):
        raise ValueError(f"{where}: transform_matrix: expected shape [4, 4], got {list(matrix.shape)}")
    if not np.all(np.isfinite(matrix)):
        raise ValueError(f"{where}: transform_matrix contains NaN or infinite values")
    rotation = matrix[:3, :3]
    error = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if error > 1e-3 or not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0]) or np.linalg.det(rotation) < 0:
        # Scaled or sheared camera frames would silently break every ray and projection downstream.
        raise ValueError(
            f"{where}: transform_matrix is not a rigid camera-to-world (rotation off by {error:.2g}, "
            f"det {np.linalg.det(rotation):.3g}, last row {matrix[3].tolist()})"
        )
    return opengl_to_opencv(torch.from_numpy(matrix))


def _read_transforms(json_path: pathlib.Path) -> tuple[dict, list[dict]]:
    content = read_json(json_path)
    if not isinstance(content, dict) or not isinstance(content.get("frames"), list):
        raise ValueError(f"{str(json_path)!r}: expected a JSON object with a 'frames' list")
    for index, frame in enumerate(content["frames"]):
        if not isinstance(frame, dict) or "file_path" not in frame or "transform_matrix" not in frame:
            raise ValueError(f"{str(json_path)!r}: frames[{index}]: expected 'file_path' and 'transform_matrix'")
    return content, content["frames"]


def _specs(json_path: pathlib.Path, content: dict, frames: list[dict], prefix: str = "") -> list[_FrameSpec]:
    base = json_path.parent
    top = {key: content[key] for key in _CAMERA_KEYS if key in content}
    unit = float(content.get("depth_unit_scale_factor", 1e-3))
    specs = []
    ordered = sorted(frames, key=lambda frame: natural_key(str(frame["file_path"])))
    for index, frame in enumerate(ordered):
        image = _resolve_image(base, str(frame["file_path"]))
        name = str(frame.get("name") or prefix + pathlib.Path(str(frame["file_path"])).stem)
        spec = _FrameSpec(
            json_path=json_path,
            index=index,
            image=image,
            c2w=_pose(frame["transform_matrix"], f"{str(json_path)!r}: frame {frame['file_path']!r}"),
            camera={**top, **{key: frame[key] for key in _CAMERA_KEYS if key in frame}},
            depth=base / frame["depth_file_path"] if frame.get("depth_file_path") else None,
            labels=base / frame["label_file_path"] if frame.get("label_file_path") else None,
            timestamp=_seconds(frame.get("timestamp", index), f"{str(json_path)!r}: frame {frame['file_path']!r}"),
            name=name,
            extra={"depth_unit": float(frame.get("depth_unit_scale_factor", unit)), "file_path": frame["file_path"]},
        )
        specs.append(spec)
    return specs


def _seconds(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}: timestamp: expected a finite number of seconds, got {value!r}")
    return float(value)


def _split_nerfstudio(content: dict, specs: list[_FrameSpec], split: str, json_path: pathlib.Path) -> list[_FrameSpec]:
    if split == "all":
        return specs
    listed = {key[: -len("_filenames")] for key in content if key.endswith("_filenames")}
    if listed:
        if split not in listed:
            raise ValueError(f"split={split!r}: {str(json_path)!r} lists splits {sorted(listed)} (or use 'all')")
        wanted = {os.path.normpath(str(name)) for name in content[f"{split}_filenames"]}
        return [spec for spec in specs if os.path.normpath(str(spec.extra["file_path"])) in wanted]
    if split == "test":
        return specs[::8]
    if split == "train":
        return [spec for index, spec in enumerate(specs) if index % 8 != 0]
    raise ValueError(
        f"split={split!r}: {str(json_path)!r} has no split lists; expected 'train', 'test' (every 8th frame) or 'all'"
    )


def _find(path: pathlib.Path, split: str) -> tuple[str, list[pathlib.Path]]:
    """(format, transforms files to read) for a dataset path."""
    if not path.exists():
        raise FileNotFoundError(f"path: dataset {str(path)!r} does not exist")
    if path.is_file():
        if path.suffix.lower() != ".json":
            raise ValueError(f"path: expected a dataset folder or a transforms JSON file, got {str(path)!r}")
        return ("blender" if path.name.startswith("transforms_") else "nerfstudio"), [path]
    if (path / "transforms.json").is_file():
        return "nerfstudio", [path / "transforms.json"]
    available = sorted(
        (p for p in path.glob("transforms_*.json") if p.is_file()),
        key=lambda p: (_SPLIT_ORDER.index(p.stem[11:]) if p.stem[11:] in _SPLIT_ORDER else 99, p.name),
    )
    if not available:
        raise FileNotFoundError(
            f"path: {str(path)!r} has neither transforms.json (nerfstudio) nor transforms_<split>.json (Blender)"
        )
    if split == "all":
        return "blender", available
    wanted = path / f"transforms_{split}.json"
    if not wanted.is_file():
        names = [p.stem[len("transforms_"):] for p in available]
        raise ValueError(f"split={split!r}: {str(path)!r} has no transforms_{split}.json; available splits: {names} or 'all'")
    return "blender", [wanted]


def _camera(spec: _FrameSpec, width: int, height: int) -> tuple[torch.Tensor, Distortion | None]:
    """K [3, 3] float64 and distortion (None for pinhole) of a frame whose image is width x height."""
    cam = spec.camera
    for key in ("w", "h"):
        if key in cam and not _number(cam[key]):
            raise ValueError(f"{spec.label}: {key}: expected a positive number, got {cam[key]!r}")
    if ("w" in cam and round(float(cam["w"])) != width) or ("h" in cam and round(float(cam["h"])) != height):
        raise ValueError(
            f"{spec.label}: inconsistent image sizes: transforms say {cam.get('w', width)}x{cam.get('h', height)} "
            f"(w x h), image {str(spec.image)!r} is {width}x{height}"
        )
    if "fl_x" in cam:
        fx = cam["fl_x"]
    elif "camera_angle_x" in cam:
        fx = 0.5 * width / math.tan(0.5 * float(cam["camera_angle_x"]))
    else:
        raise ValueError(f"{spec.label}: expected intrinsics: 'fl_x' or 'camera_angle_x'")
    if "fl_y" in cam:
        fy = cam["fl_y"]
    elif "camera_angle_y" in cam and "fl_x" not in cam:
        fy = 0.5 * height / math.tan(0.5 * float(cam["camera_angle_y"]))
    else:
        fy = fx
    cx, cy = cam.get("cx", width / 2.0), cam.get("cy", height / 2.0)
    for key, value in (("fl_x", fx), ("fl_y", fy), ("cx", cx), ("cy", cy)):
        if not isinstance(value, (int, float)) or not math.isfinite(value) or (key.startswith("fl") and value <= 0):
            raise ValueError(f"{spec.label}: {key}: expected a finite number{' > 0' if key.startswith('fl') else ''}, got {value!r}")
    K = torch.tensor([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=torch.float64)
    model = str(cam.get("camera_model", "OPENCV")).upper()
    coefficients = {key: cam.get(key, 0.0) for key in ("k1", "k2", "k3", "k4", "p1", "p2")}
    for key, value in coefficients.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{spec.label}: {key}: expected a finite distortion coefficient, got {value!r}")
    coefficients = {key: float(value) for key, value in coefficients.items()}
    if model == "OPENCV_FISHEYE" and (coefficients["p1"] or coefficients["p2"]):
        raise ValueError(f"{spec.label}: camera_model OPENCV_FISHEYE has no p1 / p2, but the file gives {coefficients}")
    distortion = Distortion(**coefficients, fisheye=model == "OPENCV_FISHEYE")
    if model in _PINHOLE_MODELS:
        if not distortion.is_zero:
            raise ValueError(f"{spec.label}: camera_model {model} has no distortion, but the file gives {coefficients}")
        return K, None
    if model not in _DISTORTED_MODELS:
        raise ValueError(
            f"{spec.label}: camera_model {cam.get('camera_model')!r} is not supported; supported: {_SUPPORTED} "
            "(undistort the images first, e.g. with COLMAP's image_undistorter)"
        )
    return K, (None if distortion.is_zero else distortion)


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


class _Loader:
    """Decodes, undistorts and downscales frames; caches the undistortion map per camera."""

    def __init__(self, downscale: int, background, device: str):
        self.downscale = downscale
        self.background = background
        self.device = device
        self._grids: dict = {}

    def __call__(self, spec: _FrameSpec) -> PosedFrame:
        rgb = read_rgb_chw(spec.image, self.background)  # [3, H, W] until the end
        height, width = rgb.shape[1:]
        K, distortion = _camera(spec, width, height)
        depth = labels = None
        if spec.depth is not None:
            depth = read_depth(spec.depth, spec.extra["depth_unit"])
            if tuple(depth.shape) != (height, width):
                raise ValueError(
                    f"{spec.label}: inconsistent image sizes: depth {str(spec.depth)!r} is "
                    f"{depth.shape[1]}x{depth.shape[0]}, image is {width}x{height}"
                )
        if spec.labels is not None:
            labels = read_labels(spec.labels)
            if tuple(labels.shape) != (height, width):
                raise ValueError(
                    f"{spec.label}: inconsistent image sizes: labels {str(spec.labels)!r} is "
                    f"{labels.shape[1]}x{labels.shape[0]}, image is {width}x{height}"
                )
        if distortion is not None:
            key = (tuple(K.flatten().tolist()), width, height, distortion)
            grid = self._grids.get(key)
            if grid is None:
                K_new = undistorted_camera(K, width, height, distortion)
                grid = (K_new, sampling_grid(K, K_new, width, height, distortion).to(self.device))
                self._grids[key] = grid
            rgb, depth, labels = (None if t is None else t.to(self.device) for t in (rgb, depth, labels))
            rgb, K_new, depth, labels = undistort_image(rgb, K, distortion, depth, labels, grid=grid, channels_first=True)
            K = K_new.double()
        elif self.downscale > 1:
            rgb = rgb.to(self.device)
        k = self.downscale
        rgb = downscale_area(rgb, k, channels_first=True)
        if k > 1:
            depth = None if depth is None else downscale_nearest(depth, k)
            labels = None if labels is None else downscale_nearest(labels, k)
            K = K.clone()
            K[:2, :] /= k
        rgb, depth, labels = (None if t is None else t.cpu() for t in (rgb, depth, labels))
        return PosedFrame(
            rgb=rgb, K=K.float(), c2w=spec.c2w.float(), depth=depth, timestamp=spec.timestamp,
            labels=labels, name=spec.name,
        )


def load_dataset(
    path: str | os.PathLike,
    split: str = "train",
    downscale: int = 1,
    *,
    background=(1.0, 1.0, 1.0),
    missing_images: str = "warn",
    workers: int | None = None,
    device: str | None = None,
) -> list[PosedFrame]:
    """Load posed frames from a nerfstudio / instant-ngp, Blender or simulator-capture folder.

    Args:
        path: the dataset folder, or a transforms JSON file in it.
        split: "train", "test", "val" (when the folder has it) or "all" (see module docstring).
        downscale: integer factor k >= 1; images are area-averaged over k x k blocks, intrinsics
            divided by k.
        background: (r, g, b) in [0, 1] behind transparent pixels of RGBA images.
        missing_images: "warn" (skip frames whose image file is missing, with a warning) or "error".
        workers: threads decoding images (default min(8, CPU count)).
        device: where undistortion and downscaling run (default vista.device.default()); the
            frames are returned on the CPU either way (PosedFrame's convention).

    Returns:
        PosedFrames in file-name order: rgb [H/k, W/k, 3] float32, K [3, 3], c2w [4, 4] OpenCV,
        depth [H/k, W/k] metres or None, labels [H/k, W/k] int32 or None.
    """
    integral = isinstance(downscale, (int, np.integer)) or (isinstance(downscale, float) and downscale.is_integer())
    if isinstance(downscale, bool) or not integral or downscale < 1:
        raise ValueError(f"downscale: expected an integer >= 1, got {downscale!r}")
    downscale = int(downscale)
    if not isinstance(split, str):
        raise ValueError(f"split: expected a string such as 'train', 'test' or 'all', got {split!r}")
    if missing_images not in ("warn", "error"):
        raise ValueError(f"missing_images: expected 'warn' or 'error', got {missing_images!r}")
    bg = np.asarray(background, dtype=np.float64).reshape(-1)
    if bg.shape != (3,) or not np.all(np.isfinite(bg)):
        raise ValueError(f"background: expected 3 finite values (r, g, b), got {background!r}")

    root = pathlib.Path(path)
    kind, files = _find(root, split)
    specs: list[_FrameSpec] = []
    for json_path in files:
        content, frames = _read_transforms(json_path)
        prefix = f"{json_path.stem[len('transforms_'):]}/" if kind == "blender" and len(files) > 1 else ""
        file_specs = _specs(json_path, content, frames, prefix)
        present = [spec for spec in file_specs if spec.image.is_file()]
        missing = [spec for spec in file_specs if not spec.image.is_file()]
        if missing:
            if missing_images == "error" or not present:
                raise FileNotFoundError(
                    f"{str(json_path)!r}: image file {str(missing[0].image)!r} of frame {missing[0].name!r} "
                    f"does not exist ({len(missing)} of {len(file_specs)} images missing)"
                )
            log.warning(
                "%s: skipped %d of %d frames whose image files are missing (first: %s)",
                json_path, len(missing), len(file_specs), missing[0].image,
            )
        if kind == "nerfstudio":
            present = _split_nerfstudio(content, present, split, json_path)
        specs.extend(present)
    if not specs:
        raise ValueError(f"split={split!r}: {str(root)!r} has no frames in this split")
    names = [spec.name for spec in specs]
    loader = _Loader(downscale, tuple(float(v) for v in bg), vista_device.resolve(device))
    workers = workers or min(8, os.cpu_count() or 1)
    if workers > 1 and len(specs) > 1:
        # The first frame alone fills the undistortion-map cache before the pool starts.
        result = [loader(specs[0])]
        with ThreadPoolExecutor(max_workers=workers) as pool:
            result.extend(pool.map(loader, specs[1:]))
    else:
        result = [loader(spec) for spec in specs]
    if len(set(names)) != len(names):
        log.warning("load_dataset: %s has repeated frame names", root)
    widths = {(frame.height, frame.width) for frame in result}
    if len(widths) > 1 and not any("w" in spec.camera for spec in specs):
        first = result[0]
        odd = next(frame for frame in result if (frame.height, frame.width) != (first.height, first.width))
        raise ValueError(
            f"{str(root)!r}: inconsistent image sizes: {first.name!r} is {first.width}x{first.height}, "
            f"{odd.name!r} is {odd.width}x{odd.height}, and the transforms give no per-frame w / h"
        )
    return result


def with_depth(frames: list[PosedFrame], use_depth: bool, *, name: str = "frames") -> list[PosedFrame]:
    """The frames a consumer trains on: depth kept where a frame carries it (use_depth), or none.

    Args:
        frames: PosedFrames, e.g. from `load_dataset` (depth [H, W] metres or None).
        use_depth: True keeps every frame's depth (frames without depth stay RGB-only); False
            drops all depth.
        name: what the frames are, for messages.
    Returns:
        New PosedFrames (the tensors are shared, not copied).

    Negative depth is an error (0 means "no measurement"). When only some frames carry depth,
    or some depth images have no valid pixel, one warning gives the counts: a consumer such as
    the splat Trainer then initialises from depth only when every initial frame has it, and the
    depth loss and growth apply to the frames that do.
    """
    if not isinstance(use_depth, (bool, np.bool_)):
        raise ValueError(f"use_depth: expected true or false, got {use_depth!r}")
    frames = list(frames)
    if not use_depth:
        return [frame if frame.depth is None else dataclasses.replace(frame, depth=None) for frame in frames]
    carrying = [frame for frame in frames if frame.depth is not None]
    empty = 0
    for frame in carrying:
        low = float(frame.depth.min())
        if low < 0 or not math.isfinite(low):
            raise ValueError(f"{name}: frame {frame.name!r}: depth: expected values >= 0 metres (0: no depth), got min {low:.4g}")
        empty += int(not bool((frame.depth > 0).any()))
    if carrying and (len(carrying) < len(frames) or empty):
        log.warning("%s: %d of %d frames carry depth (%d of them without a valid pixel); the others train RGB-only",
                    name, len(carrying), len(frames), empty)
    return [dataclasses.replace(frame) for frame in frames]
