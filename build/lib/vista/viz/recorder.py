"""Headless Rerun recording of scenes, cameras, point clouds, trajectories and scalars.

`Recorder(path)` streams everything to an .rrd file (no viewer needed; `spawn=True` also opens
a viewer). Entity paths come from `vista.viz.entities`. The default blueprint shows the 3D
view of WORLD next to the images of every camera logged so far, and a time-series view once a
scalar was logged; it is re-sent when a new camera or the first scalar appears.

Decisions:
- The world is logged as right-handed z up; a camera entity carries the OpenCV camera-to-world
  as a Transform3D and a Pinhole with camera_xyz = RDF (x right, y down, z forward), so its
  images project into the 3D view.
- Colour images are stored as 8-bit RGB, depth as float32 metres (`meter=1`), labels as 16-bit
  segmentation images; the label table becomes an AnnotationContext on the camera entity
  (Rerun looks annotation contexts up the entity tree) with one colour per id from a fixed
  golden-ratio hue palette, so the same id has the same colour in every run.
- Time: `log_camera(time=t)` sets the TIME timeline (seconds), `log_scalar(step=s)` the STEP
  timeline; other calls are logged on whichever timeline the previous `set_time`, or static
  when `static=True`.
"""

from __future__ import annotations

import colorsys
import logging
import os
import pathlib
import uuid

import numpy as np

from vista.viz import entities


def _numpy(value, name: str, dtype=np.float32, shape: tuple | None = None) -> np.ndarray:
    if value is None:
        raise ValueError(f"{name}: expected an array, got None")
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    array = np.asarray(value)
    if array.dtype == object:
        raise ValueError(f"{name}: expected a numeric array, got dtype=object")
    array = array.astype(dtype, copy=False)
    if shape is not None:
        ok = array.ndim == len(shape) and all(e is None or a == e for a, e in zip(array.shape, shape))
        if not ok:
            pretty = "[" + ", ".join("*" if e is None else str(e) for e in shape) + "]"
            raise ValueError(f"{name}: expected shape {pretty}, got {list(array.shape)}")
    if np.issubdtype(array.dtype, np.floating) and not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return np.ascontiguousarray(array)


def _colors(value, name: str, count: int) -> np.ndarray:
    """[N, 3|4] colours, floats in [0, 1] or integers in [0, 255], to uint8."""
    array = np.asarray(value.detach().cpu().numpy() if hasattr(value, "detach") else value)
    if array.ndim == 1:
        array = np.broadcast_to(array, (count, array.shape[0]))
    if array.ndim != 2 or array.shape[0] != count or array.shape[1] not in (3, 4):
        raise ValueError(f"{name}: expected shape [{count}, 3] or [{count}, 4], got {list(array.shape)}")
    if np.issubdtype(array.dtype, np.floating):
        array = np.clip(array, 0.0, 1.0) * 255.0 + 0.5
    return np.ascontiguousarray(array.astype(np.uint8))


def label_color(label_id: int) -> tuple[int, int, int]:
    """A fixed, well-spread colour per label id (golden-ratio hue steps)."""
    hue = (label_id * 0.618033988749895) % 1.0
    r, g, b = colorsys.hsv_to_rgb(hue, 0.65, 0.95)
    return int(r * 255), int(g * 255), int(b * 255)


