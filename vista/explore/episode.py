"""One closed-loop object-search episode (paper Sec. V-B, in simulation).

    episode = Episode(scene, "find the ladder", VistaPlanner(), EpisodeConfig(), seed=0, device="cpu")
    result = episode.run()            # EpisodeResult: success, ttr, spl, detections, timings, ...

    episode = Episode(scene, "find the ladder", VistaPlanner(), EpisodeConfig(), seed=0)
    while not episode.done:           # the same loop, one step at a time (a notebook, a robot's loop)
        state = episode.step()        # EpisodeState: pose, t, mapper (splat, field), voxel_map, plan
    result = episode.result(); episode.close()

`run()` is `start()`, `step()` until `done`, `result()` and `close()`: stepping by hand gives the
same record. What is fixed for the episode lives on the Episode, what a step changes on its
EpisodeState (vista.explore.state); the evaluation against the ground truth (target room entry,
closest approach, the target's voxels per replan, the perception trace, SPL) is an observer
(vista.explore.observers.SearchEvaluation), as is the Rerun recording.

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
from vista.explore.config import EpisodeConfig
from vista.explore.mapping import episode_mapper
from vista.explore.observers import ProgressObserver, SearchEvaluation, check_observers
from vista.explore.state import EpisodeClock, EpisodeResult, EpisodeState
from vista.explore.truth import SearchTruth
from vista.geometry import intrinsics_from_fov
from vista.online import MapUpdate
from vista.plan import PlannerInput, detect_targets, failed_rules
from vista.plan.types import Planner
from vista.robot.interface import RobotInterface
from vista.sim.capture import robot_for

log = logging.getLogger(__name__)

__all__ = ["EPS", "PLANNER_ERRORS", "Episode", "episode_budget", "init_duration"]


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

# Clock comparisons: the simulated clock sums dt in float steps.
EPS = 1e-6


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
        own_robot: close the robot when the episode closes (default: only the one it made).
        encoders: an (image, text) encoder pair to reuse across episodes.
        observers: EpisodeObservers (vista.explore.observers) called at fixed points of every
            step, after the episode's own SearchEvaluation, in order (e.g. an EpisodeRecording).
        progress: a callable progress(seconds_of_simulated_time_done) or None.
        method_params: the method's parameters, recorded in the result.

    Attributes fixed for the episode: `model` (the robot's RobotModel), `planning_model` (with the
    planning margin), `truth` (SearchTruth), `budget` and `init_time` (s), `evaluation` (the
    SearchEvaluation); `state` (EpisodeState) is None until `start()`.
    """

    def __init__(self, scene, query: str, method: Planner, config: EpisodeConfig | None = None, seed: int = 0, *,
                 target: str | None = None, device: str | None = None, robot: RobotInterface | None = None,
                 own_robot: bool | None = None, encoders=None, observers=(), progress=None,
                 method_params: dict | None = None):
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
        self._own_robot = robot is None if own_robot is None else bool(own_robot)
        if robot is None:
            from vista.robot.sim_robot import SimulatedRobot

            robot = SimulatedRobot(self.model, scene.start_state, scene)
        self.robot = robot
        self.truth = SearchTruth.of(scene, self.target, self.config.success.radius)
        self.encoders = encoders
        self.method_params = method_params or {}
        self.evaluation = SearchEvaluation(self.truth, scene.labels, self.target,
                                           min_pixels=self.config.trace.min_pixels,
                                           view_sectors=self.config.detect.view_sectors)
        self.observers = [self.evaluation, *check_observers(observers)]
        if progress is not None:
            self.observers.append(ProgressObserver(progress))
        self.init_time = init_duration(self.config, self.model)
        self.budget = episode_budget(self.config, self.truth.shortest_path, self.model)
        init = self.config.init
        self._init_chunks = (int(math.ceil(init.turn / (self.model.max_yaw_rate * init.chunk) - 1e-9))
                             if init.turn > 0 else 0)
        self.state: EpisodeState | None = None
        self._result: EpisodeResult | None = None
        self._closed = False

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

    def _notify(self, hook: str, *args) -> None:
        for observer in self.observers:
            getattr(observer, hook)(self, *args)

    # -------------------------------------------------------------------------------- loop

    @property
    def done(self) -> bool:
        """The episode has ended: a confirmed detection, a collision, or the budget."""
        s = self.state
        return s is not None and (s.found is not None or s.collided or s.t >= self.budget - EPS)

    def start(self) -> EpisodeState:
        """Build the online map, reset the method, read the robot's start: the state before the
        first step (`step()` calls it when needed)."""
        if self.state is not None:
            raise RuntimeError("episode: already started; step() it or make a new Episode")
        if self._closed:
            raise RuntimeError("episode: closed; make a new Episode")
        wall = _time.perf_counter()
        cfg = self.config
        mapper = episode_mapper(self.scene, cfg, self.query, target=self.target, device=self.device, seed=self.seed,
                                encoders=self.encoders)
        self._renderer = self.scene.renderer(self.device)
        self._K = intrinsics_from_fov(cfg.camera.fov_deg, cfg.camera.width, cfg.camera.height)
        self.method.reset()
        robot = self.robot.state()
        start = robot.planar
        self.state = EpisodeState(robot=robot, mapper=mapper, clock=EpisodeClock(), start=start.copy(),
                                  clock0=robot.time, trajectory=[[0.0, *start.tolist()]], visited=[start[:2].copy()])
        self._notify("start")
        self.state.wall_seconds += _time.perf_counter() - wall
        return self.state

    def step(self) -> EpisodeState:
        """One step of sim.dt (module docstring: camera, training, map / detection / plan when due,
        robot); returns the state. Starts the episode when needed; RuntimeError once it is done."""
        if self.state is None:
            self.start()
        if self.done:
            raise RuntimeError(f"episode: it ended at t={self.state.t:.2f} s ({_ending(self.state)}); call result()")
        wall = _time.perf_counter()
        try:
            self._step(self.state)
        finally:
            self.state.wall_seconds += _time.perf_counter() - wall
        return self.state

    def _step(self, st: EpisodeState) -> None:
        sim = self.config.sim
        clock = st.clock
        t, s = clock.t, st.pose
        wall = _time.perf_counter()
        if t >= clock.next_frame - EPS:
            frame = self._frame(self._renderer, self._K, s, t, st.mapper.frames)
            st.mapper.add_frame(frame)
            self._notify("frame", frame)
            while clock.next_frame <= t + EPS:
                clock.next_frame += 1.0 / sim.camera_rate
        st.spent["render"] += _time.perf_counter() - wall
        self._train(st)
        self._init_turn(st)
        replan_due = t >= clock.next_replan - EPS
        if replan_due:
            while clock.next_replan <= t + EPS:
                clock.next_replan += sim.replan_period
        # The map is published once the splat and the field have trained (an untrained field
        # scores every point alike).
        if replan_due and st.mapper.ready:
            self._replan(st, s, t)
            if st.found is not None:
                return
        self._advance(st, s)

    def _train(self, st: EpisodeState) -> None:
        """Train the steps owed up to now (a wall-clock robot's backlog capped at one replan period)."""
        sim, clock = self.config.sim, st.clock
        clock.owed += sim.train_steps_per_second * (clock.t - clock.trained_until)
        clock.trained_until = clock.t
        n = int(math.floor(clock.owed + 1e-9))
        cap = max(1, int(math.ceil(sim.train_steps_per_second * sim.replan_period)))
        if n > cap:  # only a wall-clock robot gets here: the computation fell behind real time
            clock.skipped += n - cap
            clock.owed -= n - cap
            n = cap
        clock.owed -= n
        wall = _time.perf_counter()
        st.mapper.train(n)
        st.spent["train"] += _time.perf_counter() - wall

    def _init_turn(self, st: EpisodeState) -> None:
        """The initialisation turn's next heading set point, when due."""
        init, clock = self.config.init, st.clock
        if clock.chunk < self._init_chunks and clock.t >= clock.next_chunk - EPS:
            turned = min((clock.chunk + 1) * self.model.max_yaw_rate * init.chunk, init.turn)
            self.robot.send_trajectory(np.array([[st.start[0], st.start[1], st.start[2] + turned]]))
            clock.chunk += 1
            clock.next_chunk += init.chunk

    def _replan(self, st: EpisodeState, s: np.ndarray, t: float) -> None:
        """Rebuild the map, detect, and (after the initialisation turn, without a confirmed
        detection) plan and send the plan to the robot."""
        clock = st.clock
        record = {"index": len(st.replans), "time": float(t), "planned": False}
        wall = _time.perf_counter()
        update = st.mapper.update(s[:2])
        record["map_seconds"] = _time.perf_counter() - wall
        st.update = update
        record.update(gaussians=st.mapper.gaussians, occupied=int(update.voxel_map.num_occupied))
        self._notify("mapped", update, record)
        wall = _time.perf_counter()
        found, best = self._detections(update, t)
        record["detect_seconds"] = _time.perf_counter() - wall
        st.detections.extend(found)
        record["detections"] = len(found)
        plan = None
        if best is not None:
            st.found, st.end_time = best, t
            st.failure = None if best["correct"] else "wrong_detection"
        elif t >= self.init_time - EPS:
            wall = _time.perf_counter()
            try:
                plan = self.method.plan(PlannerInput(s, update.voxel_map, self.planning_model,
                                                     replan_index=clock.replan_index, time=t,
                                                     snapshot=update.snapshot, visited_xy=np.asarray(st.visited)))
            except PLANNER_ERRORS as error:
                st.errors.append(f"t={t:.1f} s: {error}")
                log.warning("%s: replan %d at t=%.1f s failed: %s", self.method.name, clock.replan_index, t, error)
                self.robot.hold()
            record["plan_seconds"] = _time.perf_counter() - wall
            if plan is not None:
                self.robot.send_trajectory(plan.states)
                st.plan = plan
                record.update(planned=True, score=float(plan.score), timings=dict(plan.timings),
                              candidates=int(plan.candidates.count))
            clock.replan_index += 1
        st.replans.append(record)
        st.spent["map"] += record["map_seconds"]
        st.spent["detect"] += record["detect_seconds"]
        st.spent["plan"] += record.get("plan_seconds", 0.0)
        self._notify("replanned", update, plan, found)

    def _advance(self, st: EpisodeState, s: np.ndarray) -> None:
        """The robot advances sim.dt; the trajectory, path length and collision follow."""
        wall = _time.perf_counter()
        robot = self.robot.advance(self.config.sim.dt)
        st.spent["robot"] += _time.perf_counter() - wall
        st.robot = robot
        t = round(robot.time - st.clock0, 9)  # the clock sums float steps: no 1e-13 residues in records
        st.clock.t = t
        s_next = robot.planar
        st.path_length += float(np.linalg.norm(s_next[:2] - s[:2]))
        st.trajectory.append([float(t), *s_next.tolist()])
        if np.linalg.norm(s_next[:2] - st.visited[-1]) > 1e-3:
            st.visited.append(s_next[:2].copy())
        self._notify("moved")
        st.collided = robot.collisions > 0 or bool(self.model.collides(self.scene, s_next))
        if st.collided:
            st.failure, st.end_time = "collision", float(t)

    def result(self) -> EpisodeResult:
        """The EpisodeResult of an episode that is done (RuntimeError before)."""
        if self._result is not None:
            return self._result
        st = self.state
        if st is None or not self.done:
            where = "not started" if st is None else f"at t={st.t:.2f} s of {self.budget:.2f} s"
            raise RuntimeError(f"episode: still running ({where}); step() until done, or run()")
        if st.end_time is None:
            st.failure, st.end_time = "timeout", float(min(st.t, self.budget))
        success = st.found is not None and st.failure is None
        wall = st.wall_seconds
        traj = np.asarray(st.trajectory, dtype=np.float64)
        notes = []
        if self.truth.count == 0:
            notes.append(f"the scene holds no instance of {self.target!r}: only a failure is possible")
        elif self.truth.shortest_path is None:
            notes.append(f"no free cell within {self.truth.radius} m of a {self.target!r} is reachable from the start")
        if st.errors:
            notes.append(f"{len(st.errors)} replans failed; the robot held until the next one")
        if st.clock.skipped:
            notes.append(f"{st.clock.skipped} training steps skipped: the computation fell behind the robot's wall clock")
        evaluation = self.evaluation.fields(success, st.path_length, st.replans, st.detections)
        end_time = st.end_time
        result = EpisodeResult(
            method=self.method.name, params=self.method_params, scene=_scene_record(self.scene), query=self.query,
            target=self.target, seed=self.seed, device=self.device, success=bool(success), failure=st.failure,
            ttr=float(end_time) if success else None, end_time=float(end_time),
            spl=evaluation["spl"], path_length=float(st.path_length),
            shortest_path=self.truth.shortest_path, target_instances=self.truth.count, found=st.found,
            detections=st.detections, replans=st.replans, planner_errors=st.errors,
            collisions=max(int(st.robot.collisions), int(st.collided)), frames=st.mapper.frames,
            train_steps=st.mapper.steps, gaussians=st.mapper.gaussians, init_time=float(self.init_time),
            budget=float(self.budget), wall_seconds=float(wall), wall_breakdown=st.spent,
            real_time_factor=float(end_time / wall) if wall > 0 else None,
            target_room_entry=evaluation["target_room_entry"], min_target_distance=evaluation["min_target_distance"],
            trajectory={"time": traj[:, 0].tolist(), "x": traj[:, 1].tolist(), "y": traj[:, 2].tolist(),
                        "yaw": traj[:, 3].tolist()},
            robot=getattr(self.robot, "clock", "sim"), config=self.config.to_dict(), notes=notes,
            trace=evaluation["trace"])
        self._result = result
        self._notify("finish", result)
        return result

    def close(self) -> None:
        """Hold the robot; close it when the episode made it (run() does this)."""
        if self._closed:
            return
        self._closed = True
        self.robot.hold()
        if self._own_robot:
            self.robot.close()

    def __enter__(self) -> Episode:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def run(self) -> EpisodeResult:
        """Step until done (from wherever the episode is) and return the result; closes the episode."""
        try:
            if self.state is None:
                self.start()
            while not self.done:
                self.step()
            return self.result()
        finally:
            self.close()


def _ending(state: EpisodeState) -> str:
    if state.found is not None:
        return "confirmed a correct detection" if state.failure is None else "confirmed a wrong detection"
    return "collision" if state.collided else "budget reached"


def _scene_record(scene) -> dict:
    t = scene.target
    return {"name": scene.name, "seed": int(scene.seed), "layout": scene.layout.to_dict(), "target": t.name,
            "distance_class": t.distance_class, "path_distance": float(t.path_distance),
            "visible_fraction": float(t.visible_fraction), "start": scene.start_state.numpy().astype(float).tolist()}
