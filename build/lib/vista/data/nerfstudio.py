"""Writing posed frames as a nerfstudio folder, and the label table next to it.

Layout written by `save_nerfstudio(frames, out_dir)`:

    out_dir/transforms.json      intrinsics, camera_model "OPENCV" (zero distortion), frames
    out_dir/images/frame_00000.png     8-bit RGB
    out_dir/depth/frame_00000.png      16-bit depth in millimetres, 0 = no depth (frames with depth)
    out_dir/labels/frame_00000.png     16-bit label ids (frames with labels)
    out_dir/labels.json          label table {"labels": [{"id", "name", "description"}]} (optional)

Decisions:
- File names are the frame's position in `frames` (`frame_00000` ...), so that "ordered by file
  name" on loading gives back the order they were saved in; `PosedFrame.name` is kept in each
  frame entry under "name" (nerfstudio ignores unknown keys).
- Intrinsics shared by every frame go to the top level (nerfstudio's usual form); otherwise
  each frame entry carries its own fl_x, fl_y, cx, cy, w, h.
- `transform_matrix` is the OpenGL camera-to-world (nerfstudio's convention), converted from
  the frame's OpenCV c2w with `vista.geometry.opencv_to_opengl`, written with full float64
  precision so loading gives back the same pose.
- Depth beyond 65.535 m does not fit 16-bit millimetres: such pixels are written as 0 ("no
  depth") with a logged warning and count; negative depth is an error. Label ids must fit in
  [0, 65535].
- "label_file_path" (per frame) and labels.json are this project's extensions; nerfstudio
  ignores them, this project's loader reads them.
"""

from __future__ import annotations

import json
import logging
import os
import pathlib
from collections.abc import Mapping

import numpy as np

from vista.data.frame import PosedFrame
from vista.data.images import read_json, write_json, write_rgb, write_uint16
from vista.geometry import opencv_to_opengl

log = logging.getLogger(__name__)

TRANSFORMS = "transforms.json"
LABEL_TABLE = "labels.json"
DEPTH_UNIT = 1e-3  # metres per stored depth unit (millimetres)


def normalize_label_table(table, name: str = "label_table") -> dict[int, dict[str, str]]:
    """Turn a label table into {id: {"name": str, "description": str}}.

    Accepts an object with `to_json()` (returning a JSON string or a plain structure), a
    mapping id -> {name, description} (ids may be strings), a mapping id -> name or -> an
    object with .name / .description attributes, a list of
    {"id", "name", "description"} entries, or any of these under a top-level "labels" key.
    """
    if hasattr(table, "to_json") and callable(table.to_json):
        table = table.to_json()
    if isinstance(table, (str, bytes)):
        try:
            table = json.loads(table)
        except json.JSONDecodeError as error:
            raise ValueError(f"{name}: to_json() did not return valid JSON ({error.msg})") from error
    if isinstance(table, Mapping) and "labels" in table and not _is_id(next(iter(table), None)):
        table = table["labels"]
    entries: dict[int, dict[str, str]] = {}
    if isinstance(table, Mapping):
        items = list(table.items())
    elif isinstance(table, (list, tuple)):
        items = []
        for entry in table:
            if not isinstance(entry, Mapping) or "id" not in entry:
                raise ValueError(f"{name}: expected list entries with an 'id' key, got {entry!r}")
            items.append((entry["id"], entry))
    else:
        raise ValueError(
            f"{name}: expected a mapping id -> {{name, description}}, a list of entries or an "
            f"object with to_json(), got {type(table).__name__}"
        )
    for key, value in items:
        if not _is_id(key):
            raise ValueError(f"{name}: label id {key!r} is not an integer")
        label_id = int(key)
        if label_id in entries:
            raise ValueError(f"{name}: label id {label_id} appears twice")
        if isinstance(value, str):
            value = {"name": value}
        elif not isinstance(value, Mapping) and hasattr(value, "name"):  # e.g. a Label dataclass
            value = {"name": value.name, "description": getattr(value, "description", value.name)}
        if not isinstance(value, Mapping) or "name" not in value:
            raise ValueError(f"{name}: entry for id {label_id} needs a 'name', got {value!r}")
        entries[label_id] = {
            "name": str(value["name"]),
            "description": str(value.get("description", value["name"])),
        }
    return dict(sorted(entries.items()))


