"""VISTA-Map: a fixed-size voxel grid with occupancy classes, bounded per-voxel view directions,
colour, features and semantic relevance, and the traversal of camera rays through it.

Data flow (paper Sec. IV-B): `integrate_points` registers a point cloud (the splat's means) into
occupied voxels; `integrate_cameras` casts every training pixel ray (Amanatides-Woo, all rays of
all cameras in one launch), marks the voxels it crosses free and registers its unit direction in
the occupied voxel where it ends; `first_hits` says where candidate rays stop (the first occupied
or unobserved voxel), `trace` walks rays through every voxel. The gain evaluated where candidate
rays stop (VISTA-Score: `render_gains`, `image_gains`, `trajectory_scores`) is in vista.score,
built on `kernel_grid` / `camera_rays`, the kernels' views of this map and of a `Cameras`.

Decisions where the spec is silent:
- Voxels are cubes of side `voxel_size`; the grid has ceil((upper - lower) / voxel_size) voxels per
  axis, so `upper` is rounded up to a whole voxel.
- Storage is sparse in the expensive attributes: the class grid is int8 and a slot grid int32 per
  voxel; directions, colour, features and relevance live in compact per-occupied-voxel arrays
  (capacity doubles when needed). Features are float32 [occupied, l].
- Direction storage: a cube-map bin bit mask per occupied voxel (vista/map/directions.py): bound
  K = max_directions distinct directions, order-independent atomic update, worst-case gain error
  sin(r / 2) (0.067 for the default K = 486; directions.py also gives the measured error).
- A ray that starts inside an occupied or unobserved voxel stops there (`first_hits` reports it,
  its entry distance is 0); a ray that leaves the grid or passes `far` stopped nowhere (-1).
- Free-space carving never clears an occupied voxel; points arriving later turn free voxels into
  occupied ones. When the splat moves, `rebuild(snapshot)` starts over.
- Points outside the grid are the normal case of a local rolling grid: they are counted
  (`points_outside`) and logged at INFO, not an error. An empty point cloud is an error.
- Relevance: the map stores values, it computes none. `set_relevance` assigns the current
  occupied voxels (voxels that become occupied later, and every voxel after `rebuild` or
  `clear`, get 0 until the next call); the query's relevance of the stored features is
  vista.semantic.voxel_relevance, other models hand their own values (e.g. the simulator's
  labels, vista.online.oracle).
- recenter moves the grid by whole voxels (the new centre is within half a voxel of the request).
"""

from __future__ import annotations

import logging

import numpy as np
import torch
import warp as wp

from vista_kernels import voxel as kv
from vista_kernels.camera import Pinhole
from vista import device as vista_device
from vista.cameras import Cameras
from vista.checks import as_tensor, check_positive
from vista.map import directions as dirs

logger = logging.getLogger(__name__)

UNOBSERVED, FREE, OCCUPIED = 0, 1, 2
_NO_FAR = 1.0e30
_MAX_VOXELS = 1 << 30


def _stream(device: str):
    """Run Warp launches on torch's current stream so torch and Warp work stays ordered (one cached
    Warp view of that stream, vista.device.torch_stream)."""
    return vista_device.torch_stream(device)


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name}: expected a positive integer, got {value!r}")
    return int(value)


