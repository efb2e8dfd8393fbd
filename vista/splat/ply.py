"""The Inria 3DGS PLY layout (what the usual splat viewers open), read and written.

    write_ply(model, "splat.ply")            # GaussianModel.save_ply
    params = read_ply("splat.ply")           # {means, quats, log_scales, opacity_logits, sh0, shN} arrays

Binary little-endian float vertices: x y z, nx ny nz (zeros), f_dc_0..2, f_rest_* channel-major,
opacity (logit), scale_0..2 (log), rot_0..3 (w x y z). Features are not stored.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
import torch

__all__ = ["ply_columns", "read_ply", "write_ply"]


def ply_columns(sh_degree: int) -> list[str]:
    """Property names of the Inria 3DGS PLY layout for an SH degree."""
    rest = 3 * ((sh_degree + 1) ** 2 - 1)
    return (
        ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
        + [f"f_rest_{i}" for i in range(rest)]
        + ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]
    )


def write_ply(model, path) -> None:
    """Write a GaussianModel in the layout above (parameters as stored: logits, log-scales)."""
    columns = ply_columns(model.sh_degree)
    count = len(model)
    rest = model.shN.detach().cpu().transpose(1, 2).reshape(count, -1)  # Inria: [N, 3, K-1] flattened
    values = torch.cat(
        [
            model.means.detach().cpu(),
            torch.zeros(count, 3),
            model.sh0.detach().cpu()[:, 0, :],
            rest,
            model.opacity_logits.detach().cpu()[:, None],
            model.log_scales.detach().cpu(),
            model.quats.detach().cpu(),
        ],
        dim=1,
    ).numpy().astype("<f4")
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {count}"]
    header += [f"property float {name}" for name in columns] + ["end_header"]
    with open(pathlib.Path(path), "wb") as out:
        out.write(("\n".join(header) + "\n").encode("ascii"))
        out.write(np.ascontiguousarray(values).tobytes())


def read_ply(path) -> dict[str, np.ndarray]:
    """The parameter arrays of an Inria-layout PLY (as written by `write_ply` or Inria / gsplat
    exports), by GaussianModel constructor argument.

    Raises FileNotFoundError for a missing file and ValueError naming what is wrong with the
    header (not binary little-endian float vertices, missing properties).
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"path: no PLY file at {path}")
    with open(path, "rb") as handle:
        names, count = [], None
        first = handle.readline().strip()
        if first != b"ply":
            raise ValueError(f"path: {path} is not a PLY file (first line {first[:20]!r})")
        while True:
            line = handle.readline()
            if not line:
                raise ValueError(f"path: {path}: PLY header has no end_header")
            words = line.decode("ascii", errors="replace").split()
            if not words:
                continue
            if words[0] == "format" and words[1:2] != ["binary_little_endian"]:
                raise ValueError(f"path: {path}: expected format binary_little_endian, got {' '.join(words[1:])}")
            if words[0] == "element":
                if words[1] != "vertex":
                    raise ValueError(f"path: {path}: expected only a vertex element, got {words[1]!r}")
                count = int(words[2])
            if words[0] == "property":
                if words[1] != "float":
                    raise ValueError(f"path: {path}: expected float properties, got {words[1]} {words[-1]}")
                names.append(words[2])
            if words[0] == "end_header":
                break
        data = np.frombuffer(handle.read(), dtype="<f4")
    if count is None:
        raise ValueError(f"path: {path}: PLY header has no vertex element")
    if data.size != count * len(names):
        raise ValueError(f"path: {path}: expected {count} x {len(names)} floats, got {data.size}")
    table = data.reshape(count, len(names))
    rest_names = [name for name in names if name.startswith("f_rest_")]
    bands = len(rest_names) // 3 + 1
    degree = math.isqrt(bands) - 1
    if (degree + 1) ** 2 != bands or len(rest_names) % 3 or degree > 3:
        raise ValueError(f"path: {path}: {len(rest_names)} f_rest properties do not form an SH degree 0..3")
    missing = [name for name in ply_columns(degree) if name not in names and not name.startswith("n")]
    if missing:
        raise ValueError(f"path: {path}: missing PLY properties {missing}")

    def column(*wanted: str) -> np.ndarray:
        return np.stack([table[:, names.index(name)] for name in wanted], axis=1)

    rest_order = [f"f_rest_{i}" for i in range(len(rest_names))]
    rest = np.zeros((count, 0, 3))
    if rest_names:
        rest = column(*rest_order).reshape(count, 3, bands - 1).transpose(0, 2, 1)
    return {
        "means": column("x", "y", "z"),
        "quats": column("rot_0", "rot_1", "rot_2", "rot_3"),
        "log_scales": column("scale_0", "scale_1", "scale_2"),
        "opacity_logits": column("opacity")[:, 0],
        "sh0": column("f_dc_0", "f_dc_1", "f_dc_2")[:, None, :],
        "shN": rest,
    }
