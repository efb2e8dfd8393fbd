"""The online map of an episode: RGB-D frames -> StreamingDataset -> StreamingTrainer (splat and
semantic field) -> MapSnapshot -> VoxelMap with the query's relevance.

    mapper = OnlineMapper(scene, config, "find the ladder", device="cpu", seed=0)
    mapper.add_frame(frame)                 # a PosedFrame with rgb, depth and labels
    mapper.train(steps)                     # integrate new frames, then train `steps` steps
    update = mapper.update(robot_xy, index)  # MapUpdate: snapshot, voxel_map (relevance set), timings

Decisions:
- The semantic field's box is the scene's bounds grown by `semantic.bounds_margin` (the robot's
  operating area); the VoxelMap is a rolling grid of `map.extent` centred on the robot's (x, y)
  at every update (the paper's grid "centred on the robot"), z from `map.z_low`.
- Every update rebuilds the VoxelMap from the current snapshot (`VoxelMap.rebuild`): the splat
  moves as it trains, so incremental integration would keep stale points. The snapshot's
  training cameras are at most `map.max_cameras` frames drawn with a Generator seeded by
  (seed, update index): the same episode draws the same cameras.
- The query is embedded once with the configured encoder's text side (offline default:
  label-text / MiniLM, so paraphrases match by embedding similarity) and handed to the map as
  `set_query`: LERF relevance against `semantic.relevance.negatives`, or clamped cosine.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np
import torch

from vista.data.frame import PosedFrame
from vista.data.streaming import StreamingDataset
from vista.explore.config import EpisodeConfig
from vista.map.voxel_map import VoxelMap
from vista.semantic import CANONICAL_NEGATIVES, encode_query, encoders_from_config, field_trainer_from_config
from vista.splat.snapshot import MapSnapshot
from vista.splat.streaming import StreamingConfig, StreamingTrainer

__all__ = ["MapUpdate", "OnlineMapper", "episode_encoders"]


def episode_encoders(config: EpisodeConfig, labels, device: str):
    """The (image, text) encoder pair of an episode: `config.encoder`, its text side read from
    `config.text_cache` when one is given (vista.explore.text_cache)."""
    if config.text_cache is None:
        return encoders_from_config(config.encoder, labels=labels, device=device)
    from vista.explore.text_cache import CachedTextEncoder
    from vista.semantic import LabelTextEncoder

    options = dict(config.encoder)
    name, text = options.pop("name"), options.pop("text", None)
    if name != "label-text":
        raise ValueError(f"text_cache: only the label-text encoder embeds fixed texts that a cache can hold; "
                         f"encoder.name is {name!r}")
    cached = CachedTextEncoder(config.text_cache, device=device)
    if text is not None and text != cached.model:
        raise ValueError(f"text_cache: {config.text_cache} holds {cached.model!r} embeddings, encoder.text is {text!r}")
    return LabelTextEncoder(labels, text_encoder=cached, device=device, **options), cached


@dataclass
class MapUpdate:
    """One rebuild of the map.

    Attributes:
        index: the update's number in the episode (0, 1, ...).
        snapshot: the splat's MapSnapshot (means, colours, opacities, features, cameras).
        voxel_map: the VoxelMap rebuilt from it, relevance set for the query.
        timings: seconds of "snapshot" and "voxel_map".
    """

    index: int
    snapshot: MapSnapshot
    voxel_map: VoxelMap
    timings: dict[str, float] = field(default_factory=dict)


class OnlineMapper:
    """Splat + semantic field trained online, published as a VoxelMap (module docstring).

    Args:
        scene: the vista.sim Scene (label table for the offline encoder, bounds for the field).
        config: the episode's configuration.
        query: the search query as text.
        device: "cpu" / "cuda:0".
        seed: seeds training noise, the field's pixel sampling and the camera subsets.
        encoders: an (image, text) encoder pair to reuse (e.g. across episodes), else built
            from `config.encoder`.
    """

    def __init__(self, scene, config: EpisodeConfig, query: str, *, device: str, seed: int, encoders=None):
        self.config = config
        self.device = device
        self.seed = int(seed)
        semantic = dict(config.semantic)
        relevance = dict(semantic.pop("relevance", None) or {})
        self.relevance_mode = relevance.get("mode", "lerf")
        if self.relevance_mode not in ("lerf", "cosine"):
            raise ValueError(f"semantic.relevance.mode: expected 'lerf' or 'cosine', got {self.relevance_mode!r}")
        self.temperature = float(relevance.get("temperature", 10.0))
        negatives = tuple(relevance.get("negatives", CANONICAL_NEGATIVES))
        if encoders is None:
            encoders = episode_encoders(config, scene.labels, device)
        self.image_encoder, self.text_encoder = encoders
        self.query = encode_query(self.text_encoder, query, negatives)
        lower, upper = scene.bounds
        self.field_trainer = field_trainer_from_config(semantic, lower, upper, self.image_encoder, device=device,
                                                       seed=self.seed)
        self.dataset = StreamingDataset()
        self.trainer = StreamingTrainer(self.dataset, StreamingConfig.from_dict(config.streaming), device=device,
                                        seed=self.seed, field_trainer=self.field_trainer)
        m = config.map
        self.extent = np.asarray(m.extent, dtype=np.float64)
        start = scene.start_state.numpy().astype(np.float64)
        self._z_centre = m.z_low + 0.5 * self.extent[2]
        centre = np.array([start[0], start[1], self._z_centre])
        self.voxel_map = VoxelMap(centre - self.extent / 2, centre + self.extent / 2, m.voxel_size, device=device,
                                  max_directions=m.max_directions)
        self.updates = 0
        self.steps = 0
        self._query_set = False

    @property
    def frames(self) -> int:
        return len(self.dataset)

    @property
    def gaussians(self) -> int:
        return len(self.trainer.model)

    def add_frame(self, frame: PosedFrame) -> None:
        if frame.depth is None or frame.labels is None:
            raise ValueError(f"frame {frame.name!r}: an episode frame needs depth and labels (RGB-D + labels)")
        self.dataset.append(frame)

    def train(self, steps: int) -> int:
        """Integrate the frames that arrived, then train `steps` steps (once there is a model).
        Returns the steps run."""
        self.trainer.poll()
        if steps <= 0 or self.trainer.trainer is None or len(self.trainer.model) == 0:
            return 0
        self.trainer.train(int(steps))
        self.steps += int(steps)
        return int(steps)

    def update(self, robot_xy) -> MapUpdate:
        """Rebuild the VoxelMap around the robot from the current splat (module docstring)."""
        timings = {}
        clock = _time.perf_counter()
        self.trainer.poll()
        rng = np.random.default_rng([self.seed, self.updates, 0x5A])
        snapshot = self.trainer.snapshot(self.config.map.max_cameras, rng)
        timings["snapshot"] = _time.perf_counter() - clock
        clock = _time.perf_counter()
        m = self.config.map
        xy = np.asarray(robot_xy, dtype=np.float64).reshape(2)
        self.voxel_map.recenter(np.array([xy[0], xy[1], self._z_centre]))
        self.voxel_map.rebuild(snapshot, pixel_stride=m.pixel_stride, far=m.far, min_opacity=m.min_opacity)
        if not self._query_set:
            # The map keeps the query through rebuilds once it has features to score.
            self._set_query()
        timings["voxel_map"] = _time.perf_counter() - clock
        update = MapUpdate(self.updates, snapshot, self.voxel_map, timings)
        self.updates += 1
        return update

    def _set_query(self) -> None:
        if self.voxel_map.feature_dim is None:
            return
        q = self.query
        negatives = q.negatives if self.relevance_mode == "lerf" else None
        self.voxel_map.set_query(q.positive.to(self.device), None if negatives is None else negatives.to(self.device),
                                 temperature=self.temperature)
        self._query_set = True

    @torch.no_grad()
    def point_relevance(self, snapshot: MapSnapshot) -> torch.Tensor:
        """[M] the query's relevance of every snapshot point (for logging)."""
        if snapshot.features is None or snapshot.features.shape[0] == 0:
            return torch.zeros(snapshot.means.shape[0], device=snapshot.means.device)
        mode = self.relevance_mode
        values = self.query.relevance(snapshot.features, mode=mode, temperature=self.temperature)
        return values.clamp(min=0.0) if mode == "cosine" else values