class VoxelMap:
    """Axis-aligned voxel grid of fixed size (a rolling window), on one device.

    Args:
        lower, upper: [3] world-frame corners (metres) of the grid box.
        voxel_size: cube side in metres.
        device: "cpu" / "cuda:0"; default vista.device.default().
        max_directions: direction bins per voxel, 6 n^2 (default 486, n = 9).
        capacity: initial number of occupied-voxel slots (grows by doubling).

    Attributes:
        dims: (nx, ny, nz) voxels; voxel_size: metres; lower / upper / center: [3] float64 box.
        direction_radius: covering radius (rad) of the direction bins.
        gain_error_bound: worst-case pixel-gain error of the bounded storage, sin(radius / 2).
        points_outside: points skipped by `integrate_points` because they fell outside the grid.
    Per-occupied-voxel values (`colors`, `features`, `relevance`, `point_counts`,
    `direction_masks()`) are in the order of `occupied_indices()`.
    """

    def __init__(self, lower, upper, voxel_size: float, *, device=None, max_directions: int = 486,
                 capacity: int = 4096):
        self.device = vista_device.resolve(device)
        check_positive(voxel_size, "voxel_size")
        lower = as_tensor(lower, "lower", (3,), dtype=torch.float64).numpy()
        upper = as_tensor(upper, "upper", (3,), dtype=torch.float64).numpy()
        if not (upper > lower).all():
            raise ValueError(f"upper: expected upper > lower on every axis (a non-empty grid), "
                             f"got lower={lower.tolist()} upper={upper.tolist()}")
        dims = np.ceil((upper - lower) / voxel_size - 1e-9).astype(np.int64)
        dims = np.maximum(dims, 1)
        if int(np.prod(dims)) > _MAX_VOXELS:
            raise ValueError(f"voxel_size: grid of {dims.tolist()} voxels exceeds {_MAX_VOXELS} voxels")
        self.voxel_size = float(voxel_size)
        self.dims = tuple(int(d) for d in dims)
        self._base = lower.copy()
        self._offset = np.zeros(3, dtype=np.int64)  # whole-voxel shift of the grid since creation
        bins_per_edge = dirs.bins_per_edge(max_directions)
        self.max_directions = int(max_directions)
        self._words = (self.max_directions + 31) // 32
        self._bins_per_edge = bins_per_edge
        self.direction_radius = dirs.covering_radius(bins_per_edge)
        self.gain_error_bound = dirs.gain_error_bound(bins_per_edge)
        self._bin_centers = torch.as_tensor(dirs.bin_centers(bins_per_edge), dtype=torch.float32, device=self.device)
        count = int(np.prod(dims))
        self._classes = torch.zeros(count, dtype=torch.int8, device=self.device)
        self._slots = torch.full((count,), -1, dtype=torch.int32, device=self.device)
        self._capacity = 0
        self._num = 0
        self._feature_dim: int | None = None
        self.points_outside = 0
        # Bumped by every change of classes, slots or directions: vista.score.PendingViews refuses
        # a stale map.
        self.version = 0
        self._allocate(max(1, int(capacity)))

    # ------------------------------------------------------------------ storage

    def _allocate(self, capacity: int) -> None:
        def grow(old: torch.Tensor | None, shape, dtype, fill=0):
            new = torch.full(shape, fill, dtype=dtype, device=self.device)
            if old is not None and self._num:
                new[: self._num] = old[: self._num]
            return new

        first = self._capacity == 0
        get = (lambda name: None) if first else (lambda name: getattr(self, name))
        self._slot_voxel = grow(get("_slot_voxel"), (capacity,), torch.int64, -1)
        self._masks = grow(get("_masks"), (capacity, self._words), torch.int32)
        self._point_counts = grow(get("_point_counts"), (capacity,), torch.int32)
        self._color_counts = grow(get("_color_counts"), (capacity,), torch.int32)
        self._color_sums = grow(get("_color_sums"), (capacity, 3), torch.float32)
        self._colors = grow(get("_colors"), (capacity, 3), torch.float32)
        self._feature_counts = grow(get("_feature_counts"), (capacity,), torch.int32)
        self._feature_sums = grow(get("_feature_sums"), (capacity, self._feature_dim or 1), torch.float32)
        self._relevance = grow(get("_relevance"), (capacity,), torch.float32)
        self._capacity = capacity

    def kernel_grid(self) -> kv.VoxelGrid:
        """The kernels' view of this map (vista_kernels.voxel.VoxelGrid: views of its arrays, no
        copy), for kernels built on its traversal such as the gains of vista_kernels.score."""
        g = kv.VoxelGrid()
        g.lower = wp.vec3(*[float(x) for x in self.lower])
        g.voxel_size = self.voxel_size
        g.dims = wp.vec3i(*self.dims)
        g.classes = wp.from_torch(self._classes, dtype=wp.int8)
        g.slots = wp.from_torch(self._slots, dtype=wp.int32)
        g.masks = wp.from_torch(self._masks, dtype=wp.int32)
        g.colors = wp.from_torch(self._colors, dtype=wp.vec3)
        g.relevance = wp.from_torch(self._relevance, dtype=wp.float32)
        g.bin_centers = wp.from_torch(self._bin_centers, dtype=wp.vec3)
        g.bins_per_edge = self._bins_per_edge
        return g

    # ------------------------------------------------------------------ geometry

    @property
    def lower(self) -> np.ndarray:
        """[3] float64 world position of the grid's lower corner."""
        return self._base + self._offset * self.voxel_size

    @property
    def upper(self) -> np.ndarray:
        """[3] float64 world position of the grid's upper corner (lower + dims * voxel_size)."""
        return self.lower + np.asarray(self.dims) * self.voxel_size

    @property
    def center(self) -> np.ndarray:
        return self.lower + 0.5 * np.asarray(self.dims) * self.voxel_size

    @property
    def classes(self) -> torch.Tensor:
        """[nx, ny, nz] int8 copy: 0 unobserved, 1 free, 2 occupied."""
        return self._classes.view(self.dims).clone()

    @property
    def num_occupied(self) -> int:
        return self._num

    @property
    def num_voxels(self) -> int:
        """nx * ny * nz, the length of the kernels' per-voxel arrays (linear index)."""
        return int(self._classes.numel())

    @property
    def direction_words(self) -> int:
        """int32 words per direction bit mask (ceil(max_directions / 32))."""
        return self._words

    @property
    def feature_dim(self) -> int | None:
        return self._feature_dim

    def occupied_indices(self) -> torch.Tensor:
        """[N, 3] int64 voxel indices of the occupied voxels, in the order of the per-voxel arrays."""
        lin = self._slot_voxel[: self._num]
        nx, ny, nz = self.dims
        return torch.stack([lin // (ny * nz), (lin // nz) % ny, lin % nz], dim=1)

    def voxel_centers(self) -> torch.Tensor:
        """[N, 3] float32 world centres of the occupied voxels (order of `occupied_indices`)."""
        lower = torch.as_tensor(self.lower, dtype=torch.float64, device=self.device)
        return ((self.occupied_indices().double() + 0.5) * self.voxel_size + lower).float()

    @property
    def colors(self) -> torch.Tensor:
        """[N, 3] mean colour of the occupied voxels (0 where no point had a colour)."""
        return self._colors[: self._num].clone()

    @property
    def features(self) -> torch.Tensor | None:
        """[N, l] mean feature of the occupied voxels, or None when no features were integrated."""
        if self._feature_dim is None:
            return None
        counts = self._feature_counts[: self._num].clamp(min=1).unsqueeze(1).float()
        return self._feature_sums[: self._num] / counts

    @property
    def feature_sums(self) -> torch.Tensor | None:
        """[N, l] sum of the features integrated into each occupied voxel (the mean's direction,
        what vista.semantic.voxel_relevance scores), or None when no features were integrated."""
        if self._feature_dim is None:
            return None
        return self._feature_sums[: self._num].clone()

    @property
    def point_counts(self) -> torch.Tensor:
        """[N] int32 number of points integrated into each occupied voxel."""
        return self._point_counts[: self._num].clone()

    @property
    def relevance(self) -> torch.Tensor:
        """[N] semantic relevance of the occupied voxels."""
        return self._relevance[: self._num].clone()

    def relevance_grid(self) -> torch.Tensor:
        """[nx, ny, nz] float32 relevance per voxel (0 where not occupied), e.g. for flattening."""
        out = torch.zeros(int(np.prod(self.dims)), device=self.device)
        out[self._slot_voxel[: self._num]] = self._relevance[: self._num]
        return out.view(self.dims)

    def direction_masks(self) -> torch.Tensor:
        """[N, max_directions] bool: which direction bins each occupied voxel has stored."""
        bits = torch.arange(32, device=self.device, dtype=torch.int32)
        flags = (self._masks[: self._num].unsqueeze(2) >> bits) & 1
        return flags.reshape(self._num, -1)[:, : self.max_directions].bool()

    def stored_directions(self, index) -> torch.Tensor:
        """[k, 3] unit directions stored in the occupied voxel with grid index `index` [3]."""
        ijk = as_tensor(index, "index", (3,), device=self.device, dtype=torch.int64)
        if bool(((ijk < 0) | (ijk >= torch.tensor(self.dims, device=self.device))).any()):
            raise ValueError(f"index: expected a voxel index inside {list(self.dims)}, got {ijk.tolist()}")
        lin = int((ijk[0] * self.dims[1] + ijk[1]) * self.dims[2] + ijk[2])
        slot = int(self._slots[lin])
        if slot < 0:
            return torch.zeros(0, 3, device=self.device)
        bits = torch.arange(32, device=self.device, dtype=torch.int32)
        flags = ((self._masks[slot].unsqueeze(1) >> bits) & 1).reshape(-1)[: self.max_directions].bool()
        return self._bin_centers[flags]

    def clear(self) -> None:
        """Forget everything: all voxels unobserved, no points, no directions, no relevance."""
        self._classes.zero_()
        self._slots.fill_(-1)
        for t in (self._masks, self._point_counts, self._color_counts, self._color_sums, self._colors,
                  self._feature_counts, self._feature_sums, self._relevance):
            t[: self._num] = 0
        self._slot_voxel[: self._num] = -1
        self._num = 0
        self.points_outside = 0
        self.version += 1

    # ------------------------------------------------------------------ integration

    def integrate_points(self, xyz, rgb=None, features=None) -> int:
        """Register a point cloud: occupied voxels, mean colour and mean feature per voxel.

        Args:
            xyz: [M, 3] world points (M > 0).
            rgb: [M, 3] colours in [0, 1] or None.
            features: [M, l] per-point embeddings or None (l fixed by the first call).
        Returns:
            The number of points that fell inside the grid.
        """
        xyz = as_tensor(xyz, "xyz", (None, 3), device=self.device)
        m = xyz.shape[0]
        if m == 0:
            raise ValueError("xyz: empty point cloud, expected [M, 3] with M > 0")
        rgb = None if rgb is None else as_tensor(rgb, "rgb", (m, 3), device=self.device)
        if features is not None:
            features = as_tensor(features, "features", (m, None), device=self.device)
            if self._feature_dim is None:
                self._feature_dim = int(features.shape[1])
                self._feature_sums = torch.zeros(self._capacity, self._feature_dim, device=self.device)
            elif features.shape[1] != self._feature_dim:
                raise ValueError(f"features: expected [M, {self._feature_dim}] (the map's feature size), "
                                 f"got {list(features.shape)}")
        voxels = torch.empty(m, dtype=torch.int32, device=self.device)
        with _stream(self.device):
            wp.launch(kv.locate_points, dim=m, inputs=[self.kernel_grid(), wp.from_torch(xyz, dtype=wp.vec3)],
                      outputs=[wp.from_torch(voxels)], device=self.device)
        inside = voxels >= 0
        lin = voxels[inside].long()
        outside = m - int(lin.numel())
        if outside:
            self.points_outside += outside
            logger.info("integrate_points: %d of %d points outside the grid were skipped", outside, m)
        new = torch.unique(lin[self._slots[lin] < 0])
        if new.numel():
            needed = self._num + int(new.numel())
            if needed > self._capacity:
                self._allocate(max(needed, 2 * self._capacity))
            ids = torch.arange(self._num, needed, device=self.device)
            self._slots[new] = ids.int()
            self._slot_voxel[self._num : needed] = new
            self._classes[new] = OCCUPIED
            self._num = needed
        # Every buffer is a torch tensor, so torch's stream-ordered allocator owns all memory.
        no_colors = wp.from_torch(torch.zeros(0, 3, device=self.device), dtype=wp.vec3)
        no_features = wp.from_torch(torch.zeros(0, 1, device=self.device))
        with _stream(self.device):
            wp.launch(
                kv.accumulate_points,
                dim=m,
                inputs=[
                    wp.from_torch(self._slots),
                    wp.from_torch(voxels),
                    no_colors if rgb is None else wp.from_torch(rgb, dtype=wp.vec3),
                    no_features if features is None else wp.from_torch(features),
                ],
                outputs=[
                    wp.from_torch(self._point_counts),
                    wp.from_torch(self._color_counts),
                    wp.from_torch(self._color_sums, dtype=wp.vec3),
                    wp.from_torch(self._feature_counts),
                    wp.from_torch(self._feature_sums),
                ],
                device=self.device,
            )
        n = self._num
        self._colors[:n] = self._color_sums[:n] / self._color_counts[:n].clamp(min=1).unsqueeze(1).float()
        self.version += 1
        return int(lin.numel())

    def locate(self, xyz) -> torch.Tensor:
        """[M] int64 slot of each point's voxel in the per-occupied-voxel arrays (order of
        `occupied_indices`), -1 outside the grid or in a voxel that is not occupied. The voxel of
        a point is the one `integrate_points` registers it in (same kernel, float32)."""
        xyz = as_tensor(xyz, "xyz", (None, 3), device=self.device)
        voxels = torch.empty(xyz.shape[0], dtype=torch.int32, device=self.device)
        if xyz.shape[0]:
            with _stream(self.device):
                wp.launch(kv.locate_points, dim=xyz.shape[0], inputs=[self.kernel_grid(), wp.from_torch(xyz, dtype=wp.vec3)],
                          outputs=[wp.from_torch(voxels)], device=self.device)
        slots = torch.full((xyz.shape[0],), -1, dtype=torch.int64, device=self.device)
        inside = voxels >= 0
        slots[inside] = self._slots[voxels[inside].long()].long()
        return slots

    def camera_rays(self, cameras: Cameras, *, far=None, pixel_stride: int = 1) -> kv.CameraRays:
        """The kernels' view of `cameras` on this map's device (vista_kernels.voxel.CameraRays:
        rays through every `pixel_stride`-th pixel centre, draw distance `far` in metres, None:
        to the grid boundary), after checking the cameras are rigid and there is at least one."""
        if not isinstance(cameras, Cameras):
            raise ValueError(f"cameras: expected a vista.cameras.Cameras, got {type(cameras).__name__}")
        if len(cameras) == 0:
            raise ValueError("cameras: expected at least one camera, got c2w of shape [0, 4, 4]")
        cameras.check_rigid()
        c2w = cameras.c2w.to(self.device).contiguous()
        stride = _positive_int(pixel_stride, "pixel_stride")
        if far is None:
            far = _NO_FAR
        check_positive(far, "far")
        K = cameras.K
        rays = kv.CameraRays()
        cam = Pinhole()
        cam.fx, cam.fy, cam.cx, cam.cy = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
        cam.width, cam.height = cameras.width, cameras.height
        rays.cam = cam
        rays.c2w = wp.from_torch(c2w, dtype=wp.mat44)  # keeps the tensor alive while the struct lives
        rays.stride = stride
        rays.rows = -(-cameras.height // stride)
        rays.cols = -(-cameras.width // stride)
        rays.far = float(far)
        return rays

    def integrate_cameras(self, cameras: Cameras, *, pixel_stride: int = 1, far=None, return_steps: bool = False):
        """Carve free space and register view directions from training cameras (one launch).

        Args:
            cameras: the B training cameras (vista.cameras.Cameras).
            pixel_stride: cast rays through every pixel_stride-th row and column.
            far: draw distance in metres (None: until the grid boundary).
            return_steps: also return [B, rows * cols] int32 voxels visited per ray.
        """
        rays = self.camera_rays(cameras, far=far, pixel_stride=pixel_stride)
        b = len(cameras)
        count = b * rays.rows * rays.cols
        steps = torch.zeros(count if return_steps else 0, dtype=torch.int32, device=self.device)
        with _stream(self.device):
            wp.launch(kv.integrate_rays, dim=count, inputs=[self.kernel_grid(), rays], outputs=[wp.from_torch(steps)],
                      device=self.device)
        self.version += 1
        if return_steps:
            return steps.view(b, rays.rows * rays.cols)
        return None

    # ------------------------------------------------------------------ traversal

    def first_hits(self, cameras: Cameras, *, far=None, pixel_stride: int = 1):
        """The voxel where each camera ray stops (first occupied or unobserved voxel), one launch:
        the voxel VISTA's gain is evaluated at (vista.score).

        Args: as `integrate_cameras`.
        Returns:
            (voxels [B, rows * cols] int64 linear index, -1 where the ray stopped nowhere;
            classes [B, rows * cols] int8: 0 unobserved, 2 occupied, -1 nowhere).
        """
        rays = self.camera_rays(cameras, far=far, pixel_stride=pixel_stride)
        b = len(cameras)
        per_camera = rays.rows * rays.cols
        voxels = torch.empty(b * per_camera, dtype=torch.int32, device=self.device)
        kinds = torch.empty(b * per_camera, dtype=torch.int8, device=self.device)
        with _stream(self.device):
            wp.launch(kv.locate_first_hits, dim=b * per_camera, inputs=[self.kernel_grid(), rays],
                      outputs=[wp.from_torch(voxels), wp.from_torch(kinds, dtype=wp.int8)], device=self.device)
        return voxels.long().view(b, per_camera), kinds.view(b, per_camera)

    def trace(self, origins, directions, *, far=None, max_steps: int | None = None):
        """Ordered voxels of each ray's walk through the grid (classes ignored).

        Args:
            origins, directions: [N, 3] (directions are normalised here).
            max_steps: longest walk kept (default nx + ny + nz).
        Returns:
            (voxels [N, S] int64 linear indices, -1 padded; entries [N, S] entry distances;
            counts [N] int64).
        """
        origins = as_tensor(origins, "origins", (None, 3), device=self.device)
        directions = as_tensor(directions, "directions", (origins.shape[0], 3), device=self.device)
        norm = directions.norm(dim=1, keepdim=True)
        if bool((norm < 1e-12).any()):
            raise ValueError("directions: expected non-zero direction vectors")
        directions = (directions / norm).contiguous()
        steps = sum(self.dims) if max_steps is None else _positive_int(max_steps, "max_steps")
        far = _NO_FAR if far is None else far
        check_positive(far, "far")
        n = origins.shape[0]
        voxels = torch.full((n, steps), -1, dtype=torch.int32, device=self.device)
        entries = torch.zeros((n, steps), device=self.device)
        counts = torch.zeros(n, dtype=torch.int32, device=self.device)
        if n:
            with _stream(self.device):
                wp.launch(kv.trace_rays, dim=n,
                          inputs=[self.kernel_grid(), wp.from_torch(origins, dtype=wp.vec3),
                                  wp.from_torch(directions, dtype=wp.vec3), float(far)],
                          outputs=[wp.from_torch(voxels), wp.from_torch(entries), wp.from_torch(counts)],
                          device=self.device)
        return voxels.long(), entries, counts.long()

    # ------------------------------------------------------------------ relevance

    def set_relevance(self, values) -> None:
        """Set the semantic relevance: [nx, ny, nz] per voxel or [N] per occupied voxel
        (order of `occupied_indices`); vista.semantic.voxel_relevance computes the query's."""
        if isinstance(values, (torch.Tensor, np.ndarray)) and tuple(values.shape) == self.dims:
            grid = as_tensor(values, "values", self.dims, device=self.device)
            self._relevance[: self._num] = grid.reshape(-1)[self._slot_voxel[: self._num]]
        else:
            per_voxel = as_tensor(values, "values", None, device=self.device)
            if tuple(per_voxel.shape) != (self._num,):
                raise ValueError(f"values: expected shape {list(self.dims)} (per voxel) or [{self._num}] "
                                 f"(per occupied voxel), got {list(per_voxel.shape)}")
            self._relevance[: self._num] = per_voxel

    # ------------------------------------------------------------------ rolling grid

    def recenter(self, center) -> np.ndarray:
        """Shift the grid by whole voxels so that it is centred on `center` [3]; keep the overlap.

        Voxels that enter the grid are unobserved; occupied voxels that leave it are dropped.
        Returns the shift [3] int64 in voxels.
        """
        center = as_tensor(center, "center", (3,), dtype=torch.float64).numpy()
        shift = np.round((center - self.center) / self.voxel_size).astype(np.int64)
        if not shift.any():
            return shift
        dims = self.dims
        src, dst = [], []
        for a in range(3):
            s, n = int(shift[a]), dims[a]
            src.append(slice(max(0, s), max(0, min(n, n + s))))
            dst.append(slice(max(0, -s), max(0, min(n, n - s))))
        classes = torch.zeros(dims, dtype=torch.int8, device=self.device)
        slots = torch.full(dims, -1, dtype=torch.int32, device=self.device)
        if all(sl.stop > sl.start for sl in src):
            classes[tuple(dst)] = self._classes.view(dims)[tuple(src)]
            slots[tuple(dst)] = self._slots.view(dims)[tuple(src)]
        slots = slots.view(-1)
        kept = slots >= 0
        positions = torch.nonzero(kept).squeeze(1)
        old = slots[positions].long()
        order = torch.argsort(old)  # keep the surviving voxels in their old order
        old, positions = old[order], positions[order]
        k = int(old.numel())
        for name in ("_masks", "_point_counts", "_color_counts", "_color_sums", "_colors", "_feature_counts",
                     "_feature_sums", "_relevance"):
            t = getattr(self, name)
            moved = t[old].clone()
            t[: self._num] = 0
            t[:k] = moved
        self._slot_voxel[: self._num] = -1
        self._slot_voxel[:k] = positions
        slots[positions] = torch.arange(k, dtype=torch.int32, device=self.device)
        self._classes = classes.view(-1)
        self._slots = slots
        self._num = k
        self._offset = self._offset + shift
        self.version += 1
        return shift

    # ------------------------------------------------------------------ snapshots

    def rebuild(self, snapshot, *, pixel_stride: int = 1, far=None, min_opacity: float = 0.0) -> "VoxelMap":
        """Start over from a MapSnapshot: points (opacity >= min_opacity), colours, features, then
        its training cameras. The grid box is kept; relevance is 0 until it is set again."""
        opacities = as_tensor(snapshot.opacities, "snapshot.opacities", (None,), device=self.device)
        keep = opacities >= min_opacity
        means = as_tensor(snapshot.means, "snapshot.means", (None, 3), device=self.device)[keep]
        colors = as_tensor(snapshot.colors, "snapshot.colors", (None, 3), device=self.device)[keep]
        features = None
        if snapshot.features is not None:
            features = as_tensor(snapshot.features, "snapshot.features", (keep.shape[0], None),
                                 device=self.device)[keep]
        if means.shape[0] == 0:
            raise ValueError(f"snapshot.means: no point with opacity >= {min_opacity} (empty point cloud)")
        self.clear()
        if features is not None and self._feature_dim is not None and features.shape[1] != self._feature_dim:
            self._feature_dim = None  # a new feature space
        self.integrate_points(means, colors, features)
        self.integrate_cameras(snapshot.cameras, pixel_stride=pixel_stride, far=far)
        return self

    @classmethod
    def from_snapshot(cls, snapshot, voxel_size: float, *, lower=None, upper=None, padding: float = 0.05,
                      device=None, max_directions: int = 486, pixel_stride: int = 1, far=None,
                      min_opacity: float = 0.0) -> "VoxelMap":
        """Build a map from a MapSnapshot (see `rebuild`).

        The box defaults to the bounding box of the points grown by `padding` times its size
        plus one voxel on every side.
        """
        if lower is None or upper is None:
            means = as_tensor(snapshot.means, "snapshot.means", (None, 3), dtype=torch.float64)
            if means.shape[0] == 0:
                raise ValueError("snapshot.means: empty point cloud, expected [M, 3] with M > 0")
            lo, hi = means.min(0).values.numpy(), means.max(0).values.numpy()
            margin = padding * (hi - lo) + voxel_size
            lower = lo - margin if lower is None else lower
            upper = hi + margin if upper is None else upper
        vmap = cls(lower, upper, voxel_size, device=device, max_directions=max_directions)
        return vmap.rebuild(snapshot, pixel_stride=pixel_stride, far=far, min_opacity=min_opacity)

    def __repr__(self) -> str:
        return (f"VoxelMap(dims={self.dims}, voxel_size={self.voxel_size}, lower={self.lower.tolist()}, "
                f"occupied={self._num}, device={self.device!r})")
