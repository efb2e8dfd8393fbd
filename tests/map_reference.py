"""Numpy twins of the voxel-map kernels (float64, written independently of vista_kernels/voxel.py).

- `reference_walk`: the ordered voxels a ray crosses, by dense sampling along the ray. Where two
  consecutive samples are not face neighbours the interval is bisected until they are, so no
  voxel clipped between samples is missed; a crossing of several faces at one point (an edge or
  corner, interval below 1e-9) is resolved with the project's tie rule: lowest axis first.
- `reference_bin`: the equi-angular cube-map direction bin.
- `BruteForce`: the batch-aware (pending) gain ray by ray.
"""


from __future__ import annotations

import numpy as np

from vista.map.voxel_map import VoxelMap

def clip_to_grid(lower, size, dims, o, d):
    """Entry and exit distances of the ray with the grid box, or None for a miss."""
    lo = np.asarray(lower, float)
    hi = lo + np.asarray(dims) * size
    t0, t1 = 0.0, np.inf
    for a in range(3):
        if d[a] == 0.0:
            if o[a] < lo[a] or o[a] >= hi[a]:
                return None
            continue
        ta, tb = (lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
    return (t0, t1) if t0 < t1 else None


def reference_walk(lower, size, dims, o, d, far=np.inf, step=0.02):
    """[(voxel (i, j, k), entry distance)] of the ray o + t d (d unit), dense sampling, float64."""
    o, d = np.asarray(o, float), np.asarray(d, float)
    clip = clip_to_grid(lower, size, dims, o, d)
    if clip is None or clip[0] >= far:
        return []
    t0, t1 = clip
    dims = np.asarray(dims)
    lower = np.asarray(lower, float)

    def cell(t):
        return tuple(np.clip(np.floor((o + t * d - lower) / size).astype(int), 0, dims - 1))

    def transitions(ta, a, tb, b, out):
        diff = np.flatnonzero(np.array(a) != np.array(b))
        if len(diff) == 1 and abs(a[diff[0]] - b[diff[0]]) == 1:
            # One face crossing: locate it by bisection for the entry distance.
            while tb - ta > 1e-12:
                tm = 0.5 * (ta + tb)
                if cell(tm) == a:
                    ta = tm
                else:
                    tb = tm
            out.append((b, tb))
            return
        if tb - ta < 1e-9:
            current = list(a)
            for axis in diff:  # simultaneous crossings: lowest axis first
                current[axis] = b[axis]
                out.append((tuple(current), tb))
            return
        tm = 0.5 * (ta + tb)
        m = cell(tm)
        if m != a:
            transitions(ta, a, tm, m, out)
        if m != b:
            transitions(tm, m, tb, b, out)

    samples = np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) / (step * size))) + 1))
    # Stay strictly inside the box at the ends so clipping never invents a voxel.
    samples[0] = t0 + 1e-12 * max(1.0, t0)
    samples[-1] = t1 - 1e-9 * size
    cells = [cell(t) for t in samples]
    walk = [(cells[0], t0)]
    for k in range(1, len(samples)):
        if cells[k] != cells[k - 1]:
            transitions(samples[k - 1], cells[k - 1], samples[k], cells[k], walk)
    # A ray that leaves through an edge or corner of the box: the same tie rule decides whether
    # it first crosses an inner face (a zero-length visit) before the boundary face.
    current = list(walk[-1][0])
    for a in range(3):
        if d[a] == 0.0:
            continue
        face = lower[a] + (current[a] + (d[a] > 0)) * size
        if abs((face - o[a]) / d[a] - t1) > 1e-9:
            continue
        current[a] += 1 if d[a] > 0 else -1
        if not 0 <= current[a] < dims[a]:
            break
        walk.append((tuple(current), t1))
    return [(v, t) for v, t in walk if t < far]


