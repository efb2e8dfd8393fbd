"""Observers of an episode: code that watches the loop without steering it.

    class KeepLastPlan(EpisodeObserver):
        def replanned(self, episode, update, plan, detections):
            if plan is not None:
                self.plan = plan
    Episode(scene, query, planner, config, observers=[KeepLastPlan()]).run()

An observer's hooks are called by vista.explore.Episode at fixed points of a step, in the order
the observers were given; each default does nothing. Hooks read `episode.state` (an
EpisodeState) and must not change it, with one exception: `mapped` may add fields to the replan
record it is handed (the evaluation's map diagnostics go into results.json that way).

- start(episode): the state exists, before the first step.
- frame(episode, frame): a camera frame (vista.data PosedFrame) went into the map's stream.
- mapped(episode, update, record): the map was rebuilt (vista.online MapUpdate); `record` is
  the replan record under construction.
- replanned(episode, update, plan, detections): detection (and, after the initialisation turn,
  planning) of a map update is done; `plan` is None when none was made.
- moved(episode): the robot advanced one step (state.trajectory[-1] is the new pose).
- finish(episode, result): the EpisodeResult is built.

`SearchEvaluation` is the observer every episode carries: the evaluation against the scene's
ground truth that a robot never sees (target room entry, closest approach, the target's voxels
at every replan, the perception trace, SPL). vista.explore.recording.EpisodeRecording (run.rrd)
is another.
"""

from __future__ import annotations

import math

from vista.explore.trace import PerceptionTrace, map_quality
from vista.metrics.search import spl

__all__ = ["EpisodeObserver", "ProgressObserver", "SearchEvaluation", "check_observers"]


class EpisodeObserver:
    """The hooks an episode calls (module docstring); subclass and override the ones you need."""

    def start(self, episode) -> None:
        pass

    def frame(self, episode, frame) -> None:
        pass

    def mapped(self, episode, update, record: dict) -> None:
        pass

    def replanned(self, episode, update, plan, detections: list[dict]) -> None:
        pass

    def moved(self, episode) -> None:
        pass

    def finish(self, episode, result) -> None:
        pass


class ProgressObserver(EpisodeObserver):
    """Calls `progress(t)` after every step (t: simulated seconds done)."""

    def __init__(self, progress):
        if not callable(progress):
            raise ValueError(f"progress: expected a callable progress(t), got {type(progress).__name__}")
        self.progress = progress

    def moved(self, episode) -> None:
        self.progress(episode.state.t)


class SearchEvaluation(EpisodeObserver):
    """The episode against the ground truth (vista.explore.truth.SearchTruth of the scene).

    Attributes (after `start`):
        room_entry: when the robot first stood in the target's room (s; 0 when it starts
            there), None while it has not.
        min_distance: the closest the robot came to an instance's footprint (m; inf without one).
        trace: the per-frame half of the perception trace (vista.explore.trace.PerceptionTrace).

    `fields(success, path_length, replans, detections)` gives the EpisodeResult's evaluation
    fields: spl, target_room_entry, min_target_distance, trace.
    """

    def __init__(self, truth, labels, target: str, *, min_pixels: int, view_sectors: int):
        self.truth = truth
        self.labels = labels
        self.target = target
        self.min_pixels = min_pixels
        self.view_sectors = int(view_sectors)
        self.room_entry = None
        self.min_distance = math.inf
        self.trace = None

    def start(self, episode) -> None:
        self.trace = PerceptionTrace(self.labels, self.target, min_pixels=self.min_pixels)
        xy = episode.state.start[None, :2]
        self.room_entry = 0.0 if bool(self.truth.in_target_room(xy)[0]) else None
        self.min_distance = float(self.truth.distance(xy)[0])

    def frame(self, episode, frame) -> None:
        self.trace.frame(episode.state.t, frame.labels)

    def mapped(self, episode, update, record: dict) -> None:
        record.update(map_quality(update.voxel_map, self.truth, self.view_sectors))

    def moved(self, episode) -> None:
        state = episode.state
        xy = state.pose[None, :2]
        if self.room_entry is None and bool(self.truth.in_target_room(xy)[0]):
            self.room_entry = float(state.t)
        self.min_distance = min(self.min_distance, float(self.truth.distance(xy)[0]))

    def fields(self, success: bool, path_length: float, replans: list[dict], detections: list[dict]) -> dict:
        """The EpisodeResult's evaluation fields (class docstring)."""
        return {"spl": spl(bool(success), self.truth.shortest_path, path_length),
                "target_room_entry": self.room_entry,
                "min_target_distance": self.min_distance if math.isfinite(self.min_distance) else None,
                "trace": self.trace.to_dict(replans, detections)}


def _check(observer) -> None:
    hooks = [name for name in ("start", "frame", "mapped", "replanned", "moved", "finish")
             if not callable(getattr(observer, name, None))]
    if hooks:
        raise ValueError(f"observers: {type(observer).__name__} lacks the hooks {hooks} "
                         "(subclass vista.explore.EpisodeObserver)")


def check_observers(observers) -> list:
    """The observers as a list, each checked for every hook (ValueError naming the missing ones)."""
    if observers is None:
        return []
    if isinstance(observers, EpisodeObserver) or not hasattr(observers, "__iter__"):
        observers = [observers]
    observers = list(observers)
    for observer in observers:
        _check(observer)
    return observers

