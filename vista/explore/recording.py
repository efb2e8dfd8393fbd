"""run.rrd of an episode through vista.viz.Recorder: what the robot saw, mapped and planned, over time.

    recording = EpisodeRecording("run.rrd", scene, every=2)   # every 2nd camera frame's images
    Episode(..., observers=[recording]).run(); recording.close()

An EpisodeObserver (vista.explore.observers): it logs at every camera frame, map update and at
the end.

Entities (vista.viz.entities; all on the TIME timeline in simulated seconds):
world/scene (the mesh, static), world/camera (pose, RGB, depth, labels), world/trajectory (the
robot's path), world/points (splat centres coloured by the query's relevance, blue to red),
world/voxels/occupied (occupied voxels, mean colour) and world/voxels/relevant (above the
detection threshold), world/detections (boxes; confirmed ones green), world/plan/* (the plan as
vista.viz.plan.log_plan draws it: the flattened map and its relevance, frontiers, GMM ellipses,
candidates coloured by score, the chosen trajectory), metrics/* (plan score, Gaussians, occupied
voxels).
"""

from __future__ import annotations

import numpy as np

from vista.explore.observers import EpisodeObserver
from vista.viz import entities
from vista.viz.plan import log_plan

__all__ = ["EpisodeRecording"]

# Drawn points at most per update (a seeded subset beyond): keeps long recordings small.
MAX_POINTS = 20000


def _heat(values: np.ndarray) -> np.ndarray:
    """[N, 3] uint8 blue (0) to red (1) for values in [0, 1]."""
    v = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)[:, None]
    return (np.array([31, 63, 255]) * (1 - v) + np.array([255, 31, 31]) * v).astype(np.uint8)


class EpisodeRecording(EpisodeObserver):
    """Logs an episode to a .rrd file (module docstring); `every`: camera images of every n-th frame."""

    def __init__(self, path, scene, *, every: int = 1, threshold: float = 0.5):
        from vista.viz.recorder import Recorder, label_color

        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every: expected an int >= 1, got {every!r}")
        self.recorder = Recorder(path, application_id="vista-explore")
        self.rr = self.recorder._rr
        self.every = every
        self.threshold = float(threshold)
        self._frames = 0
        faces = scene.faces.numpy()
        labels = scene.face_labels.numpy()
        palette = np.array([label_color(int(i)) for i in range(int(labels.max()) + 1)], dtype=np.uint8)
        colors = np.zeros((scene.vertices.shape[0], 3), dtype=np.uint8)
        colors[faces.reshape(-1)] = np.repeat(palette[labels], 3, axis=0)
        self.recorder.log_mesh(entities.SCENE, scene.vertices.numpy(), faces, colors, static=True)

    @property
    def stream(self):
        return self.recorder.stream

    def frame(self, episode, frame) -> None:
        self.log_frame(frame, episode.state.t, episode.scene.labels)

    def replanned(self, episode, update, plan, detections: list[dict]) -> None:
        state = episode.state
        self.log_update(update, state.mapper, plan, detections, state.t, np.asarray(state.trajectory)[:, 1:3],
                        state.pose)

    def finish(self, episode, result) -> None:
        self.log_result(result)

    def log_frame(self, frame, t: float, label_table=None) -> None:
        """One camera frame at time t (images of every `every`-th; the label table with the first)."""
        images = self._frames % self.every == 0
        self.recorder.log_camera(entities.CAMERA, frame.K, frame.c2w, frame.width, frame.height,
                                 rgb=frame.rgb if images else None, depth=frame.depth if images else None,
                                 labels=frame.labels if images else None,
                                 label_table=label_table if self._frames == 0 else None, time=t)
        self._frames += 1

    def log_update(self, update, mapper, plan, detections: list[dict], t: float, path_xy: np.ndarray, state) -> None:
        """One map update at time t: path so far [N, 2], the robot's state [3], the plan (or None)."""
        rr, rec = self.rr, self.recorder
        rec.set_time(time=t)
        z = 0.05
        rec.log_trajectory(entities.TRAJECTORY, np.concatenate([path_xy, np.full((len(path_xy), 1), z)], axis=1),
                           color=(255, 255, 255))
        snapshot = update.snapshot
        means = snapshot.means.detach().cpu().numpy()
        relevance = mapper.point_relevance(snapshot).detach().cpu().numpy()
        if len(means) > MAX_POINTS:
            keep = np.sort(np.random.default_rng(update.index).choice(len(means), MAX_POINTS, replace=False))
            means, relevance = means[keep], relevance[keep]
        rec.log_points(entities.POINTS, means, _heat(relevance), radii=0.02)
        vmap = update.voxel_map
        centres = vmap.voxel_centers().cpu().numpy()
        colors = vmap.colors.cpu().numpy()
        voxel_rel = vmap.relevance.cpu().numpy()
        rec.log_points(f"{entities.VOXELS}/occupied", centres, colors, radii=0.5 * vmap.voxel_size)
        relevant = voxel_rel > self.threshold
        rec.log_points(f"{entities.VOXELS}/relevant", centres[relevant], _heat(voxel_rel[relevant]),
                       radii=0.5 * vmap.voxel_size)
        if detections:
            lower = np.array([d["lower"] for d in detections])
            upper = np.array([d["upper"] for d in detections])
            colours = [(40, 200, 40) if d["confirmed"] else (230, 160, 30) for d in detections]
            rec.stream.log(f"{entities.WORLD}/detections", rr.Boxes3D(mins=lower, sizes=upper - lower, colors=colours,
                                                                       labels=[f"{d['mean_relevance']:.2f}"
                                                                               for d in detections]))
        else:
            rec.stream.log(f"{entities.WORLD}/detections", rr.Clear(recursive=False))
        rec.log_scalar(f"{entities.METRICS}/gaussians", float(mapper.gaussians), update.index)
        rec.log_scalar(f"{entities.METRICS}/occupied_voxels", float(vmap.num_occupied), update.index)
        if plan is None:
            return
        rec.log_scalar(f"{entities.METRICS}/plan_score", float(plan.score), update.index)
        # The plan itself (flattened map, relevance, frontiers, GMM, candidates by score, the chosen
        # one) as vista.viz draws every plan.
        log_plan(rec, plan, np.asarray(state, dtype=np.float64))

    def log_result(self, result) -> None:
        """The episode's outcome as a text log at its end time."""
        self.recorder.set_time(time=result.end_time)
        outcome = "success" if result.success else result.failure
        self.recorder.stream.log("episode", self.rr.TextLog(f"{result.method}: {outcome} at {result.end_time:.1f} s"))

    def close(self) -> None:
        self.recorder.close()