def reference_bin(d: np.ndarray, n: int) -> np.ndarray:
    """Cube-map bin of unit directions d [N, 3] (dominant axis, lowest on ties; equi-angular cells)."""
    ad = np.abs(d)
    axis = np.argmax(ad, axis=1)
    rows = np.arange(len(d))
    major = ad[rows, axis]
    face = 2 * axis + (d[rows, axis] < 0)
    others = np.array([[1, 2], [0, 2], [0, 1]])[axis]
    u = d[rows, others[:, 0]] / major
    v = d[rows, others[:, 1]] / major
    iu = np.clip(np.floor((np.arctan(u) * 4 / np.pi + 1) * 0.5 * n), 0, n - 1).astype(int)
    iv = np.clip(np.floor((np.arctan(v) * 4 / np.pi + 1) * 0.5 * n), 0, n - 1).astype(int)
    return (face * n + iu) * n + iv


def reference_rays(K, c2w, width, height, stride=1):
    """Origins and unit directions [B * rows * cols, 3] of every strided pixel-centre ray (float64)."""
    K = np.asarray(K, float)
    c2w = np.asarray(c2w, float).reshape(-1, 4, 4)
    rows = np.arange(0, height, stride)
    cols = np.arange(0, width, stride)
    i, j = np.meshgrid(rows, cols, indexing="ij")
    cam = np.stack([(j + 0.5 - K[0, 2]) / K[0, 0], (i + 0.5 - K[1, 2]) / K[1, 1], np.ones_like(i, float)], -1)
    cam = cam.reshape(-1, 3)
    world = np.einsum("bij,rj->bri", c2w[:, :3, :3], cam)
    world /= np.linalg.norm(world, axis=-1, keepdims=True)
    origins = np.broadcast_to(c2w[:, None, :3, 3], world.shape)
    return origins.reshape(-1, 3).copy(), world.reshape(-1, 3)


def reference_integrate(lower, size, dims, occupied, origins, directions, far=np.inf, n_bins=9):
    """Carving and direction registration, ray by ray.

    occupied: [nx, ny, nz] bool. Returns (classes int8 [nx, ny, nz], {voxel: [unit directions]},
    {voxel: set of bins}).
    """
    classes = np.where(occupied, 2, 0).astype(np.int8)
    seen: dict = {}
    bins: dict = {}
    for o, d in zip(origins, directions):
        for voxel, _ in reference_walk(lower, size, dims, o, d, far=far):
            if occupied[voxel]:
                seen.setdefault(voxel, []).append(d)
                bins.setdefault(voxel, set()).add(int(reference_bin(d[None], n_bins)[0]))
                break
            classes[voxel] = 1
    return classes, seen, bins


def reference_cast(lower, size, dims, classes, o, d, far=np.inf):
    """(voxel, entry distance) where a candidate ray stops (first non-free voxel), or None."""
    for voxel, t in reference_walk(lower, size, dims, o, d, far=far):
        if classes[voxel] != 1:
            return voxel, t
    return None


N_BINS = 9  # the default 486 bins


class BruteForce:
    """The batch-aware gain ray by ray: each pick's rays add their bin to the voxel they stop in."""

    def __init__(self, vmap: VoxelMap):
        self.lower, self.dims, self.size = vmap.lower, vmap.dims, vmap.voxel_size
        self.classes = vmap.classes.cpu().numpy()
        self.centers = vmap._bin_centers.cpu().numpy().astype(float)
        masks = vmap.direction_masks().cpu().numpy()
        self.stored = {tuple(v): set(np.flatnonzero(masks[n]).tolist())
                       for n, v in enumerate(vmap.occupied_indices().cpu().numpy())}
        self.pending: dict = {}

    def stops(self, K, c2w, width, height):
        origins, dirs = reference_rays(K, np.asarray(c2w, np.float32), width, height)
        return [(reference_cast(self.lower, self.size, self.dims, self.classes, o, d), d) for o, d in zip(origins, dirs)]

    def add(self, stops) -> None:
        for stop, d in stops:
            if stop is not None:
                self.pending.setdefault(stop[0], set()).add(int(reference_bin(d[None], N_BINS)[0]))

    def gains(self, stops) -> np.ndarray:
        out = []
        for stop, d in stops:
            if stop is None:
                out.append(0.0)
                continue
            bins = self.pending.get(stop[0], set()) | (self.stored.get(stop[0], set()) if self.classes[stop[0]] == 2 else set())
            out.append(1.0 if not bins else (1.0 - (self.centers[sorted(bins)] @ d).max()) / 2.0)
        return np.array(out)
