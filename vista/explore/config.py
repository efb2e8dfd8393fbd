"""Configuration of one object-search episode: frozen dataclasses, the schema of the episode part
of configs/explore/explore.yaml (`sim`, `init`, `camera`, `map` (vista.online.MapConfig, from
configs/map), `detect`, `success`, `trace`, `planning.margin`, `perception`, `splat.streaming`
(vista.splat.StreamingConfig), `semantic` (vista.semantic.SemanticConfig)) plus the `encoder`
mapping, which the encoder registry validates (its options depend on its `name`). The robot is
the study's (configs/robot, vista.robot.make_robot). explore.yaml starts every group from these
defaults (vista.study.configs.register_schemas; `schema/episode` holds the fields that are no
group of their own) and holds the study's changes.

    cfg = to_config(EpisodeConfig, {"sim": {"budget": 5.0}, "planning_margin": 0.2})   # this layout
    cfg = vista.study.explore.episode_config(hydra_cfg)   # from the composed explore config
    cfg = EpisodeConfig()                                  # the library defaults

`episode_config` picks the episode's keys out of the study's config (`planning.margin`,
`splat.streaming`; the study's `method`, `scene`, `seed`, ... live beside them); to_config
raises ConfigError (a ValueError) for an unknown key or a bad value inside a group, naming its path.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field

from vista.checks import require_ints, require_non_negative, require_positive
from vista.online.config import MapConfig, check_perception
from vista.plan.config import DetectConfig
from vista.semantic.config import SemanticConfig
from vista.splat.streaming import StreamingConfig

__all__ = ["CameraConfig", "EpisodeConfig", "InitConfig", "MapConfig", "SimConfig", "SuccessConfig", "TraceConfig"]


@dataclass(frozen=True)
class SimConfig:
    """Simulated time (seconds). The loop advances by `dt`; the camera renders every
    1 / camera_rate s, the splat trains `train_steps_per_second` steps per simulated second (the
    fractional part carries over), the map is rebuilt and the planner called every
    `replan_period` s, and the episode ends at its budget at the latest: `budget` s (the paper's
    battery limit), or, with `budget_factor` k, the initialisation turn plus k times the time the
    shortest path to the goal region takes at the speed limit (the same rule for every method;
    `budget` where no goal is reachable). See `episode_budget`.
    """

    dt: float = 0.1
    budget: float = 60.0
    budget_factor: float | None = None
    camera_rate: float = 2.0
    train_steps_per_second: float = 10.0
    replan_period: float = 1.0

    def __post_init__(self) -> None:
        require_positive(self, "dt", "budget", "camera_rate", "replan_period")
        require_non_negative(self, "train_steps_per_second")
        if self.budget_factor is not None and not (isinstance(self.budget_factor, (int, float))
                                                   and not isinstance(self.budget_factor, bool)
                                                   and math.isfinite(self.budget_factor) and self.budget_factor > 0):
            raise ValueError(f"budget_factor: expected null or a positive number, got {self.budget_factor!r}")
        if self.replan_period < self.dt - 1e-12:
            raise ValueError(f"replan_period: expected at least one step dt={self.dt}, got {self.replan_period!r}")
        if 1.0 / self.camera_rate < self.dt - 1e-12:
            raise ValueError(f"camera_rate: expected at most one frame per step (1 / dt = {1 / self.dt:g} Hz), "
                             f"got {self.camera_rate!r}")


@dataclass(frozen=True)
class InitConfig:
    """The paper's initialisation phase: the robot turns on the spot by `turn` radians (a full
    circle by default) at its yaw-rate limit, one heading set point every `chunk` seconds."""

    turn: float = 2 * math.pi
    chunk: float = 0.5

    def __post_init__(self) -> None:
        require_non_negative(self, "turn")
        require_positive(self, "chunk")


@dataclass(frozen=True)
class CameraConfig:
    """The robot's RGB-D camera (the simulator renders RGB, depth and labels)."""

    width: int = 64
    height: int = 48
    fov_deg: float = 70.0

    def __post_init__(self) -> None:
        require_ints(self, 8, "width", "height")
        if not 0 < self.fov_deg < 180:
            raise ValueError(f"fov_deg: expected a value in (0, 180), got {self.fov_deg!r}")