class Recorder:
    """Writes a Rerun recording (.rrd) without a viewer.

    Args:
        path: the .rrd file to write (parent folders are created).
        application_id: Rerun application id (blueprints are stored per application).
        spawn: also start a Rerun viewer and stream to it.
        connect: also stream to a running viewer at this gRPC url (e.g.
            "rerun+http://127.0.0.1:9876/proxy", the default of `rerun` started by hand).
        jpeg_quality: store colour images as JPEG of this quality (1-100) instead of raw 8-bit
            pixels: long captures shrink about tenfold. None (default) keeps them lossless.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        application_id: str = "vista",
        *,
        spawn: bool = False,
        connect: str | None = None,
        jpeg_quality: int | None = None,
    ):
        import rerun as rr

        if jpeg_quality is not None and not (isinstance(jpeg_quality, int) and 1 <= jpeg_quality <= 100):
            raise ValueError(f"jpeg_quality: expected an integer in [1, 100] or None, got {jpeg_quality!r}")
        self.jpeg_quality = jpeg_quality
        self._rr = rr
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # A fresh recording id per Recorder: Rerun's default is one id per process, which would
        # merge the separate runs of one process into a single recording in the viewer.
        self._stream = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
        self._live = bool(spawn or connect)
        if self._live:
            if spawn:
                self._stream.spawn(connect=False)
            sinks = [rr.FileSink(str(self.path))] + ([rr.GrpcSink()] if spawn else [])
            if connect and (not spawn or connect != "rerun+http://127.0.0.1:9876/proxy"):
                sinks.append(rr.GrpcSink(connect))
            self._stream.set_sinks(*sinks)
        else:
            self._stream.save(self.path)
        self._cameras: dict[str, set[str]] = {}
        self._scalars: list[str] = []
        self._sent_layout = None
        self._closed = False
        self._stream.log(entities.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._update_blueprint()

    @property
    def stream(self):
        """The underlying rerun.RecordingStream, for logging anything this class does not cover."""
        return self._stream

    # -- time ---------------------------------------------------------------------------------

    def set_time(self, *, time: float | None = None, step: int | None = None) -> None:
        """Set the TIME (seconds) and / or STEP timeline for the following calls."""
        if time is not None:
            if not np.isfinite(time):
                raise ValueError(f"time: expected a finite number of seconds, got {time!r}")
            self._stream.set_time(entities.TIME, duration=float(time))
        if step is not None:
            self._stream.set_time(entities.STEP, sequence=int(step))

    # -- archetypes ---------------------------------------------------------------------------

    def log_mesh(self, entity: str, vertices, faces, vertex_colors=None, *, static: bool = True) -> None:
        """A triangle mesh: vertices [V, 3] metres, faces [F, 3] vertex indices, colours [V, 3]."""
        rr = self._rr
        vertices = _numpy(vertices, "vertices", np.float32, (None, 3))
        faces = _numpy(faces, "faces", np.int64, (None, 3))
        if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
            raise ValueError(f"faces: expected indices in [0, {len(vertices) - 1}], got [{faces.min()}, {faces.max()}]")
        colors = None if vertex_colors is None else _colors(vertex_colors, "vertex_colors", len(vertices))
        mesh = rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces.astype(np.uint32), vertex_colors=colors)
        self._stream.log(entity, mesh, static=static)

    def log_camera(
        self,
        entity: str,
        K,
        c2w,
        width: int,
        height: int,
        rgb=None,
        depth=None,
        labels=None,
        label_table=None,
        time: float | None = None,
    ) -> None:
        """A camera: pose (OpenCV c2w [4, 4]), pinhole (K [3, 3], width x height) and its images.

        rgb [H, W, 3] in [0, 1] (or uint8), depth [H, W] metres (0 = none), labels [H, W] ids,
        label_table: anything `vista.data.nerfstudio.normalize_label_table` accepts.
        """
        rr = self._rr
        K = _numpy(K, "K", np.float64, (3, 3))
        c2w = _numpy(c2w, "c2w", np.float64, (4, 4))
        if int(width) <= 0 or int(height) <= 0:
            raise ValueError(f"width, height: expected positive image size, got {width}x{height}")
        shape = (int(height), int(width))
        if time is not None:
            self.set_time(time=time)
        self._stream.log(
            entity,
            rr.Transform3D(translation=c2w[:3, 3], mat3x3=c2w[:3, :3]),
            rr.Pinhole(image_from_camera=K, resolution=[shape[1], shape[0]], camera_xyz=rr.ViewCoordinates.RDF),
        )
        kinds = self._cameras.setdefault(entity, set())
        if rgb is not None:
            image = rgb.detach().cpu().numpy() if hasattr(rgb, "detach") else np.asarray(rgb)
            if image.shape != shape + (3,):
                raise ValueError(f"rgb: expected shape [{shape[0]}, {shape[1]}, 3], got {list(image.shape)}")
            if np.issubdtype(image.dtype, np.floating):
                image = (np.clip(image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
            archetype = rr.Image(np.ascontiguousarray(image.astype(np.uint8, copy=False)))
            if self.jpeg_quality is not None:
                archetype = archetype.compress(jpeg_quality=self.jpeg_quality)
            self._stream.log(entities.camera_image(entity, entities.RGB), archetype)
            kinds.add(entities.RGB)
        if depth is not None:
            depth = _numpy(depth, "depth", np.float32, shape)
            self._stream.log(entities.camera_image(entity, entities.DEPTH), rr.DepthImage(depth, meter=1.0))
            kinds.add(entities.DEPTH)
        if label_table is not None:
            from vista.data.nerfstudio import normalize_label_table

            table = normalize_label_table(label_table)
            context = rr.AnnotationContext(
                [rr.AnnotationInfo(id=key, label=value["name"], color=label_color(key)) for key, value in table.items()]
            )
            self._stream.log(entity, context, static=True)
        if labels is not None:
            ids = _numpy(labels, "labels", np.int64, shape)
            if ids.size and (ids.min() < 0 or ids.max() > 65535):
                raise ValueError(f"labels: expected ids in [0, 65535], got [{ids.min()}, {ids.max()}]")
            self._stream.log(
                entities.camera_image(entity, entities.LABELS), rr.SegmentationImage(ids.astype(np.uint16))
            )
            kinds.add(entities.LABELS)
        self._update_blueprint()

    def log_frame(self, entity: str, frame, label_table=None) -> None:
        """A `vista.data.PosedFrame` as a camera (pose, pinhole, rgb, depth, labels) at its timestamp."""
        self.log_camera(
            entity, frame.K, frame.c2w, frame.width, frame.height, rgb=frame.rgb, depth=frame.depth,
            labels=frame.labels, label_table=label_table, time=frame.timestamp,
        )

    def log_points(self, entity: str, xyz, colors=None, radii=None, *, static: bool = False) -> None:
        """A point cloud: xyz [N, 3] metres, colours [N, 3] or [3], radii [N] or a scalar (metres)."""
        rr = self._rr
        xyz = _numpy(xyz, "xyz", np.float32, (None, 3))
        colors = None if colors is None else _colors(colors, "colors", len(xyz))
        if radii is not None:
            radii = _numpy(np.atleast_1d(np.asarray(radii, dtype=np.float32)), "radii", np.float32)
            if radii.shape == (1,):
                radii = np.full(len(xyz), float(radii[0]), np.float32)
            elif radii.shape != (len(xyz),):
                raise ValueError(f"radii: expected shape [{len(xyz)}] or a scalar, got {list(radii.shape)}")
        self._stream.log(entity, rr.Points3D(xyz, colors=colors, radii=radii), static=static)

    def log_trajectory(self, entity: str, xyz, *, color=None, static: bool = False) -> None:
        """A path: xyz [T, 3] metres, drawn as one line strip."""
        rr = self._rr
        xyz = _numpy(xyz, "xyz", np.float32, (None, 3))
        colors = None if color is None else _colors(color, "color", 1)
        self._stream.log(entity, rr.LineStrips3D([xyz], colors=colors), static=static)

    def log_scalar(self, entity: str, value: float, step: int) -> None:
        """One value of a time series on the STEP timeline."""
        value = float(value)
        if not np.isfinite(value):
            raise ValueError(f"value: expected a finite number for {entity!r}, got {value!r}")
        self.set_time(step=step)
        self._stream.log(entity, self._rr.Scalars(value))
        if entity not in self._scalars:
            self._scalars.append(entity)
            self._update_blueprint()

    # -- blueprint ----------------------------------------------------------------------------

    def blueprint(self):
        """The default blueprint: 3D view, one 2D view per camera image, scalar plots."""
        import rerun.blueprint as rrb

        world = rrb.Spatial3DView(name="3D", origin=entities.WORLD)
        images = []
        for camera, kinds in self._cameras.items():
            for kind in (entities.RGB, entities.DEPTH, entities.LABELS):
                if kind in kinds:
                    images.append(
                        rrb.Spatial2DView(
                            name=f"{camera} {kind}", origin=camera, contents=f"$origin/{kind}"
                        )
                    )
        plots = [rrb.TimeSeriesView(name="scalars", origin="/", contents=list(self._scalars))] if self._scalars else []
        right = images + plots
        layout = rrb.Horizontal(world, rrb.Vertical(*right), column_shares=[2, 1]) if right else world
        return rrb.Blueprint(layout, collapse_panels=False)

    def _update_blueprint(self) -> None:
        layout = (tuple((camera, tuple(sorted(kinds))) for camera, kinds in self._cameras.items()), tuple(self._scalars))
        if layout != self._sent_layout:
            self._sent_layout = layout
            self._stream.send_blueprint(self.blueprint())

    # -- lifetime -----------------------------------------------------------------------------

    def flush(self) -> None:
        self._stream.flush()

    def close(self) -> None:
        """Flush and close the file (the .rrd is complete afterwards); safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._stream.flush()
        except RuntimeError as error:
            if not self._live:
                raise
            # An unreachable live viewer must not cost the recording: the file sink is flushed
            # by disconnect() below.
            logging.getLogger(__name__).warning("Recorder: the live viewer did not take the stream (%s); %s is written", error, self.path)
        self._stream.disconnect()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
