"""Decoding sensor_msgs images and camera info into the project's types (see vista.robot.bag).

    rgb = decode_color(msg, topic, schema)    # [H, W, 3] float32 in [0, 1]
    depth = decode_depth(msg, topic, schema)  # [H, W] float32 metres, 0 = no depth
    labels = decode_labels(msg, topic)        # [H, W] int32
    camera = camera_from_info(msg, topic)     # CameraCalibration: K, distortion, size

A message the reader cannot decode raises BagError naming the topic and what was expected.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
import torch

from vista.data.undistort import Distortion
from vista.robot.bag.topics import COLOR_ENCODINGS, COMPRESSED_TYPE, DEPTH_ENCODINGS, LABEL_ENCODINGS, BagError

__all__ = ["CameraCalibration", "camera_from_info", "decode_color", "decode_depth", "decode_labels"]

_RAW = {  # encoding -> (dtype, channels)
    "rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "rgba8": (np.uint8, 4), "bgra8": (np.uint8, 4),
    "mono8": (np.uint8, 1), "mono16": (np.uint16, 1), "16UC1": (np.uint16, 1), "32FC1": (np.float32, 1),
    "32SC1": (np.int32, 1),
}


def _raw_array(msg, topic: str, allowed: tuple[str, ...]) -> np.ndarray:
    """[H, W, C] array of a sensor_msgs/Image in its encoding's dtype (row padding removed)."""
    encoding = msg.encoding
    if encoding not in allowed:
        raise BagError(f"{topic}: unknown image encoding {encoding!r}; expected one of {list(allowed)}")
    base, channels = _RAW[encoding]
    dtype = np.dtype(base).newbyteorder(">" if msg.is_bigendian else "<")
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    row = width * channels * dtype.itemsize
    if height == 0 or width == 0:
        raise BagError(f"{topic}: empty image ({height}x{width})")
    if step < row or len(msg.data) < step * height:
        raise BagError(f"{topic}: {height}x{width} {encoding} image needs step >= {row} and {row * height} bytes, "
                       f"got step {step} and {len(msg.data)} bytes")
    rows = np.frombuffer(msg.data, dtype=np.uint8, count=step * height).reshape(height, step)[:, :row]
    return np.ascontiguousarray(rows).view(dtype).reshape(height, width, channels).astype(dtype.newbyteorder("="))


def _compressed_array(msg, topic: str, depth: bool) -> np.ndarray:
    from PIL import Image

    fmt = msg.format.lower()
    if "compresseddepth" in fmt or not any(codec in fmt for codec in ("jpeg", "jpg", "png")):
        expected = "png (16-bit, millimetres)" if depth else "jpeg or png"
        raise BagError(f"{topic}: unknown compressed image format {msg.format!r}; expected {expected}")
    try:
        image = Image.open(io.BytesIO(bytes(msg.data)))
        image.load()
    except OSError as error:
        raise BagError(f"{topic}: cannot decode the {msg.format!r} image ({error})") from error
    if depth:
        if image.mode not in ("I;16", "I;16B", "I;16L", "I"):
            raise BagError(f"{topic}: expected a 16-bit png depth image (millimetres), got PIL mode {image.mode!r}")
        return np.array(image).astype(np.uint16)[..., None]
    return np.array(image.convert("RGB"))


def decode_color(msg, topic: str, schema: str) -> torch.Tensor:
    """[H, W, 3] float32 in [0, 1] of an Image / CompressedImage colour message."""
    if schema == COMPRESSED_TYPE:
        array = _compressed_array(msg, topic, depth=False)
    else:
        array = _raw_array(msg, topic, COLOR_ENCODINGS)
        if msg.encoding in ("bgr8", "bgra8"):
            array = array[..., [2, 1, 0]]
        elif msg.encoding == "mono8":
            array = np.repeat(array, 3, axis=2)
        array = array[..., :3]
    return torch.from_numpy(np.ascontiguousarray(array)).float() / 255.0


def decode_depth(msg, topic: str, schema: str) -> torch.Tensor:
    """[H, W] float32 metres (0 = no depth) of a 16UC1 (mm), 32FC1 (m) or 16-bit png message."""
    if schema == COMPRESSED_TYPE:
        return torch.from_numpy(_compressed_array(msg, topic, depth=True)[..., 0].astype(np.float32) * 1e-3)
    array = _raw_array(msg, topic, DEPTH_ENCODINGS)[..., 0]
    if msg.encoding == "16UC1":
        metres = array.astype(np.float32) * 1e-3
    else:
        metres = np.where(np.isfinite(array) & (array > 0), array, 0.0).astype(np.float32)
    return torch.from_numpy(metres)


def decode_labels(msg, topic: str) -> torch.Tensor:
    array = _raw_array(msg, topic, LABEL_ENCODINGS)[..., 0]
    return torch.from_numpy(array.astype(np.int32))


@dataclass
class CameraCalibration:
    """A CameraInfo's intrinsics K [3, 3], distortion and image size (0 x 0: unknown)."""

    K: torch.Tensor
    distortion: Distortion
    width: int
    height: int


def camera_from_info(msg, topic: str) -> CameraCalibration:
    """Intrinsics and distortion of a CameraInfo (plumb_bob, equidistant, or all-zero d)."""
    K = torch.tensor(np.asarray(msg.k, dtype=np.float64).reshape(3, 3), dtype=torch.float32)
    if not bool(torch.isfinite(K).all()) or float(K[0, 0]) <= 0 or float(K[1, 1]) <= 0 or float(K[2, 2]) != 1.0:
        raise BagError(f"{topic}: expected intrinsics k with positive focal lengths and k[8] = 1, got {K.tolist()}")
    d = [float(value) for value in msg.d]
    model = (msg.distortion_model or "").lower()
    if not any(d):
        distortion = Distortion()
    elif model == "plumb_bob" and len(d) == 5:
        distortion = Distortion(k1=d[0], k2=d[1], p1=d[2], p2=d[3], k3=d[4])
    elif model == "equidistant" and len(d) == 4:
        distortion = Distortion(k1=d[0], k2=d[1], k3=d[2], k4=d[3], fisheye=True)
    else:
        raise BagError(f"{topic}: unsupported distortion model {msg.distortion_model!r} with {len(d)} coefficients; "
                       "expected plumb_bob (5) or equidistant (4), or all-zero d")
    for name in ("binning_x", "binning_y"):
        if int(getattr(msg, name)) > 1:
            raise BagError(f"{topic}: {name} = {getattr(msg, name)} is not supported (expected 0 or 1)")
    return CameraCalibration(K, distortion, int(msg.width), int(msg.height))
