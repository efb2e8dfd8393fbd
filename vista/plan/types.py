"""The typed interface of every exploration planner: what goes in, what comes out.

    class MyPlanner:                       # any class with these members is a `Planner`
        name = "mine"
        def reset(self) -> None: ...       # forget per-episode state (a new episode starts)
        def plan(self, inputs: PlannerInput) -> Plan: ...

The episode loop builds a `PlannerInput` every replan period (robot state, the VoxelMap with
the query's relevance set, the replan index, the time, optionally the splat's MapSnapshot)
and tracks the returned `Plan` (chosen poses [P, 6] and times [P]). VISTA-Plan
(`vista.plan.VistaPlanner`) also fills the candidates with their scores, the flattened map,
the frontiers, the GMM and per-step timings; a baseline fills what it has (a single
candidate is fine).

Conventions: planning data lives on the host as numpy arrays (the graph search and the
clustering are scipy, the GMM numpy); the VoxelMap and scoring stay on their device.
Top-down grids are indexed [i, j] = [x, y], the same as VoxelMap's first two axes: cell (i, j)
covers [lower + (i, j) * cell_size, lower + (i + 1, j + 1) * cell_size) and its centre is at
lower + ((i, j) + 0.5) * cell_size. Poses are [x, y, z, roll, pitch, yaw] (vista.geometry),
planning states [x, y, psi]; metres, radians, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from vista.map.voxel_map import FREE, OCCUPIED, UNOBSERVED
from vista.sim.robot import RobotModel

if TYPE_CHECKING:
    from vista.map.voxel_map import VoxelMap
    from vista.splat.snapshot import MapSnapshot

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNOBSERVED",
    "Candidates",
    "Detection",
    "Frontiers",
    "GaussianMixture2D",
    "Plan",
    "Planner",
    "PlannerInput",
    "TopDownMap",
]


def _finite_array(value, name: str, shape: tuple, dtype=np.float64) -> np.ndarray:
    """`value` as a numpy array of `shape` (None = any size) with finite entries, else ValueError."""
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    array = np.asarray(value, dtype=dtype)
    ok = array.ndim == len(shape) and all(e is None or a == e for a, e in zip(array.shape, shape))
    if not ok:
        pretty = "[" + ", ".join("*" if e is None else str(e) for e in shape) + "]"
        raise ValueError(f"{name}: expected shape {pretty}, got {list(array.shape)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: contains NaN or infinite values ({array.tolist() if array.size <= 6 else '...'})")
    return array


# ---------------------------------------------------------------------------------- the 2D map


@dataclass
class TopDownMap:
    """The VoxelMap flattened over a z band (paper: FlattenVoxelGrid). Made by `vista.plan.flatten`.

    Attributes:
        classes: [nx, ny] int8 class by priority occupied (2) > unobserved (0) > free (1) over the
            band's voxels of each column (a free column has every band voxel observed free).
        semantic: [nx, ny] float32 sum of voxel relevance over the band.
        traversable: [nx, ny] bool free cells whose centre is farther than `robot_radius` from
            every occupied or unobserved cell (the nearest point of the cell's square).
        traversable_optimistic: [nx, ny] bool cells not occupied and farther than `robot_radius`
            from every occupied cell (unobserved space counts as free).
        lower: [2] float64 world (x, y) of the grid's lower corner.
        cell_size: metres (the voxel size).
        z_band: (z_low, z_high) metres, the band actually flattened (whole voxels).
        robot_radius: metres, the inflation radius of the traversability masks.
        known_free: number of unobserved columns declared free because the robot's body had been
            there (`visited_xy` of `flatten`).
        device: the device the map was flattened on (its frontier kernel runs there too).
    """

    classes: np.ndarray
    semantic: np.ndarray
    traversable: np.ndarray
    traversable_optimistic: np.ndarray
    lower: np.ndarray
    cell_size: float
    z_band: tuple[float, float]
    robot_radius: float
    known_free: int = 0
    device: str = "cpu"

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.classes.shape)

    @property
    def upper(self) -> np.ndarray:
        """[2] world (x, y) of the upper corner."""
        return self.lower + np.asarray(self.shape) * self.cell_size

    def cell_centres(self) -> np.ndarray:
        """[nx, ny, 2] float64 world (x, y) of every cell centre."""
        nx, ny = self.shape
        xs = self.lower[0] + (np.arange(nx) + 0.5) * self.cell_size
        ys = self.lower[1] + (np.arange(ny) + 0.5) * self.cell_size
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        return np.stack([gx, gy], axis=-1)

    def centres_of(self, cells) -> np.ndarray:
        """[..., 2] world centres of integer cells [..., 2] (i, j)."""
        return self.lower + (np.asarray(cells, dtype=np.float64) + 0.5) * self.cell_size

    def to_cell(self, xy) -> tuple[np.ndarray, np.ndarray]:
        """(cells [..., 2] int64, inside [...] bool) of world points xy [..., 2]; cells clamped."""
        xy = np.asarray(xy, dtype=np.float64)
        raw = np.floor((xy - self.lower) / self.cell_size).astype(np.int64)
        inside = np.all((raw >= 0) & (raw < np.asarray(self.shape)), axis=-1)
        return np.clip(raw, 0, np.asarray(self.shape) - 1), inside

    def mask(self, optimistic: bool = False) -> np.ndarray:
        """The traversability mask planners search over."""
        return self.traversable_optimistic if optimistic else self.traversable


@dataclass
class Frontiers:
    """Free cells with an unobserved 4-neighbour, and their 8-connected clusters. Made by
    `vista.plan.frontiers`.

    Attributes:
        mask: [nx, ny] bool every frontier cell (before dropping tiny clusters).
        cells: [F, 2] int64 (i, j) of the frontier cells in kept clusters (C order of the grid).
        xy: [F, 2] float64 their world centres.
        labels: [F] int64 cluster index of each kept cell (0 .. C - 1).
        cluster_sizes: [C] int64 cells per kept cluster (clusters ordered by their first cell).
        cluster_centroids: [C, 2] float64 mean world position of each kept cluster.
        dropped_clusters: clusters smaller than the configured minimum size, dropped.
        dropped_cells: frontier cells in those clusters.
    """

    mask: np.ndarray
    cells: np.ndarray
    xy: np.ndarray
    labels: np.ndarray
    cluster_sizes: np.ndarray
    cluster_centroids: np.ndarray
    dropped_clusters: int = 0
    dropped_cells: int = 0

    @property
    def count(self) -> int:
        return int(self.cells.shape[0])

    @property
    def num_clusters(self) -> int:
        return int(self.cluster_sizes.shape[0])


@dataclass
class GaussianMixture2D:
    """A planar target distribution: a Gaussian mixture, or uniform over `support` points.

    Made by `vista.plan.fit_gmm`; `case` says which rule made it ("fit", "bic",
    "fewer_points", "single_point", "uniform"; see fit_gmm's docstring).

    Attributes:
        weights: [C] mixture weights summing to 1 (C = 0 for the uniform case).
        means: [C, 2] metres.
        covariances: [C, 2, 2] m^2, symmetric positive definite.
        support: [M, 2] points sampled uniformly when C = 0 (the reachable cell centres), else None.
        case: the rule that produced the distribution.
        num_points: points it was fitted to (frontier + semantic).
        converged: False when the EM stopped at max_iter before its tolerance.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    support: np.ndarray | None = None
    case: str = "fit"
    num_points: int = 0
    converged: bool = True

    @property
    def num_components(self) -> int:
        return int(self.weights.shape[0])

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """[count, 2] samples, drawn with `rng` (components by weight, then N(mean, cov))."""
        if self.num_components == 0:
            if self.support is None or len(self.support) == 0:
                raise ValueError("GaussianMixture2D: no component and no support to sample from")
            return self.support[rng.integers(0, len(self.support), size=count)].astype(np.float64)
        component = rng.choice(self.num_components, size=count, p=self.weights)
        chol = np.linalg.cholesky(self.covariances)  # [C, 2, 2]
        noise = rng.standard_normal((count, 2))
        return self.means[component] + np.einsum("nij,nj->ni", chol[component], noise)

    def density(self, xy) -> np.ndarray:
        """[N] mixture density at points xy [N, 2] (uniform case: 1 / M at support points, else 0)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.num_components == 0:
            support = np.zeros((0, 2)) if self.support is None else self.support
            hit = (np.abs(xy[:, None] - support[None]).max(-1) < 1e-9).any(1)
            return hit / max(len(support), 1)
        diff = xy[:, None, :] - self.means[None]  # [N, C, 2]
        inv = np.linalg.inv(self.covariances)
        mahal = np.einsum("nci,cij,ncj->nc", diff, inv, diff)
        norm = 1.0 / (2 * math.pi * np.sqrt(np.linalg.det(self.covariances)))
        return (self.weights * norm * np.exp(-0.5 * mahal)).sum(1)


# ---------------------------------------------------------------------------------- targets


@dataclass
class Detection:
    """One connected cluster of occupied voxels whose relevance exceeds the threshold.

    Made by `vista.plan.detect_targets`; `vista.plan.confirmed` decides whether it stops the search.

    Attributes:
        centroid: [3] world mean of the cluster's voxel centres, metres.
        lower, upper: [3] world box of the cluster's voxels (voxel faces), metres.
        voxel_count: voxels in the cluster.
        mean_relevance, max_relevance: over the cluster's voxels.
        view_bins: distinct view-direction sectors (azimuth bins of the stored training-ray
            directions, VISTA-Map's record) over the cluster's voxels.
        voxels: [n, 3] int64 grid indices of the cluster's voxels.
        observed_relevance: the relevance the camera observed in the cluster's voxels (their
            summed observed relevance over their observations, vista.online.observations), or
            None: no observation given or none fell in the cluster.
        observations: the observations behind observed_relevance (pixels; 0 without).
    """

    centroid: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    voxel_count: int
    mean_relevance: float
    max_relevance: float
    view_bins: int
    voxels: np.ndarray
    observed_relevance: float | None = None
    observations: float = 0.0

    @property
    def extent(self) -> np.ndarray:
        """[3] size of the cluster's box, metres."""
        return self.upper - self.lower

    def to_dict(self) -> dict:
        """JSON-ready summary (no voxel list)."""
        return {"centroid": self.centroid.tolist(), "lower": self.lower.tolist(), "upper": self.upper.tolist(),
                "voxel_count": int(self.voxel_count), "mean_relevance": float(self.mean_relevance),
                "max_relevance": float(self.max_relevance), "view_bins": int(self.view_bins),
                "observed_relevance": None if self.observed_relevance is None else float(self.observed_relevance),
                "observations": float(self.observations)}


# ---------------------------------------------------------------------------------- planner I/O


@dataclass
class PlannerInput:
    """Everything a planner sees at one replan.

    Attributes:
        state: [3] robot state s = (x, y, psi), metres and radians.
        voxel_map: the VoxelMap, with the query's relevance set (`set_relevance`, e.g. by
            vista.semantic.voxel_relevance).
        robot: limits (max_speed, max_yaw_rate), collision radius and camera mount (height,
            pitch) shared by every method.
        replan_index: i of the receding-horizon loop (0 for the first plan of an episode).
        time: seconds since the episode started; the plan's times start here.
        snapshot: the splat's MapSnapshot the map was built from, for planners that reason on
            Gaussians (RT-GuIDE); VISTA-Plan does not need it.
        visited_xy: [N, 2] positions the robot's body has occupied (its path so far); columns
            within the robot radius of them are known free where unobserved (see flatten).
    """

    state: np.ndarray
    voxel_map: VoxelMap
    robot: RobotModel
    replan_index: int = 0
    time: float = 0.0
    snapshot: MapSnapshot | None = None
    visited_xy: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.state = _finite_array(self.state, "state", (3,))
        if not isinstance(self.robot, RobotModel):
            raise ValueError(f"robot: expected a vista.sim.RobotModel, got {type(self.robot).__name__}")
        index = self.replan_index
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0:
            raise ValueError(f"replan_index: expected an int >= 0, got {index!r}")
        self.replan_index = int(index)
        if not math.isfinite(float(self.time)):
            raise ValueError(f"time: expected a finite number of seconds, got {self.time!r}")
        self.time = float(self.time)
        if self.visited_xy is not None:
            self.visited_xy = _finite_array(self.visited_xy, "visited_xy", (None, 2))

    @property
    def camera_height(self) -> float:
        return float(self.robot.camera_height)

    @property
    def camera_pitch(self) -> float:
        return float(self.robot.camera_pitch)


@dataclass
class Candidates:
    """The T candidate trajectories of one replan, P waypoints each (waypoint 0 is the first
    pose after the current one).

    Attributes:
        xy: [T, P, 2] waypoint positions, metres.
        yaw: [T, P] headings, radians.
        poses: [T, P, 6] full camera poses (x, y, z, roll, pitch, yaw).
        scores: [T] the planner's score of each (VISTA: eq. 5).
        targets: [T, 2] the goal each trajectory was cut from (its path's end), metres.
        image_gains, semantic_gains: [T, P] per-waypoint G_I and G_S when the planner has them.
    """

    xy: np.ndarray
    yaw: np.ndarray
    poses: np.ndarray
    scores: np.ndarray
    targets: np.ndarray
    image_gains: np.ndarray | None = None
    semantic_gains: np.ndarray | None = None

    @property
    def count(self) -> int:
        return int(self.xy.shape[0])

    @property
    def waypoints(self) -> int:
        return int(self.xy.shape[1])


@dataclass
class Plan:
    """A planner's answer.

    Attributes:
        poses: [P, 6] the chosen trajectory's camera poses (x, y, z, roll, pitch, yaw).
        times: [P] seconds at which the robot should be at each pose (after PlannerInput.time).
        candidates: every candidate with its score (the chosen one is `candidates.xy[best]`).
        best: index of the chosen candidate.
        planner: name of the planner that made it.
        replan_index: the input's replan index.
        c: the geometric weight used (VISTA: c_0 beta^i), None for planners without one.
        top, frontiers, gmm: the flattened map, frontiers and target GMM when the planner made them.
        path_xy: [K, 2] the chosen candidate's full grid path to its goal (start first), if any.
        timings: seconds per step ("flatten", "frontiers", ..., "total").
        counters: events worth counting (duplicates collapsed, waypoints pulled back, ...).
    """

    poses: np.ndarray
    times: np.ndarray
    candidates: Candidates
    best: int
    planner: str
    replan_index: int = 0
    c: float | None = None
    top: TopDownMap | None = None
    frontiers: Frontiers | None = None
    gmm: GaussianMixture2D | None = None
    path_xy: np.ndarray | None = None
    timings: dict[str, float] = field(default_factory=dict)
    counters: dict[str, int] = field(default_factory=dict)

    @property
    def states(self) -> np.ndarray:
        """[P, 3] planning states (x, y, psi) of the chosen poses: PathFollower waypoints."""
        return self.poses[:, [0, 1, 5]].copy()

    @property
    def score(self) -> float:
        return float(self.candidates.scores[self.best])


@runtime_checkable
class Planner(Protocol):
    """What the episode loop calls. VISTA-Plan and the baselines (rtguide, semantic, frontier,
    random) implement it; `reset` starts a new episode (planners with memory clear it)."""

    name: str

    def reset(self) -> None: ...

    def plan(self, inputs: PlannerInput) -> Plan: ...
