"""Configuration of VISTA-Plan and of target detection: frozen dataclasses, the schema of
configs/plan/vista.yaml group by group. Their defaults are the only ones written: the YAML starts
from them (vista.study.configs.register_schemas) and holds what a preset changes.

    cfg = to_config(VistaPlannerConfig, hydra_cfg.plan, "plan")     # vista.config.to_config
    cfg = VistaPlannerConfig.load("my_plan.yaml")                    # a YAML file of overrides

Bad values raise vista.config.ConfigError (a ValueError) naming the key's full path.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field

from vista.checks import require_ints, require_positive
from vista.config import to_config

__all__ = ["DetectConfig", "FrontierConfig", "GMMConfig", "HeadingConfig", "MapConfig", "ScoreConfig",
           "SemanticConfig", "TrajectoryConfig", "VistaPlannerConfig"]


@dataclass(frozen=True)
class MapConfig:
    """Flattening and the search mask. z_band: (low, high) metres (floor and ceiling left out);
    optimistic: search unobserved cells too; blind_spot: unobserved voxels in the cones under and
    over the robot's camera, which it cannot see from where it stands, count as free
    (vista.plan.topdown)."""

    z_band: tuple[float, float] = (0.2, 1.2)
    optimistic: bool = False
    blind_spot: bool = True

    def __post_init__(self) -> None:
        if len(self.z_band) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in self.z_band) \
                or not self.z_band[0] < self.z_band[1]:
            raise ValueError(f"z_band: expected (low, high) with low < high, got {self.z_band!r}")
        if not isinstance(self.optimistic, bool):
            raise ValueError(f"optimistic: expected true or false, got {self.optimistic!r}")
        if not isinstance(self.blind_spot, bool):
            raise ValueError(f"blind_spot: expected true or false, got {self.blind_spot!r}")


@dataclass(frozen=True)
class FrontierConfig:
    """min_cluster_size: frontier clusters with fewer cells are dropped (and counted)."""

    min_cluster_size: int = 3

    def __post_init__(self) -> None:
        require_ints(self, 1, "min_cluster_size")


@dataclass(frozen=True)
class SemanticConfig:
    """top_m: cells of highest semantic value; samples: n categorical samples; min_value: cells
    must exceed it to compete."""

    top_m: int = 64
    samples: int = 128
    min_value: float = 0.0

    def __post_init__(self) -> None:
        require_ints(self, 1, "top_m")
        require_ints(self, 0, "samples")
        if not math.isfinite(self.min_value):
            raise ValueError(f"min_value: expected a finite number, got {self.min_value!r}")


@dataclass(frozen=True)
class GMMConfig:
    """See vista.plan.fit_gmm."""

    components: int = 4
    bic_range: tuple[int, int] | None = None
    min_std: float = 0.2
    max_points: int = 1024
    max_iter: int = 50

    def __post_init__(self) -> None:
        require_ints(self, 1, "components", "max_points", "max_iter")
        require_positive(self, "min_std")
        if self.bic_range is not None and (len(self.bic_range) != 2 or not all(
                isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in self.bic_range)
                or self.bic_range[0] > self.bic_range[1]):
            raise ValueError(f"bic_range: expected null or (lowest, highest) ints >= 1, got {self.bic_range!r}")


@dataclass(frozen=True)
class TrajectoryConfig:
    """count: T targets drawn; waypoints: P per trajectory; period: seconds between waypoints
    (the replan period: spacing = max_speed x period, yaw step = max_yaw_rate x period)."""

    count: int = 256
    waypoints: int = 8
    period: float = 1.0

    def __post_init__(self) -> None:
        require_ints(self, 1, "count", "waypoints")
        require_positive(self, "period")


@dataclass(frozen=True)
class HeadingConfig:
    """min_look_distance: look-at points closer than this to a waypoint are ignored (metres)."""

    min_look_distance: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_look_distance) and self.min_look_distance >= 0):
            raise ValueError(f"min_look_distance: expected a distance >= 0, got {self.min_look_distance!r}")


@dataclass(frozen=True)
class ScoreConfig:
    """VISTA-Score: G = sum_k gamma^(P-k) (c_i G_I + G_S), c_i = max(c * beta^i, c_min) (c_min 0: the
    paper's schedule); the scoring camera
    (width x height pixels, horizontal fov_deg), its draw distance `far` (None: to the grid's
    edge) and ray stride."""

    c: float = 1.0
    beta: float = 0.95
    c_min: float = 0.0
    gamma: float = 0.9
    width: int = 64
    height: int = 48
    fov_deg: float = 70.0
    far: float | None = 6.0
    pixel_stride: int = 1

    def __post_init__(self) -> None:
        if not math.isfinite(self.c) or self.c < 0:
            raise ValueError(f"c: expected a finite weight >= 0, got {self.c!r}")
        if not (math.isfinite(self.beta) and 0 < self.beta <= 1):
            raise ValueError(f"beta: expected a decay in (0, 1], got {self.beta!r}")
        if not (math.isfinite(self.c_min) and 0 <= self.c_min <= self.c):
            raise ValueError(f"c_min: expected a floor in [0, c = {self.c!r}], got {self.c_min!r}")
        if not (math.isfinite(self.gamma) and self.gamma >= 0):
            raise ValueError(f"gamma: expected a discount >= 0, got {self.gamma!r}")
        require_ints(self, 1, "width", "height", "pixel_stride")
        if not 0 < self.fov_deg < 180:
            raise ValueError(f"fov_deg: expected a value in (0, 180), got {self.fov_deg!r}")
        if self.far is not None:
            require_positive(self, "far")


@dataclass(frozen=True)
class DetectConfig:
    """Target detection and the stopping rule (vista.plan.detect_targets / confirmed).

    threshold: voxels with relevance above it form detections; confirm_relevance: a confirmed
    detection's mean relevance is at least this; min_voxels: and it has at least this many
    voxels; min_view_bins: seen from at least this many view sectors; view_sectors: azimuth
    sectors (360 / view_sectors degrees each) the stored view directions are counted in;
    confirm_observed: and the relevance the camera observed in its voxels is at least this
    (vista.plan.detect; None: no such test).
    """

    threshold: float = 0.5
    confirm_relevance: float = 0.6
    min_voxels: int = 4
    min_view_bins: int = 3
    view_sectors: int = 12
    confirm_observed: float | None = None

    def __post_init__(self) -> None:
        for name in ("threshold", "confirm_relevance"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name}: expected a finite number, got {getattr(self, name)!r}")
        if self.confirm_observed is not None and (isinstance(self.confirm_observed, bool)
                                                  or not isinstance(self.confirm_observed, (int, float))
                                                  or not math.isfinite(self.confirm_observed)):
            raise ValueError(f"confirm_observed: expected a finite relevance or null, got {self.confirm_observed!r}")
        require_ints(self, 1, "min_voxels", "min_view_bins", "view_sectors")


@dataclass(frozen=True)
class VistaPlannerConfig:
    """Every parameter of VISTA-Plan (configs/plan/vista.yaml starts from these defaults). `seed`
    with the replan index seeds every random draw, so the same config and input give the same plan."""

    name: str = "vista"
    seed: int = 0
    map: MapConfig = field(default_factory=MapConfig)
    frontiers: FrontierConfig = field(default_factory=FrontierConfig)
    semantic: SemanticConfig = field(default_factory=SemanticConfig)
    gmm: GMMConfig = field(default_factory=GMMConfig)
    trajectories: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    headings: HeadingConfig = field(default_factory=HeadingConfig)
    score: ScoreConfig = field(default_factory=ScoreConfig)
    detect: DetectConfig = field(default_factory=DetectConfig)

    def __post_init__(self) -> None:
        require_ints(self, 0, "seed")

    @classmethod
    def load(cls, path) -> VistaPlannerConfig:
        """Read a YAML file of values (the rest: the defaults)."""
        import yaml

        path = pathlib.Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"planner config {path} does not exist")
        return to_config(cls, yaml.safe_load(path.read_text()), "plan")
