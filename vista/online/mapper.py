"""The one online mapper: posed RGB-D frames -> StreamingTrainer (splat + semantic field) ->
MapSnapshot -> rolling VoxelMap -> the query's relevance, the map that detection and planning
read. The closed-loop episode (vista.explore.mapping.episode_mapper), the bag replay
(vista.robot.replay) and the notebook (through the episode) all run this class.

    mapper = OnlineMapper(MapConfig(), StreamingConfig(), center=(x, y), device="cpu", seed=0,
                          semantic=cfg_semantic, encoders=(image, text), query="find the ladder")
    mapper.add_frame(frame)                 # a PosedFrame with depth (labels for the oracle rungs)
    mapper.train(steps)                     # integrate new frames, then train `steps` steps
    update = mapper.update(robot_xy)        # MapUpdate: snapshot, voxel_map (relevance set), observed, timings

It lives in vista.online, the stage between the splat and the planner (DESIGN.md), so that
neither entry point (vista.explore, vista.robot) imports the other's code.

Decisions:
- Every update rebuilds the VoxelMap from the current snapshot (`VoxelMap.rebuild`): the splat
  moves as it trains, so incremental integration would keep stale points. The grid is re-centred
  on the (x, y) handed to `update`, z from `map.z_low` (null: the z handed to it). The snapshot's
  training cameras are at most `map.max_cameras` frames drawn with a Generator seeded by
  (seed, update index): the same run draws the same cameras.
- The semantic field's box is `field_bounds` (default: the grid's first box) grown by
  `semantic.bounds_margin`. The query is embedded once with the text encoder and scored on
  every rebuilt map by vista.semantic.voxel_relevance (`semantic.relevance`: LERF against the
  canonical negatives, or clamped cosine), the one relevance of a VoxelMap.
- Beside the field's relevance, every update carries the relevance the camera observed in each
  occupied voxel (`MapUpdate.observed`, vista.online.observations): every pixel of every frame,
  lifted with its sensor depth, scored by the query on the image encoder's own features at that
  pixel (the features the field is trained on, encoded once per frame) and averaged over the
  pixel's own surface within one patch (`map.observed_depth_tolerance`: a patch's feature does
  not bleed across a depth edge onto the near layer; vista.online.observations). The stopping rule's
  "observed" test reads it (vista.plan.detect), so the field's extrapolation cannot confirm a
  target by itself. On the oracle rungs the observation is the label relevance itself.
- `perception` (the ablation ladder, vista.online.config.PERCEPTIONS): "learned" as above;
  "oracle_semantics": the same splat, relevance from the simulator's labels
  (vista.online.oracle: 1 on voxels holding a captured point of the target class, else 0), the
  semantic field off (it only reads the splat: the splat trains as with it); "oracle_map": no
  splat and no training, the map of the captured frames' rendered depth (every valid pixel's
  point, every frame's camera: "unobserved" still means seen by no frame) with the same label
  relevance. The oracle knows the query's target class (`target_label`), never its text.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np
import torch

from vista.checks import as_tensor
from vista.data.frame import PosedFrame
from vista.data.streaming import StreamingDataset
from vista.map.voxel_map import VoxelMap
from vista.online.config import MapConfig, check_perception
from vista.online.observations import ObservedRelevance, surface_relevance
from vista.online.oracle import CapturedSurfaces, label_relevance
from vista.splat.snapshot import MapSnapshot
from vista.splat.streaming import StreamingConfig, StreamingTrainer

__all__ = ["MapUpdate", "OnlineMapper"]


@dataclass
class MapUpdate:
    """One rebuild of the map.

    Attributes:
        index: the update's number (0, 1, ...).
        snapshot: the MapSnapshot the map was built from (the splat's, or the oracle map's
            captured points and cameras).
        voxel_map: the VoxelMap rebuilt from it, relevance set for the query.
        observed: (sums [N], counts [N]) float64 per occupied voxel (order of
            `voxel_map.occupied_indices()`): the summed observed relevance and the observations
            behind it (module docstring); None without a query.
        timings: seconds of "snapshot" and "voxel_map" (rebuild and relevance).
    """

    index: int
    snapshot: MapSnapshot
    voxel_map: VoxelMap
    observed: tuple[torch.Tensor, torch.Tensor] | None = None
    timings: dict[str, float] = field(default_factory=dict)


class OnlineMapper:
    """Splat + semantic field trained online, published as a VoxelMap (module docstring).

    Args:
        config: the map's MapConfig.
        streaming: the StreamingTrainer's StreamingConfig.
        center: (x, y) or (x, y, z) metres, the first grid's centre (z only with z_low null).
        device: "cpu" / "cuda:0".
        seed: seeds training noise, the field's pixel sampling and the camera subsets.
        semantic: a vista.semantic.SemanticConfig (or a mapping of its fields: configs/semantic), or
            None: no semantic field (no relevance with perception "learned").
        encoders: the (image, text) encoder pair; required with `semantic` and "learned".
        query: the query's text (embedded with the text encoder for "learned"), or None.
        field_bounds: (lower [3], upper [3]) of the field's box before the margin.
        perception: "learned" | "oracle_semantics" | "oracle_map" (module docstring).
        target_label: the target class's label id; required by the oracle rungs.
    """

    def __init__(self, config: MapConfig, streaming: StreamingConfig, *, center, device: str, seed: int,
                 semantic=None, encoders=None, query: str | None = None, field_bounds=None,
                 perception: str = "learned", target_label: int | None = None):
        from vista.semantic import encode_query, field_trainer_from_config
        from vista.config import to_config
        from vista.semantic import SemanticConfig
        from vista.semantic.relevance import RelevanceConfig

        if not isinstance(config, MapConfig):
            raise ValueError(f"config: expected a vista.online MapConfig, got {type(config).__name__}")
        if not isinstance(streaming, StreamingConfig):
            raise ValueError(f"streaming: expected a vista.splat StreamingConfig, got {type(streaming).__name__}")
        self.perception = check_perception(perception)
        learned = self.perception == "learned"
        if not learned and (isinstance(target_label, bool) or not isinstance(target_label, int) or target_label < 0):
            raise ValueError(f"target_label: perception {self.perception!r} needs the target class's label id "
                             f"(an int >= 0), got {target_label!r}")
        semantic = None if semantic is None else to_config(SemanticConfig, semantic, "semantic")
        if query is not None and (not isinstance(query, str) or not query.strip()):
            raise ValueError(f"query: expected a non-empty text or None, got {query!r}")
        if learned and query is not None and semantic is None:
            raise ValueError("query: the learned map scores a query with the semantic field; semantic is None")
        self.config = config
        self.device = device
        self.seed = int(seed)
        self.target_label = None if learned else int(target_label)
        self.query_text = query
        self.relevance = RelevanceConfig() if semantic is None else semantic.relevance
        self.query = None
        self.image_encoder = self.text_encoder = None
        use_field = learned and semantic is not None
        if use_field:
            if encoders is None or len(encoders) != 2:
                raise ValueError("encoders: the semantic field needs the (image, text) encoder pair, got "
                                 f"{encoders!r}")
            self.image_encoder, self.text_encoder = encoders
            if query is not None:
                self.query = encode_query(self.text_encoder, query, self.relevance.negatives)
        self.extent = np.asarray(config.extent, dtype=np.float64)
        centre = self._grid_centre(center)
        if field_bounds is None:
            field_bounds = (centre - self.extent / 2, centre + self.extent / 2)
        lower, upper = field_bounds
        self.field_trainer = None
        if use_field:
            self.field_trainer = field_trainer_from_config(semantic, lower, upper, self.image_encoder, device=device,
                                                           seed=self.seed)
        self.dataset = StreamingDataset()
        self.trainer = None
        if self.perception != "oracle_map":
            self.trainer = StreamingTrainer(self.dataset, streaming, device=device, seed=self.seed,
                                            field_trainer=self.field_trainer)
        self.surfaces = None if learned else CapturedSurfaces(device=device)
        self.voxel_map = VoxelMap(centre - self.extent / 2, centre + self.extent / 2, config.voxel_size, device=device,
                                  max_directions=config.max_directions)
        self.observations = None
        if self.query is not None:
            field_box = self.field_trainer.field
            self.observations = ObservedRelevance(field_box.lower.cpu(), field_box.upper.cpu(),
                                                  voxel_size=config.voxel_size, origin=self.voxel_map.lower,
                                                  device=device)
        self.updates = 0
        self.snapshot: MapSnapshot | None = None

    # ------------------------------------------------------------------ state

    @property
    def frames(self) -> int:
        return len(self.dataset)

    @property
    def gaussians(self) -> int:
        """Gaussians of the splat (0 without one: perception "oracle_map")."""
        return 0 if self.trainer is None else len(self.trainer.model)

    @property
    def steps(self) -> int:
        """Training steps run so far."""
        return 0 if self.trainer is None else self.trainer.step_count

    @property
    def ready(self) -> bool:
        """Whether a map can be published: the splat has trained (an untrained field scores every
        point alike); the oracle map: a frame has arrived."""
        return self.frames > 0 if self.trainer is None else self.steps > 0

    def _grid_centre(self, center) -> np.ndarray:
        c = as_tensor(center, "center", None, dtype=torch.float64).reshape(-1).numpy()
        if c.shape[0] not in (2, 3):
            raise ValueError(f"center: expected (x, y) or (x, y, z) metres, got {c.tolist()}")
        if self.config.z_low is not None:
            return np.array([c[0], c[1], self.config.z_low + 0.5 * self.extent[2]])
        if c.shape[0] != 3:
            raise ValueError(f"center: map.z_low is null (the grid follows the given height): expected (x, y, z), "
                             f"got {c.tolist()}")
        return c

    # ------------------------------------------------------------------ frames and training

    def add_frame(self, frame: PosedFrame) -> None:
        """Append a frame to the stream (the oracle rungs also back-project its depth and labels)."""
        if not isinstance(frame, PosedFrame):
            raise ValueError(f"frame: expected a vista.data PosedFrame, got {type(frame).__name__}")
        if frame.depth is None:
            raise ValueError(f"frame {frame.name!r}: the online map needs RGB-D frames (depth is None)")
        if self.surfaces is not None:
            self.surfaces.add(frame)
        if self.observations is not None:
            self._observe(frame)
        self.dataset.append(frame)

    @torch.no_grad()
    def _observe(self, frame: PosedFrame) -> None:
        """Add the frame's per-pixel observed relevance (module docstring) to `observations`."""
        from vista.semantic.field import distillation_targets, distillation_targets_torch

        trainer = self.field_trainer
        features = trainer.features_of(frame)
        depth = frame.depth.to(trainer.device, torch.float32)
        pixels = torch.arange(frame.height * frame.width, dtype=torch.int32, device=trainer.device)
        box = trainer.field
        if box.config.backend == "warp":
            points, targets, weights = distillation_targets(depth, pixels, features, frame.K, frame.c2w,
                                                            box.lower, box.upper)
        else:
            points, targets, weights = distillation_targets_torch(depth, pixels, features, frame.K.to(trainer.device),
                                                                  frame.c2w.to(trainer.device), box.lower, box.upper)
        values = self.query.relevance(targets, mode=self.relevance.mode, temperature=self.relevance.temperature)
        if self.relevance.mode == "cosine":
            values = values.clamp(min=0.0)
        tolerance = self.config.observed_depth_tolerance
        if tolerance is not None:  # each pixel's surface within one patch (vista.online.observations)
            patch = max(-(-frame.height // features.shape[0]), -(-frame.width // features.shape[1]))
            values = surface_relevance(values.reshape(frame.height, frame.width), depth, radius=patch - 1,
                                       tolerance=tolerance).reshape(-1)
        self.observations.add(points, values, weights)

    def poll(self) -> None:
        """Integrate the frames that arrived (and train `streaming.iterations_per_frame` steps after
        each, the replay's pace)."""
        if self.trainer is not None:
            self.trainer.poll()

    def train(self, steps: int) -> int:
        """Integrate the frames that arrived, then train `steps` steps (once there is a model).
        Returns the steps run (0 without a splat)."""
        if self.trainer is None:
            return 0
        self.trainer.poll()
        if steps <= 0 or self.trainer.trainer is None or len(self.trainer.model) == 0:
            return 0
        self.trainer.train(int(steps))
        return int(steps)

    # ------------------------------------------------------------------ map

    def update(self, center) -> MapUpdate:
        """Rebuild the VoxelMap around `center` ((x, y) or (x, y, z)) from the current splat (or
        the captured truth) and set the query's relevance on it (module docstring)."""
        timings = {}
        clock = _time.perf_counter()
        if self.trainer is None:
            snapshot = self.surfaces.snapshot()
        else:
            self.trainer.poll()
            rng = np.random.default_rng([self.seed, self.updates, 0x5A])
            snapshot = self.trainer.snapshot(self.config.max_cameras, rng)
        timings["snapshot"] = _time.perf_counter() - clock
        clock = _time.perf_counter()
        m = self.config
        self.voxel_map.recenter(self._grid_centre(center))
        self.voxel_map.rebuild(snapshot, pixel_stride=m.pixel_stride, far=m.far, min_opacity=m.min_opacity)
        self._set_relevance()
        observed = self.observed()
        timings["voxel_map"] = _time.perf_counter() - clock
        update = MapUpdate(self.updates, snapshot, self.voxel_map, observed, timings)
        self.updates += 1
        self.snapshot = snapshot
        return update

    def _set_relevance(self) -> None:
        from vista.semantic import voxel_relevance

        vmap = self.voxel_map
        if self.target_label is not None:
            label_relevance(vmap, self.surfaces.points, self.surfaces.labels, self.target_label)
        elif self.query is not None and vmap.feature_sums is not None:
            voxel_relevance(vmap, self.query, mode=self.relevance.mode, temperature=self.relevance.temperature)

    def observed(self) -> tuple[torch.Tensor, torch.Tensor] | None:
        """Per occupied voxel of the current map: (sums, counts) of observed relevance (MapUpdate.observed)."""
        vmap = self.voxel_map
        if self.target_label is not None:
            values = vmap.relevance.double()
            return values, torch.ones_like(values)
        if self.observations is None:
            return None
        return self.observations.lookup(vmap.voxel_centers())

    @torch.no_grad()
    def point_relevance(self, snapshot: MapSnapshot) -> torch.Tensor:
        """[M] the query's relevance of every snapshot point (for logging): of its feature
        (learned), or of the voxel it lies in (oracle rungs; 0 outside the occupied voxels)."""
        count = snapshot.means.shape[0]
        if self.target_label is not None:
            if self.voxel_map.num_occupied == 0:
                return torch.zeros(count, device=snapshot.means.device)
            slots = self.voxel_map.locate(snapshot.means)
            values = self.voxel_map.relevance
            return torch.where(slots >= 0, values[slots.clamp(min=0)], torch.zeros(count, device=values.device))
        if self.query is None or snapshot.features is None or count == 0:
            return torch.zeros(count, device=snapshot.means.device)
        mode = self.relevance.mode
        values = self.query.relevance(snapshot.features, mode=mode, temperature=self.relevance.temperature)
        return values.clamp(min=0.0) if mode == "cosine" else values
