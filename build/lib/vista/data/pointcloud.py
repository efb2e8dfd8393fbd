"""Point clouds in PLY files: the SfM points a nerfstudio folder names in `ply_file_path`.

    from vista.data.pointcloud import read_point_ply, write_point_ply
    points, colors = read_point_ply("sparse_pc.ply")   # [N, 3] float32 metres, [N, 3] in [0, 1] or None
    write_point_ply("points.ply", points, colors)       # binary little-endian, uchar colours

Reads ASCII and binary (little or big endian) PLY; the `vertex` element must come first (as
COLMAP, nerfstudio and Open3D write it) and only x, y, z and red, green, blue are read (other
properties and later elements, such as faces, are skipped). Integer colours are divided by the
type's maximum (255 for uchar), float colours are taken as [0, 1].
"""

from __future__ import annotations

import os
import pathlib

import numpy as np

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2", "ushort": "u2",
    "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}


def read_point_ply(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray | None]:
    """(points [N, 3] float32, colours [N, 3] float32 in [0, 1] or None) of a PLY file."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"path: no PLY file at {path}")
    with open(path, "rb") as handle:
        if handle.readline().strip() != b"ply":
            raise ValueError(f"path: {path} is not a PLY file")
        fmt, count, properties, element = None, None, [], None
        while True:
            line = handle.readline()
            if not line:
                raise ValueError(f"path: {path}: PLY header has no end_header")
            words = line.decode("ascii", errors="replace").split()
            if not words or words[0] in ("comment", "obj_info"):
                continue
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                element = words[1]
                if count is None:
                    if element != "vertex":
                        raise ValueError(f"path: {path}: expected the vertex element first, got {element!r}")
                    count = int(words[2])
            elif words[0] == "property" and element == "vertex":
                if words[1] == "list":
                    raise ValueError(f"path: {path}: list properties in the vertex element are not supported")
                if words[1] not in _TYPES:
                    raise ValueError(f"path: {path}: unknown PLY type {words[1]!r}")
                properties.append((words[2], _TYPES[words[1]]))
            elif words[0] == "end_header":
                break
        if count is None:
            raise ValueError(f"path: {path}: PLY header has no vertex element")
        names = [name for name, _ in properties]
        missing = [axis for axis in "xyz" if axis not in names]
        if missing:
            raise ValueError(f"path: {path}: vertex properties {missing} are missing (got {names})")
        if fmt == "ascii":
            rows = [handle.readline().split() for _ in range(count)]
            if count and (len(rows[-1]) < len(names)):
                raise ValueError(f"path: {path}: expected {count} vertex rows of {len(names)} values")
            table = np.asarray([row[: len(names)] for row in rows], dtype=np.float64).reshape(count, len(names))
            columns = {name: table[:, i] for i, name in enumerate(names)}
        elif fmt in ("binary_little_endian", "binary_big_endian"):
            order = "<" if fmt == "binary_little_endian" else ">"
            dtype = np.dtype([(name, order + code) for name, code in properties])
            data = handle.read(dtype.itemsize * count)
            if len(data) < dtype.itemsize * count:
                raise ValueError(f"path: {path}: expected {count} vertices of {dtype.itemsize} bytes, the file ends early")
            records = np.frombuffer(data, dtype=dtype, count=count)
            columns = {name: records[name] for name in names}
        else:
            raise ValueError(f"path: {path}: unknown PLY format {fmt!r}")
    points = np.stack([columns[a] for a in "xyz"], axis=1).astype(np.float32)
    if not np.isfinite(points).all():
        raise ValueError(f"path: {path}: vertex positions contain NaN or infinite values")
    colors = None
    if all(c in columns for c in ("red", "green", "blue")):
        code = dict(properties)["red"]
        rgb = np.stack([columns[c] for c in ("red", "green", "blue")], axis=1).astype(np.float64)
        if code[0] in "iu":
            rgb = rgb / float(np.iinfo(np.dtype(code)).max)
        colors = np.clip(rgb, 0.0, 1.0).astype(np.float32)
    return points, colors


def write_point_ply(path: str | os.PathLike, points, colors=None) -> None:
    """Write points [N, 3] (and colours [N, 3] in [0, 1]) as a binary little-endian PLY."""
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points: expected shape [N, 3], got {list(points.shape)}")
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colors is not None:
        colors = np.asarray(colors, dtype=np.float64)
        if colors.shape != points.shape:
            raise ValueError(f"colors: expected shape {list(points.shape)}, got {list(colors.shape)}")
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    records = np.zeros(points.shape[0], dtype=np.dtype(fields))
    for i, axis in enumerate("xyz"):
        records[axis] = points[:, i]
    if colors is not None:
        for i, channel in enumerate(("red", "green", "blue")):
            records[channel] = np.clip(np.round(colors[:, i] * 255.0), 0, 255).astype(np.uint8)
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {points.shape[0]}"]
    header += [f"property {'float' if code == '<f4' else 'uchar'} {name}" for name, code in fields] + ["end_header"]
    with open(pathlib.Path(path), "wb") as out:
        out.write(("\n".join(header) + "\n").encode("ascii"))
        out.write(records.tobytes())