@dataclass(frozen=True)
class SuccessConfig:
    """A confirmed detection succeeds when its centroid lies within `radius` metres (horizontal)
    of the footprint of an instance of the target class; the same radius defines SPL's goal region."""

    radius: float = 1.0

    def __post_init__(self) -> None:
        require_positive(self, "radius")


@dataclass(frozen=True)
class TraceConfig:
    """The perception trace (vista.explore.trace): a camera frame shows the target when at least
    `min_pixels` of its pixels carry the target class's label."""

    min_pixels: int = 4

    def __post_init__(self) -> None:
        require_ints(self, 1, "min_pixels")


@dataclass(frozen=True)
class EpisodeConfig:
    """Every parameter of an episode. `streaming` and `semantic` are configs/splat's `streaming`
    part and configs/semantic; `encoder` is the configs/encoder mapping (its `name` picks the
    encoder, which checks its options). `text_cache`: the path of a text-embedding cache standing
    in for the encoder's text model (vista.explore.text_cache).

    `detect_band` (explore.yaml: `detect_band`, metres): only occupied voxels whose centre lies in
    this height range form detections (vista.plan.detect_targets' z_range): the floor's voxel
    layers are left out, where a blurred semantic field spreads an object's features into a
    floor "object" (two of five CPU-default episodes confirmed such a blob before this rule).

    `perception` (explore.yaml: `perception`): the rung of the perception ablation ladder every
    method runs on (vista.online.mapper): "learned" (the splat and the semantic field),
    "oracle_semantics" (the learned splat, relevance from the simulator's labels) or
    "oracle_map" (the simulator's depth and labels of the captured frames, no splat).

    `planning_margin` (explore.yaml: `planning.margin`, metres): planners inflate obstacles by the
    robot radius plus this, the usual safety margin of a navigation stack. The simulator collides
    against objects' bounding boxes while the map holds their true shape (a traffic cone's box is
    0.4 m wide, its body at the robot's height 0.25 m), and the path follower cuts corners by up to
    its switching tolerance."""

    sim: SimConfig = field(default_factory=SimConfig)
    init: InitConfig = field(default_factory=InitConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    map: MapConfig = field(default_factory=MapConfig)
    detect: DetectConfig = field(default_factory=DetectConfig)
    success: SuccessConfig = field(default_factory=SuccessConfig)
    trace: TraceConfig = field(default_factory=TraceConfig)
    planning_margin: float = 0.1
    detect_band: tuple[float, float] = (0.1, 2.3)
    streaming: StreamingConfig = field(default_factory=lambda: StreamingConfig(iterations_per_frame=0))
    semantic: SemanticConfig = field(default_factory=SemanticConfig)
    encoder: dict = field(default_factory=lambda: {"name": "label-text", "text": "minilm"})
    text_cache: str | None = None
    perception: str = "learned"

    def __post_init__(self) -> None:
        check_perception(self.perception)
        require_non_negative(self, "planning_margin")
        band = self.detect_band
        if len(band) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in band) \
                or not band[0] < band[1]:
            raise ValueError(f"detect_band: expected (low, high) metres with low < high, got {band!r}")
        iterations = self.streaming.iterations_per_frame
        if iterations != 0:
            raise ValueError("splat.streaming.iterations_per_frame: expected 0 in an episode (training follows "
                             f"sim.train_steps_per_second in simulated time), got {iterations!r}")
        if self.text_cache is not None and not (isinstance(self.text_cache, str) and self.text_cache):
            raise ValueError("text_cache: expected null or the path of a text-embedding cache, "
                             f"got {self.text_cache!r}")
        if not isinstance(self.encoder, typing.Mapping) or "name" not in self.encoder:
            raise ValueError(f"encoder: expected a mapping with a 'name' (configs/encoder), got {self.encoder!r}")

    def to_dict(self) -> dict:
        """Plain data (tuples as lists): what results.json records as the episode's protocol."""
        import json

        return json.loads(json.dumps(dataclasses.asdict(self)))