def label_table_json(table: dict[int, dict[str, str]]) -> dict:
    """The labels.json form, {"labels": [{"id", "name", "description"}, ...]} (the simulator's
    `LabelTable.to_dict()` form, so `LabelTable.from_json` reads the file too)."""
    return {"labels": [{"id": key, **value} for key, value in sorted(table.items())]}


def _is_id(key) -> bool:
    if isinstance(key, bool):
        return False
    if isinstance(key, int):
        return True
    return isinstance(key, str) and key.lstrip("-").isdigit()


def load_label_table(path: str | os.PathLike) -> dict[int, dict[str, str]]:
    """Read labels.json from a capture folder (or the file itself): {id: {name, description}}."""
    path = pathlib.Path(path)
    if path.is_dir():
        path = path / LABEL_TABLE
    return normalize_label_table(read_json(path), name=str(path))


def _intrinsics(frame: PosedFrame) -> dict[str, float]:
    K = frame.K.double()
    return {
        "fl_x": float(K[0, 0]),
        "fl_y": float(K[1, 1]),
        "cx": float(K[0, 2]),
        "cy": float(K[1, 2]),
        "w": frame.width,
        "h": frame.height,
    }


def save_nerfstudio(frames: list[PosedFrame], out_dir: str | os.PathLike, *, label_table=None) -> pathlib.Path:
    """Write `frames` as a nerfstudio folder that this project's loader and nerfstudio read.

    Args:
        frames: PosedFrames (OpenCV c2w, metric depth or None, int labels or None).
        out_dir: folder to create or overwrite files in.
        label_table: optional label table (see `normalize_label_table`), written to labels.json.

    Returns:
        The path of the written transforms.json.
    """
    frames = list(frames)
    if not frames:
        raise ValueError("frames: expected at least one PosedFrame, got none")
    for index, frame in enumerate(frames):
        if not isinstance(frame, PosedFrame):
            raise ValueError(f"frames[{index}]: expected a PosedFrame, got {type(frame).__name__}")
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    intrinsics = [_intrinsics(frame) for frame in frames]
    shared = all(entry == intrinsics[0] for entry in intrinsics)
    content: dict = {"camera_model": "OPENCV"}
    if shared:
        content.update(intrinsics[0])
    content.update({"k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "depth_unit_scale_factor": DEPTH_UNIT})
    table = normalize_label_table(label_table) if label_table is not None else None
    entries = []
    dropped_far = 0
    for index, frame in enumerate(frames):
        stem = f"frame_{index:05d}"
        label = f"frames[{index}] ({frame.name!r})" if frame.name else f"frames[{index}]"
        c2w_gl = opencv_to_opengl(frame.c2w.double())
        entry: dict = {"file_path": f"images/{stem}.png"}
        if not shared:
            entry.update(intrinsics[index])
        entry["transform_matrix"] = c2w_gl.tolist()
        entry["timestamp"] = float(frame.timestamp)
        if frame.name:
            entry["name"] = frame.name
        write_rgb(out / entry["file_path"], frame.rgb)
        if frame.depth is not None:
            depth = frame.depth.detach().cpu().double().numpy()
            if (depth < 0).any():
                raise ValueError(f"{label}: depth: expected values >= 0 metres, got min {depth.min():.4g}")
            millimetres = np.rint(depth / DEPTH_UNIT)
            far = millimetres > 65535
            if far.any():
                dropped_far += int(far.sum())
                millimetres[far] = 0
            entry["depth_file_path"] = f"depth/{stem}.png"
            write_uint16(out / entry["depth_file_path"], millimetres)
        if frame.labels is not None:
            labels = frame.labels.detach().cpu().numpy()
            if labels.size and (labels.min() < 0 or labels.max() > 65535):
                raise ValueError(
                    f"{label}: labels: expected ids in [0, 65535] for a 16-bit PNG, "
                    f"got [{labels.min()}, {labels.max()}]"
                )
            entry["label_file_path"] = f"labels/{stem}.png"
            write_uint16(out / entry["label_file_path"], labels)
        entries.append(entry)
    if dropped_far:
        log.warning("save_nerfstudio: %d depth pixels beyond 65.535 m written as 0 (no depth)", dropped_far)
    content["frames"] = entries
    if table is not None:
        write_json(out / LABEL_TABLE, label_table_json(table))
        content["label_table"] = LABEL_TABLE
    # transforms.json last: a folder whose transforms.json exists is complete.
    path = out / TRANSFORMS
    write_json(path, content)
    return path
