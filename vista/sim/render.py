"""The simulator's ray-cast RGB / depth / label renderer and an optional depth-sensor model.

`Renderer(scene, device=)` uploads the scene once (a wp.Mesh BVH plus per-face labels and
materials) and renders any batch of poses in one kernel launch (vista_kernels/raycast.py,
dim = B * H * W). Outputs are torch tensors on the renderer's device, written in place by the
kernel through wp.from_torch (no copies, no host synchronisation), on torch's current CUDA
stream so that torch code reading the outputs is ordered after the kernel.

Decisions:
- Depth is the camera-frame z of the hit (not the ray length), 0 where the ray misses; label 0
  and the background colour on a miss. `RenderSettings.max_distance` is the far clip.
- The depth-sensor model (`DepthSensorModel`) is applied after rendering with torch ops:
  Gaussian noise with standard deviation `noise_std_per_m * z` (grows linearly with range),
  then max range (z > max_range -> 0), then dropout (each pixel zeroed with probability
  `dropout`). It is off by default (the renderer returns exact depth). Its randomness comes from
  a torch.Generator on the depth image's device seeded from (seed, call index): the same numbers
  for the same seed on the same device (CPU and CUDA generators differ), drawn where the image is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import warp as wp

from vista_kernels.camera import Pinhole
from vista_kernels.raycast import SceneArrays, Shading, Texture, cast_rays, render_views
from vista import device as vista_device
from vista.cameras import Cameras
from vista.checks import as_tensor, check_positive
from vista.sim.shapes import TEXTURE_KINDS


@dataclass
class RenderedViews:
    """A batch of rendered views (torch tensors on the renderer's device).

    Attributes:
        rgb: [B, H, W, 3] float32 in [0, 1].
        depth: [B, H, W] float32 camera-frame z in metres, 0 = no return.
        labels: [B, H, W] int32 label ids, 0 = nothing hit.
    """

    rgb: torch.Tensor
    depth: torch.Tensor
    labels: torch.Tensor


@dataclass(frozen=True)
class RenderSettings:
    """Lighting and clipping of the renderer.

    Attributes:
        light_dir: direction towards the distant light (world frame, normalised here).
        ambient: fraction of light that reaches surfaces facing away from the light, in [0, 1].
        background: colour where rays hit nothing.
        max_distance: far clip in metres.
    """

    light_dir: tuple[float, float, float] = (0.35, 0.25, 0.9)
    ambient: float = 0.35
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_distance: float = 100.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.ambient <= 1.0:
            raise ValueError(f"ambient: expected a value in [0, 1], got {self.ambient!r}")
        check_positive(self.max_distance, "max_distance")
        if not np.linalg.norm(self.light_dir) > 0:
            raise ValueError(f"light_dir: expected a non-zero vector, got {self.light_dir!r}")


@dataclass
class DepthSensorModel:
    """Range-dependent noise, dropout and max range of a depth camera (all off by default).

    Attributes:
        noise_std_per_m: standard deviation of the depth noise per metre of depth (sigma = k z).
        dropout: probability that a pixel returns no depth (0).
        max_range: returns beyond this depth (metres) read 0.
        seed: seed of the noise; every call to `apply` advances an internal call counter.
    """

    noise_std_per_m: float = 0.0
    dropout: float = 0.0
    max_range: float = math.inf
    seed: int = 0
    _calls: int = field(default=0, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (self.noise_std_per_m >= 0 and math.isfinite(self.noise_std_per_m)):
            raise ValueError(f"noise_std_per_m: expected a finite value >= 0, got {self.noise_std_per_m!r}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout: expected a probability in [0, 1), got {self.dropout!r}")
        if not self.max_range > 0:
            raise ValueError(f"max_range: expected > 0, got {self.max_range!r}")

    def apply(self, depth: torch.Tensor) -> torch.Tensor:
        """Noisy copy of depth [...] (0 stays 0); deterministic per (seed, call index)."""
        generator = torch.Generator(device=depth.device).manual_seed(int(self.seed) * 1_000_003 + self._calls)
        self._calls += 1
        out = depth.clone()
        valid = out > 0
        if self.noise_std_per_m > 0:
            noise = torch.randn(out.shape, generator=generator, device=out.device, dtype=out.dtype)
            out = torch.where(valid, out + noise * self.noise_std_per_m * out, out)
            out = torch.clamp(out, min=0.0)
        out = torch.where(out > self.max_range, torch.zeros_like(out), out)
        if self.dropout > 0:
            drop = torch.rand(out.shape, generator=generator, device=out.device) < self.dropout
            out = torch.where(drop, torch.zeros_like(out), out)
        return out


class Renderer:
    """Ray-casting renderer of one scene on one device.

    Args:
        scene: anything with vertices [V, 3], faces [F, 3], face_labels [F], face_materials [F]
            and materials (list of vista.sim.shapes.Material): a `vista.sim.Scene`.
        device: Warp/torch device (default vista.device.default()).
        settings: lighting and far clip.
        depth_sensor: optional `DepthSensorModel` applied to every rendered depth image.
    """

    def __init__(self, scene, device=None, settings: RenderSettings | None = None,
                 depth_sensor: DepthSensorModel | None = None):
        self.device = vista_device.resolve(device)
        self.settings = settings or RenderSettings()
        self.depth_sensor = depth_sensor
        vertices = np.ascontiguousarray(np.asarray(scene.vertices, dtype=np.float32))
        faces = np.ascontiguousarray(np.asarray(scene.faces, dtype=np.int32))
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
            raise ValueError(f"scene.vertices: expected shape [V > 0, 3], got {list(vertices.shape)}")
        if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
            raise ValueError(f"scene.faces: expected shape [F > 0, 3], got {list(faces.shape)}")
        if faces.min() < 0 or faces.max() >= len(vertices):
            raise ValueError(f"scene.faces: indices must lie in [0, {len(vertices)})")
        face_labels = np.asarray(scene.face_labels, dtype=np.int32)
        face_materials = np.asarray(scene.face_materials, dtype=np.int32)
        for name, array in (("face_labels", face_labels), ("face_materials", face_materials)):
            if array.shape != (len(faces),):
                raise ValueError(f"scene.{name}: expected shape [{len(faces)}], got {list(array.shape)}")
        if face_materials.min() < 0 or face_materials.max() >= len(scene.materials):
            raise ValueError(f"scene.face_materials: indices must lie in [0, {len(scene.materials)})")
        with wp.ScopedDevice(self.device):
            self._points = wp.array(vertices, dtype=wp.vec3)
            self._indices = wp.array(faces.reshape(-1), dtype=wp.int32)
            self.mesh = wp.Mesh(points=self._points, indices=self._indices)
            textures = []
            for material in scene.materials:
                tex = Texture()
                tex.kind = TEXTURE_KINDS[material.kind]
                tex.color_a = wp.vec3(*material.color_a)
                tex.color_b = wp.vec3(*material.color_b)
                tex.scale = float(material.scale)
                tex.axis = wp.vec3(*material.axis)
                textures.append(tex)
            self._scene = SceneArrays()
            self._scene.mesh = self.mesh.id
            self._scene.face_labels = wp.array(face_labels, dtype=wp.int32)
            self._scene.face_materials = wp.array(face_materials, dtype=wp.int32)
            self._scene.textures = wp.array(textures, dtype=Texture)
            # The kernels run on torch's current stream (see _stream): finish the uploads and the
            # BVH build on Warp's stream first.
            wp.synchronize_device(self.device)
        self._face_labels_torch = torch.as_tensor(face_labels, device=self.device)
        light = np.asarray(self.settings.light_dir, dtype=np.float64)
        light = light / np.linalg.norm(light)
        self._shading = Shading()
        self._shading.light_dir = wp.vec3(*light)
        self._shading.ambient = float(self.settings.ambient)
        self._shading.background = wp.vec3(*self.settings.background)
        self._shading.max_distance = float(self.settings.max_distance)

    def _stream(self):
        """Torch's current CUDA stream as a Warp stream (None on the CPU), so the kernels are
        ordered with the torch ops that allocate their inputs and read their outputs."""
        return wp.stream_from_torch(self.device) if self.device.startswith("cuda") else None

    def render(self, cameras: Cameras, out: RenderedViews | None = None) -> RenderedViews:
        """Render B views.

        Args:
            cameras: the B cameras (vista.cameras.Cameras: shared K, c2w [B, 4, 4], width x height).
            out: optional preallocated RenderedViews (contiguous, on this device, float32 /
                float32 / int32 of the shapes below) written in place, e.g. for a control loop
                that renders every step without allocating.

        Returns:
            RenderedViews with rgb [B, H, W, 3], depth [B, H, W], labels [B, H, W] int32 (`out`
            itself when given; with a depth-sensor model its depth is replaced in place too).
        """
        if not isinstance(cameras, Cameras):
            raise ValueError(f"cameras: expected a vista.cameras.Cameras, got {type(cameras).__name__}")
        K = cameras.K.double()
        c2w = cameras.c2w.to(self.device)
        width, height = cameras.width, cameras.height
        batch = int(c2w.shape[0])
        cam = Pinhole()
        cam.fx, cam.fy = float(K[0, 0]), float(K[1, 1])
        cam.cx, cam.cy = float(K[0, 2]), float(K[1, 2])
        cam.width, cam.height = int(width), int(height)
        if out is None:
            rgb = torch.empty((batch, height, width, 3), dtype=torch.float32, device=self.device)
            depth = torch.empty((batch, height, width), dtype=torch.float32, device=self.device)
            labels = torch.empty((batch, height, width), dtype=torch.int32, device=self.device)
        else:
            rgb, depth, labels = out.rgb, out.depth, out.labels
            for name, tensor, shape, dtype in (("rgb", rgb, (batch, height, width, 3), torch.float32),
                                               ("depth", depth, (batch, height, width), torch.float32),
                                               ("labels", labels, (batch, height, width), torch.int32)):
                if (tuple(tensor.shape) != shape or tensor.dtype != dtype or not tensor.is_contiguous()
                        or str(tensor.device) != str(torch.device(self.device))):
                    raise ValueError(f"out.{name}: expected a contiguous {dtype} tensor of shape {list(shape)} on "
                                     f"{self.device}, got {tensor.dtype} {list(tensor.shape)} on {tensor.device}")
        if batch > 0:
            wp.launch(
                render_views,
                dim=batch * height * width,
                inputs=[self._scene, self._shading, cam, wp.from_torch(c2w.contiguous(), dtype=wp.mat44)],
                outputs=[
                    wp.from_torch(rgb.view(-1, 3), dtype=wp.vec3),
                    wp.from_torch(depth.view(-1)),
                    wp.from_torch(labels.view(-1)),
                ],
                device=self.device,
                stream=self._stream(),
            )
        if self.depth_sensor is not None:
            noisy = self.depth_sensor.apply(depth)
            if out is None:
                depth = noisy
            else:
                depth.copy_(noisy)
        return out if out is not None else RenderedViews(rgb=rgb, depth=depth, labels=labels)

    def cast(self, origins, directions, max_distance=None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Closest hits of N rays.

        Args:
            origins: [N, 3] ray origins, world frame.
            directions: [N, 3] directions (normalised here; zero-length rejected).
            max_distance: scalar or [N] far limit in metres (default: settings.max_distance).

        Returns:
            (t [N] hit distance in metres, -1 on a miss; face [N] int32, -1 on a miss;
            label [N] int32, 0 on a miss).
        """
        origins = as_tensor(origins, "origins", (None, 3), device=self.device)
        directions = as_tensor(directions, "directions", (origins.shape[0], 3), device=self.device)
        norms = directions.norm(dim=1, keepdim=True)
        if bool((norms <= 1e-12).any()):
            raise ValueError("directions: contains zero-length vectors")
        directions = (directions / norms).contiguous()
        count = int(origins.shape[0])
        if max_distance is None:
            max_distance = self.settings.max_distance
        max_t = as_tensor(max_distance, "max_distance", device=self.device).expand(count).contiguous()
        t = torch.empty(count, dtype=torch.float32, device=self.device)
        face = torch.empty(count, dtype=torch.int32, device=self.device)
        if count:
            wp.launch(
                cast_rays,
                dim=count,
                inputs=[
                    self.mesh.id,
                    wp.from_torch(origins, dtype=wp.vec3),
                    wp.from_torch(directions, dtype=wp.vec3),
                    wp.from_torch(max_t),
                ],
                outputs=[wp.from_torch(t), wp.from_torch(face)],
                device=self.device,
                stream=self._stream(),
            )
        label = torch.where(face >= 0, self._face_labels_torch[face.clamp(min=0).long()], torch.zeros_like(face))
        return t, face, label
