"""One closed-loop object-search episode (paper Sec. V-B, in simulation).

    episode = Episode(scene, "find the ladder", VistaPlanner(), EpisodeConfig(), seed=0, device="cpu")
    result = episode.run()            # EpisodeResult: success, ttr, spl, detections, timings, ...

The loop, at a step `sim.dt` of the robot's clock t (vista.robot: simulated time for the
simulated robot, wall time for MAVLink or Spot):
1. every 1 / camera_rate s the simulator renders RGB, depth and labels at the robot's camera
   pose and the frame goes into the StreamingDataset;
2. the splat and the semantic field train `train_steps_per_second` steps per second of t (the
   fraction carries over), so with the simulated robot the map a planner sees at time t does not
   depend on the machine's speed;
3. every `replan_period` s the map is rebuilt (snapshot -> VoxelMap with the query's relevance),
   the target detector runs (vista.plan.detect_targets / confirmed), and, after the
   initialisation turn, the method plans and the robot receives the plan's waypoints;
4. the robot advances dt through the RobotInterface (vista.robot: state, send_trajectory, hold,
   advance); a collision ends the episode.
The episode ends at the first confirmed detection (success when its centroid is within
`success.radius` of an instance of the target class, else a wrong detection), at a collision, or
at the budget (timeout).

Decisions:
- With the simulated robot, planning, mapping and detection take no simulated time (the robot
  keeps executing its previous plan while a real system would compute); wall times are recorded
  per replan and the real-time factor (simulated / wall seconds) is reported beside. With a
  wall-clock robot the computation takes real time, as on hardware, and training that falls
  behind is capped at one replan period's worth (the rest is counted in `notes`).
- Initialisation (the paper: "the robot turns in a small circle about its starting pose"): an
  on-the-spot turn by `init.turn` radians at the yaw-rate limit, one heading set point every
  `init.chunk` s; frames, training and detection run during it, planning starts after it.
- The confirmed detection with the highest mean relevance (detect_targets' order) is the one the
  robot reports; every detection of every map update is recorded.
- A planner error (e.g. a start boxed in by the inflated obstacles of a young map) is logged,
  counted in `planner_errors` with its message, and the robot holds until the next replan.
- Planners inflate obstacles by the robot's radius plus `planning.margin` (config.EpisodeConfig
  says why); the robot collides with its true radius.
- Collision: a step the simulated robot refused (it would have entered an obstacle: its
  `collisions` count), or a measured state inside an obstacle (robots that do not know the scene).
- The trajectory is recorded at every step: the same seed gives the same trajectory on one
  device with the simulated robot (the CPU tests check it).
- The perception trace (vista.explore.trace, `trace.min_pixels`): the target's pixels in every
  frame's label image, its voxels, relevance and view sectors at every replan, the rules every
  unconfirmed detection failed, and the times the target first reached each stage.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time as _time

import numpy as np
import torch

from vista import device as vista_device
from vista.cameras import Cameras
from vista.data.frame import PosedFrame
from vista.geometry import intrinsics_from_fov
from vista.explore.config import EpisodeConfig
from vista.explore.mapping import episode_mapper
from vista.explore.results import EpisodeResult
from vista.explore.trace import PerceptionTrace, map_quality
from vista.explore.truth import SearchTruth
from vista.metrics.search import spl
from vista.online import MapUpdate
from vista.plan import PlannerInput, detect_targets, failed_rules
from vista.plan.types import Planner
from vista.robot.interface import RobotInterface
from vista.sim.capture import robot_for

log = logging.getLogger(__name__)

__all__ = ["Episode", "episode_budget", "init_duration"]


def init_duration(config: EpisodeConfig, model) -> float:
    """Seconds of the initialisation turn: `init.turn` at the yaw-rate limit in `init.chunk` steps."""
    if config.init.turn <= 0:
        return 0.0
    chunks = int(math.ceil(config.init.turn / (model.max_yaw_rate * config.init.chunk) - 1e-9))
    return chunks * config.init.chunk


def episode_budget(config: EpisodeConfig, shortest_path: float | None, model) -> float:
    """The episode's time budget (s): `sim.budget`, or with `sim.budget_factor` k the
    initialisation turn plus k * l / max_speed for SPL's shortest path l (`sim.budget` when no
    goal is reachable, l = None)."""
    factor = config.sim.budget_factor
    if factor is None or shortest_path is None:
        return float(config.sim.budget)
    return init_duration(config, model) + float(factor) * float(shortest_path) / float(model.max_speed)

# Errors a planner may raise on a young or degenerate map; anything else is a bug and propagates.
PLANNER_ERRORS = (ValueError,)


class Episode:
    """One search of `scene` for `query` with `method` (module docstring).

    Args:
        scene: a vista.sim Scene.
        query: the text the planner is given ("find the ladder", "something to climb up").
        method: a vista.plan Planner (VistaPlanner, a baseline of vista.plan.baselines, ...).
        config: the episode's EpisodeConfig.
        seed: seeds training noise, the field and the camera subsets (the method has its own seed).
        target: the class whose instances count as success (default: the scene's target).
        device: default vista.device.default().
        robot: a vista.robot RobotInterface at the scene's start (default: a SimulatedRobot with
            the scene's collisions, made and closed by the episode); the caller closes its own.
        encoders: an (image, text) encoder pair to reuse across episodes.
        logger: an EpisodeRecording (vista.explore.recording) for run.rrd, or None.
        progress: a callable progress(seconds_of_simulated_time_done) or None.
        method_params: the method's parameters, recorded in the result.
    """

    def __init__(self, scene, query: str, method: Planner, config: EpisodeConfig | None = None, seed: int = 0, *,
                 target: str | None = None, device: str | None = None, robot: RobotInterface | None = None,
                 encoders=None, logger=None, progress=None, method_params: dict | None = None):
        if not isinstance(method, Planner):
            raise ValueError(f"method: expected a vista.plan Planner (name, reset, plan), got {type(method).__name__}")
        if not isinstance(query, str) or not query.strip():
            raise ValueError(f"query: expected a non-empty text, got {query!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: expected an int >= 0, got {seed!r}")
        self.config = config or EpisodeConfig()
        if not isinstance(self.config, EpisodeConfig):
            raise ValueError(f"config: expected an EpisodeConfig, got {type(self.config).__name__}")
        self.scene = scene
        self.query = query
        self.method = method
        self.seed = int(seed)
        self.target = target or scene.target.name
        self.device = vista_device.resolve(device)
        self.model = robot_for(scene)
        # Planners see the robot with the planning margin added to its radius (EpisodeConfig).
        self.planning_model = dataclasses.replace(self.model, radius=self.model.radius + self.config.planning_margin)
        if robot is not None and not isinstance(robot, RobotInterface):
            raise ValueError(f"robot: expected a vista.robot RobotInterface (state, send_trajectory, hold, advance), "
                             f"got {type(robot).__name__}")
        self._own_robot = robot is None
        if robot is None:
            from vista.robot.sim_robot import SimulatedRobot

            robot = SimulatedRobot(self.model, scene.start_state, scene)
        self.robot = robot
        self.truth = SearchTruth.of(scene, self.target, self.config.success.radius)
        self.encoders = encoders
        self.logger = logger
        self.progress = progress
        self.method_params = method_params or {}

    # -------------------------------------------------------------------------------- pieces

    def _frame(self, renderer, K: torch.Tensor, state: np.ndarray, t: float, index: int) -> PosedFrame:
        c2w = self.model.camera_c2w(torch.as_tensor(state, dtype=torch.float32))
        cam = self.config.camera
        views = renderer.render(Cameras(K, c2w[None].to(self.device), cam.width, cam.height))
        return PosedFrame(rgb=views.rgb[0].cpu(), K=K.clone(), c2w=c2w.cpu(), depth=views.depth[0].cpu(),
                          timestamp=float(t), labels=views.labels[0].cpu(), name=f"frame_{index:05d}")

    def _detections(self, update: MapUpdate, t: float) -> tuple[list[dict], dict | None]:
        d = self.config.detect
        found = detect_targets(update.voxel_map, threshold=d.threshold, view_sectors=d.view_sectors,
                               z_range=self.config.detect_band, observed=update.observed)
        records, chosen = [], None
        distance = self.truth.distance(np.array([det.centroid[:2] for det in found]).reshape(-1, 2))
        for det, dist in zip(found, distance):
            record = det.to_dict()
            failed = failed_rules(det, d)
            ok = not failed  # vista.plan.confirmed(det, d)
            record.update(time=float(t), update=update.index, confirmed=ok, failed=list(failed),
                          distance=None if not math.isfinite(dist) else float(dist),
                          correct=bool(dist <= self.truth.radius))
            records.append(record)
            if ok and chosen is None:
                chosen = record
        return records, chosen

    def _map_quality(self, update: MapUpdate) -> dict:
        """The map against the truth at a replan (vista.explore.trace.map_quality)."""
        return map_quality(update.voxel_map, self.truth, self.config.detect.view_sectors)

    # -------------------------------------------------------------------------------- loop

    def run(self) -> EpisodeResult:
        try:
            return self._run()
        finally:
            self.robot.hold()
            if self._own_robot:
                self.robot.close()

    def _run(self) -> EpisodeResult:
        cfg = self.config
        sim = cfg.sim
        eps = 1e-6  # clock comparisons: the simulated clock sums dt in float steps
        wall_start = _time.perf_counter()
        mapper = episode_mapper(self.scene, cfg, self.query, target=self.target, device=self.device, seed=self.seed,
                                encoders=self.encoders)
        renderer = self.scene.renderer(self.device)
        K = intrinsics_from_fov(cfg.camera.fov_deg, cfg.camera.width, cfg.camera.height)
        self.method.reset()
        trace = PerceptionTrace(self.scene.labels, self.target, min_pixels=cfg.trace.min_pixels)
        dt = sim.dt
        max_yaw = self.model.max_yaw_rate
        init_chunks = int(math.ceil(cfg.init.turn / (max_yaw * cfg.init.chunk) - 1e-9)) if cfg.init.turn > 0 else 0
        init_end = init_duration(cfg, self.model)
        budget = episode_budget(cfg, self.truth.shortest_path, self.model)
        state = self.robot.state()
        clock0 = state.time
        start = state.planar
        trajectory = [[0.0, *start.tolist()]]
        visited = [start[:2].copy()]
        detections, replans, errors = [], [], []
        chosen, failure, end_time = None, None, None
        owed, trained_until, skipped = 0.0, 0.0, 0
        next_frame = next_replan = next_chunk = 0.0
        chunk = 0
        path_length = 0.0
        collided = False
        room_entry = 0.0 if bool(self.truth.in_target_room(start[None, :2])[0]) else None
        min_distance = float(self.truth.distance(start[None, :2])[0])
        replan_index = 0
        spent = {"render": 0.0, "train": 0.0, "map": 0.0, "detect": 0.0, "plan": 0.0, "robot": 0.0}
        t = 0.0
        while t < budget - eps:
            s = state.planar
            clock = _time.perf_counter()
            if t >= next_frame - eps:
                frame = self._frame(renderer, K, s, t, mapper.frames)
                mapper.add_frame(frame)
                trace.frame(t, frame.labels)
                if self.logger is not None:
                    self.logger.frame(frame, t, self.scene.labels)
                while next_frame <= t + eps:
                    next_frame += 1.0 / sim.camera_rate
            spent["render"] += _time.perf_counter() - clock
            owed += sim.train_steps_per_second * (t - trained_until)
            trained_until = t
            n = int(math.floor(owed + 1e-9))
            cap = max(1, int(math.ceil(sim.train_steps_per_second * sim.replan_period)))
            if n > cap:  # only a wall-clock robot gets here: the computation fell behind real time
                skipped += n - cap
                owed -= n - cap
                n = cap
            owed -= n
            clock = _time.perf_counter()
            mapper.train(n)
            spent["train"] += _time.perf_counter() - clock
            if chunk < init_chunks and t >= next_chunk - eps:
                turned = min((chunk + 1) * max_yaw * cfg.init.chunk, cfg.init.turn)
                self.robot.send_trajectory(np.array([[start[0], start[1], start[2] + turned]]))
                chunk += 1
                next_chunk += cfg.init.chunk
            replan_due = t >= next_replan - eps
            if replan_due:
                while next_replan <= t + eps:
                    next_replan += sim.replan_period
            # The map is published once the splat and the field have trained (an untrained field
            # scores every point alike).
            if replan_due and mapper.ready:
                record = {"index": len(replans), "time": float(t), "planned": False}
                clock = _time.perf_counter()
                update = mapper.update(s[:2])
                record["map_seconds"] = _time.perf_counter() - clock
                record.update(gaussians=mapper.gaussians, occupied=int(update.voxel_map.num_occupied),
                              **self._map_quality(update))
                clock = _time.perf_counter()
                found, best = self._detections(update, t)
                record["detect_seconds"] = _time.perf_counter() - clock
                detections.extend(found)
                record["detections"] = len(found)
                plan = None
                if best is not None:
                    chosen, end_time = best, t
                    failure = None if best["correct"] else "wrong_detection"
                elif t >= init_end - eps:
                    clock = _time.perf_counter()
                    try:
                        plan = self.method.plan(PlannerInput(s, update.voxel_map, self.planning_model,
                                                             replan_index=replan_index, time=t,
                                                             snapshot=update.snapshot, visited_xy=np.asarray(visited)))
                    except PLANNER_ERRORS as error:
                        errors.append(f"t={t:.1f} s: {error}")
                        log.warning("%s: replan %d at t=%.1f s failed: %s", self.method.name, replan_index, t, error)
                        self.robot.hold()
                    record["plan_seconds"] = _time.perf_counter() - clock
                    if plan is not None:
                        self.robot.send_trajectory(plan.states)
                        record.update(planned=True, score=float(plan.score), timings=dict(plan.timings),
                                      candidates=int(plan.candidates.count))
                    replan_index += 1
                replans.append(record)
                spent["map"] += record["map_seconds"]
                spent["detect"] += record["detect_seconds"]
                spent["plan"] += record.get("plan_seconds", 0.0)
                if self.logger is not None:
                    self.logger.update(update, mapper, plan, found, t, np.asarray(trajectory)[:, 1:3], s)
                if chosen is not None:
                    break
            clock = _time.perf_counter()
            state = self.robot.advance(dt)
            spent["robot"] += _time.perf_counter() - clock
            t = round(state.time - clock0, 9)  # the clock sums float steps: no 1e-13 residues in records
            s_next = state.planar
            path_length += float(np.linalg.norm(s_next[:2] - s[:2]))
            trajectory.append([float(t), *s_next.tolist()])
            if np.linalg.norm(s_next[:2] - visited[-1]) > 1e-3:
                visited.append(s_next[:2].copy())
            if room_entry is None and bool(self.truth.in_target_room(s_next[None, :2])[0]):
                room_entry = float(t)
            min_distance = min(min_distance, float(self.truth.distance(s_next[None, :2])[0]))
            if self.progress is not None:
                self.progress(t)
            collided = state.collisions > 0 or bool(self.model.collides(self.scene, s_next))
            if collided:
                failure, end_time = "collision", float(t)
                break
        if end_time is None:
            failure, end_time = "timeout", float(min(t, budget))
        success = chosen is not None and failure is None
        wall = _time.perf_counter() - wall_start
        traj = np.asarray(trajectory, dtype=np.float64)
        notes = []
        if self.truth.count == 0:
            notes.append(f"the scene holds no instance of {self.target!r}: only a failure is possible")
        elif self.truth.shortest_path is None:
            notes.append(f"no free cell within {self.truth.radius} m of a {self.target!r} is reachable from the start")
        if errors:
            notes.append(f"{len(errors)} replans failed; the robot held until the next one")
        if skipped:
            notes.append(f"{skipped} training steps skipped: the computation fell behind the robot's wall clock")
        result = EpisodeResult(
            method=self.method.name, params=self.method_params, scene=_scene_record(self.scene), query=self.query,
            target=self.target, seed=self.seed, device=self.device, success=bool(success), failure=failure,
            ttr=float(end_time) if success else None, end_time=float(end_time),
            spl=spl(bool(success), self.truth.shortest_path, path_length), path_length=float(path_length),
            shortest_path=self.truth.shortest_path, target_instances=self.truth.count, found=chosen,
            detections=detections, replans=replans, planner_errors=errors,
            collisions=max(int(state.collisions), int(collided)), frames=mapper.frames, train_steps=mapper.steps,
            gaussians=mapper.gaussians, init_time=float(init_end), budget=float(budget), wall_seconds=float(wall),
            wall_breakdown=spent,
            real_time_factor=float(end_time / wall) if wall > 0 else None, target_room_entry=room_entry,
            min_target_distance=min_distance if math.isfinite(min_distance) else None,
            trajectory={"time": traj[:, 0].tolist(), "x": traj[:, 1].tolist(), "y": traj[:, 2].tolist(),
                        "yaw": traj[:, 3].tolist()},
            robot=getattr(self.robot, "clock", "sim"), config=cfg.to_dict(), notes=notes,
            trace=trace.to_dict(replans, detections))
        if self.logger is not None:
            self.logger.finish(result)
        return result


def _scene_record(scene) -> dict:
    t = scene.target
    return {"name": scene.name, "seed": int(scene.seed), "layout": scene.layout.to_dict(), "target": t.name,
            "distance_class": t.distance_class, "path_distance": float(t.path_distance),
            "visible_fraction": float(t.visible_fraction), "start": scene.start_state.numpy().astype(float).tolist()}
