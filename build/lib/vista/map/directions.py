"""Bounded per-voxel view-direction storage: the equi-angular cube-map bins of vista_kernels/voxel.py.

A voxel keeps one bit per bin, so at most K = 6 n^2 distinct directions (n cells per cube-face
edge); a training ray that ends in the voxel sets the bit of its own direction's bin (atomic OR,
so the result is independent of ray order and of how frames are batched: the recursive update
as cameras arrive needs no rebuild). The stored direction of a bin is its centre.

Error bound. Let r be the covering radius (largest angle between a direction and the centre of
its bin; `covering_radius(n)`, computed exactly from the cell vertices). Replacing every stored
direction d_v by its bin centre moves the smallest angle theta between a candidate ray and the
stored set by at most r (triangle inequality on the sphere). With g = (1 - cos theta) / 2,
|g_binned - g_exact| <= max_{|e| <= r} |cos theta - cos(theta + e)| / 2 <= sin(r / 2).
For the default n = 9 (K = 486 bins, 16 int32 words = 64 bytes per occupied voxel) r = 0.1349
rad (7.7 deg) and the bound is 0.0674; n = 7 (K = 294): r = 0.1710, bound 0.0854; n = 5
(K = 150): r = 0.2336, bound 0.1165. The measured error on a test scene is smaller (n = 9: mean
0.013, max 0.050; n = 5: mean 0.023, max 0.098; tests/test_map_directions.py): candidate rays
rarely sit at a cell corner, and several stored directions per voxel make the min over bins
track the exact min. The binned gain can err either way (a bin centre may be nearer to or
farther from the candidate ray than the direction it stands for).

An axis direction is a bin centre when n is odd, so the closed-form gains (0, 0.5, 1 for views
along, across and against an axis) are exact on the default grid.
"""

from __future__ import annotations

import numpy as np

# Other coordinates of each face, in axis order: the kernel's (u, v).
_FACE_AXES = ((1, 2), (0, 2), (0, 1))


def bins_per_edge(max_directions: int) -> int:
    """n with 6 n^2 == max_directions; ValueError listing valid sizes otherwise."""
    n = int(round(np.sqrt(max_directions / 6.0)))
    if n < 1 or 6 * n * n != max_directions or n * n * 6 > 6 * 32 * 32:
        valid = ", ".join(str(6 * k * k) for k in range(1, 12))
        raise ValueError(f"max_directions: expected 6 n^2 bins (n = 1..32), e.g. {valid}; got {max_directions}")
    return n


def _face_coordinates(n: int, edges: bool) -> np.ndarray:
    """Cube-face coordinate u of cell centres ([n]) or cell edges ([n + 1]), equi-angular."""
    a = (np.arange(n + 1) / n if edges else (np.arange(n) + 0.5) / n) * 2.0 - 1.0
    return np.tan(a * np.pi / 4.0)


def _face_directions(face: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    axis, sign = face // 2, (1.0 if face % 2 == 0 else -1.0)
    out = np.zeros(u.shape + (3,))
    out[..., axis] = sign
    out[..., _FACE_AXES[axis][0]] = u
    out[..., _FACE_AXES[axis][1]] = v
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def bin_centers(n: int) -> np.ndarray:
    """[6 n^2, 3] float64 unit centre of each bin, indexed (face * n + iu) * n + iv."""
    c = _face_coordinates(n, edges=False)
    u, v = np.meshgrid(c, c, indexing="ij")
    return np.concatenate([_face_directions(f, u, v).reshape(-1, 3) for f in range(6)])


def covering_radius(n: int) -> float:
    """Largest angle (radians) between any direction and its bin centre (attained at a cell vertex)."""
    e = _face_coordinates(n, edges=True)
    u, v = np.meshgrid(e, e, indexing="ij")
    vertices = _face_directions(0, u, v)  # all faces are congruent
    centers = bin_centers(n)[: n * n].reshape(n, n, 3)
    worst = 0.0
    for du in (0, 1):
        for dv in (0, 1):
            corner = vertices[du : du + n, dv : dv + n]
            cos = np.clip((corner * centers).sum(-1), -1.0, 1.0)
            worst = max(worst, float(np.arccos(cos).max()))
    return worst


def gain_error_bound(n: int) -> float:
    """Worst-case |g_binned - g_all_directions| for any ray: sin(covering_radius / 2)."""
    return float(np.sin(covering_radius(n) / 2.0))
