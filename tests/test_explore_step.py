"""The steppable episode: stepping by hand is run(), the state between steps, the observers'
hooks, the evaluation against its definitions recomputed from the record, bad use."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tests import explore_helpers as H
from vista.explore import Episode, EpisodeObserver
from vista.study.explore import episode_config
from vista.plan.baselines import RandomPlanner

# Wall-clock fields: they differ between any two runs.
WALL = ("wall_seconds", "wall_breakdown", "real_time_factor")
REPLAN_WALL = ("map_seconds", "detect_seconds", "plan_seconds", "timings")


def _values(record: dict) -> dict:
    out = {k: v for k, v in record.items() if k not in WALL}
    out["replans"] = [{k: v for k, v in r.items() if k not in REPLAN_WALL} for r in record["replans"]]
    return out


@pytest.fixture(scope="module")
def encoders():
    from vista.semantic import encoders_from_config

    return encoders_from_config({"name": "label-text", "text": "minilm"}, labels=H.scene().labels, device="cpu")


@pytest.fixture(scope="module")
def tiny():
    config = episode_config(H.tiny_config())
    return dataclasses.replace(config, sim=dataclasses.replace(config.sim, budget=3.5))


def _episode(config, encoders, **kwargs) -> Episode:
    return Episode(H.scene(), "find the ladder", RandomPlanner(), config, seed=0, device="cpu", encoders=encoders,
                   **kwargs)


class _Counts(EpisodeObserver):
    """Every hook call in order, with the time it came at."""

    def __init__(self):
        self.calls = []

    def start(self, episode):
        self.calls.append(("start", episode.state.t))

    def frame(self, episode, frame):
        self.calls.append(("frame", episode.state.t))

    def mapped(self, episode, update, record):
        assert record["time"] == episode.state.t and "target_voxels" in record  # the evaluation ran first
        self.calls.append(("mapped", episode.state.t))

    def replanned(self, episode, update, plan, detections):
        self.calls.append(("replanned", episode.state.t))

    def moved(self, episode):
        self.calls.append(("moved", episode.state.t))

    def finish(self, episode, result):
        self.calls.append(("finish", result.end_time))


def test_stepping_by_hand_gives_the_record_of_run(tiny, encoders):
    reference = _episode(tiny, encoders).run().to_dict()
    episode = _episode(tiny, encoders)
    state = episode.start()
    assert state.t == 0.0 and state.voxel_map is None and state.plan is None and len(state.trajectory) == 1
    steps = 0
    while not episode.done:
        before = state.t
        state = episode.step()
        steps += 1
        # One step of sim.dt; the state's pose is the last trajectory sample.
        assert state.t == pytest.approx(before + tiny.sim.dt, abs=1e-9)
        assert state.trajectory[-1] == [state.t, *state.pose.tolist()]
        assert len(state.trajectory) == steps + 1
    result = episode.result()
    episode.close()
    assert result is episode.result()  # built once
    assert _values(result.to_dict()) == _values(reference)
    assert steps == round(tiny.sim.budget / tiny.sim.dt) and state.voxel_map is not None
    assert state.plan is not None and state.clock.replan_index == sum(r["planned"] for r in reference["replans"])
    # Part by hand, the rest by run(): the same record again.
    episode = _episode(tiny, encoders)
    for _ in range(7):
        episode.step()
    assert _values(episode.run().to_dict()) == _values(reference)


def test_observers_see_every_stage_in_order_and_the_evaluation_matches_its_definitions(tiny, encoders):
    counts = _Counts()
    episode = _episode(tiny, encoders, observers=[counts])
    record = episode.run().to_dict()
    names = [name for name, _ in counts.calls]
    assert names[0] == "start" and names[-1] == "finish" and names.count("finish") == 1
    assert names.count("frame") == record["frames"]
    assert names.count("mapped") == names.count("replanned") == len(record["replans"])
    assert names.count("moved") == len(record["trajectory"]["time"]) - 1
    # Within a step: frame, then map, then the robot's move.
    for i, (name, t) in enumerate(counts.calls):
        if name == "mapped":
            assert counts.calls[i + 1] == ("replanned", t)
    # The evaluation against its definitions, recomputed from the recorded trajectory.
    truth = episode.truth
    traj = record["trajectory"]
    xy = np.stack([traj["x"], traj["y"]], 1)
    inside = truth.in_target_room(xy)
    assert record["target_room_entry"] == (float(np.asarray(traj["time"])[inside][0]) if inside.any() else None)
    assert record["min_target_distance"] == pytest.approx(float(truth.distance(xy).min()), abs=1e-12)
    p, l = record["path_length"], record["shortest_path"]
    assert p == pytest.approx(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum(), abs=1e-9)
    assert record["spl"] == (float(record["success"]) * l / max(p, l) if l else 0.0)
    assert record["trace"]["frames"]["time"] == [t for name, t in counts.calls if name == "frame"]


def test_a_confirmed_detection_ends_the_episode_before_the_robot_moves(tiny):
    """The oracle map confirms the ladder at a replan: that step ends without moving the robot,
    and step() refuses to go on."""
    from vista.study.explore import make_scene_of

    config = dataclasses.replace(tiny, perception="oracle_map")
    scene = make_scene_of(H.tiny_config("seed=2"))  # the study's easy scene of seed 2: the ladder close in view
    episode = Episode(scene, "find the ladder", RandomPlanner(), config, seed=0, device="cpu")
    steps = 0
    while not episode.done:
        state = episode.step()
        steps += 1
    assert state.found is not None and state.failure is None and state.end_time == state.t == state.replans[-1]["time"]
    assert len(state.trajectory) == steps  # the start and one pose per step but the last
    with pytest.raises(RuntimeError, match=r"episode: it ended at t=.* \(confirmed a correct detection\)"):
        episode.step()
    result = episode.result()
    assert result.success and result.ttr == state.t
    episode.close()
    episode.close()  # closing twice is harmless


def test_bad_use_is_named(tiny, encoders):
    with pytest.raises(ValueError, match="observers: object lacks the hooks"):
        _episode(tiny, encoders, observers=[object()])
    with pytest.raises(ValueError, match="progress: expected a callable"):
        _episode(tiny, encoders, progress=3)
    episode = _episode(tiny, encoders)
    with pytest.raises(RuntimeError, match="not started"):
        episode.result()
    episode.step()
    with pytest.raises(RuntimeError, match="already started"):
        episode.start()
    with pytest.raises(RuntimeError, match=r"still running \(at t=0.10 s of 3.50 s\)"):
        episode.result()
    episode.close()
    assert math.isfinite(episode.state.t)


def test_make_episode_is_the_study_s_episode(tmp_path):
    """vista.study.explore.make_episode(cfg, method) builds the episode run() writes for that
    method: the same record (but wall times); an unselected method is named."""
    from vista.study.explore import make_episode, read_episodes, run

    cfg = H.tiny_config("method=[random,frontier]", "sim.budget=2.0")
    run(cfg, tmp_path)
    saved = {r["episode"]: r for r in read_episodes(tmp_path / "results.json")}
    mine = make_episode(cfg, "frontier").run().to_dict()
    assert _values(mine) == _values(saved["frontier"])
    with make_episode(cfg) as episode:  # closes the robot it made
        assert episode.method.name == "random"  # default: the first selected
    with pytest.raises(ValueError, match=r"method: 'vista' is not selected; expected one of \['random', 'frontier'\]"):
        make_episode(cfg, "vista")
