"""experiments.replay on bags the project wrote (tiny sizes): experiments.capture's capture.mcap,
and a bag of the capture views that see the sofa most. Checks the online map (splat, semantic
field, VoxelMap) against the capture's own depth and labels, the query's relevance, the Rerun
recording, determinism, a truncated bag and playback at the bag's rate."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import torch

from vista.config import to_config
from hydra import compose, initialize_config_dir
from scipy.spatial import cKDTree

from experiments import replay as replay_experiment

CHEAP = ["device=cpu", "map.extent=[9.6,6.4,3.2]", "map.voxel_size=0.2", "map.pixel_stride=2",
         "splat.streaming.iterations_per_frame=8", "splat.streaming.train.sh_degree=0", "splat.streaming.add_stride=3"]
SEMANTIC = ["semantic.field.levels=8", "semantic.field.log2_table_size=14", "semantic.field.base_resolution=8",
            "semantic.field.max_resolution=256", "semantic.trainer.rays_per_frame=1024", "semantic.trainer.grid_lr=3e-2",
            "semantic.trainer.mlp_lr=1e-2", "encoder.patch_size=4"]


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    # Two cores shared by many processes: torch's thread pool spins; one thread is much faster.
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


def _compose(name: str, overrides: list[str]):
    with initialize_config_dir(config_dir=str(replay_experiment.config_dir()), version_base=None):
        return compose(config_name=name, overrides=overrides)


def _labelled_points(frames):
    """World points [N, 3] and label ids [N] of every valid depth pixel (the independent reference)."""
    points, labels = [], []
    for frame in frames:
        v, u = torch.nonzero(frame.depth > 0, as_tuple=True)
        z = frame.depth[v, u]
        x = (u + 0.5 - frame.K[0, 2]) / frame.K[0, 0] * z
        y = (v + 0.5 - frame.K[1, 2]) / frame.K[1, 1] * z
        points.append(torch.stack([x, y, z], 1) @ frame.c2w[:3, :3].T + frame.c2w[:3, 3])
        labels.append(frame.labels[v, u])
    return torch.cat(points).numpy(), torch.cat(labels).numpy()


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    from experiments.capture import run

    out = tmp_path_factory.mktemp("capture")
    cfg = _compose("capture", ["capture.num_frames=6", "capture.width=32", "capture.height=24", "device=cpu", "rerun=false"])
    run(cfg, out)
    return out


@pytest.fixture(scope="module")
def sofa_run(tmp_path_factory):
    from vista.robot.bag import BagTopics, write_bag
    from vista.sim import capture_frames, make_scene

    root = tmp_path_factory.mktemp("sofa")
    scene = make_scene("default", seed=0, target="sofa")
    sofa = scene.labels.by_name("sofa").id
    frames = capture_frames(scene, num_frames=24, width=48, height=36, seed=0, device="cpu")
    # The six views that see most of the sofa, in capture order (as tests/test_semantic_capture.py).
    frames = [frames[i] for i in sorted(sorted(range(24), key=lambda i: -int((frames[i].labels == sofa).sum()))[:6])]
    bag = write_bag(root / "sofa.mcap", frames, BagTopics(labels="/camera/labels/image_raw"), label_table=scene.labels)
    planner = ["planner.enabled=true", "planner.trajectories.count=32", "planner.score.width=16", "planner.score.height=12"]
    summary = replay_experiment.run(_compose("replay", CHEAP + SEMANTIC + planner + [f"bag={bag}", "query=a couch"]), root / "out")
    return root / "out", summary, frames, sofa


def test_replay_builds_the_semantic_map_of_a_bag(sofa_run):
    from sklearn.metrics import roc_auc_score

    from vista.viz import read_recording

    out, summary, frames, sofa = sofa_run
    for name in ("config.yaml", "results.json", "results.md", "topdown.png", "run.rrd"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert json.loads((out / "results.json").read_text()) == json.loads(json.dumps(summary))
    assert summary["frames"] == 6 and summary["report"]["dropped"] == {} and summary["bag_error"] is None
    assert summary["semantic"] == {"enabled": True, "reason": None} and summary["splat_steps"] == 6 * 8
    entities = read_recording(out / "run.rrd")
    assert {"world/camera", "world/points", "world/voxels", "world/trajectory"} <= set(entities)
    voxels = np.array(entities["world/voxels"]["Points3D:positions"][-1])
    colors = np.array(entities["world/voxels"]["Points3D:colors"][-1])
    assert len(voxels) == summary["map"]["occupied_voxels"] > 100
    relevance = (colors >> 24 & 255 if colors.ndim == 1 else colors[:, 0]) / 255.0  # logged as (r, g, b) = (rel, 0, 1 - rel)
    points, labels = _labelled_points(frames)
    distance, nearest = cKDTree(points).query(voxels)
    near = distance < 0.2 * np.sqrt(3)
    assert near.mean() > 0.9  # occupied voxels sit on the surfaces the depth saw
    is_sofa = labels[nearest] == sofa
    assert is_sofa[near].sum() > 10 and roc_auc_score(is_sofa[near], relevance[near]) > 0.85
    best = np.array(summary["query"]["best_voxel"])
    assert np.linalg.norm(points[labels == sofa] - best, axis=1).min() < 0.35  # "a couch" -> the sofa
    # VISTA-Plan from the last camera: a trajectory starting next to the robot, inside the map,
    # logged under world/plan; the detections include one on the sofa.
    plan = summary["plan"]
    poses, state = np.array(plan["poses"]), np.array(plan["state"])
    np.testing.assert_allclose(state[:2], frames[-1].c2w[:3, 3].numpy()[:2], atol=1e-5)
    assert poses.shape[1] == 6 and np.isfinite(poses).all() and plan["candidates"] >= 1
    assert np.linalg.norm(poses[0, :2] - state[:2]) <= 0.5 * 1.0 + 0.2  # one replan period at the speed limit
    assert "world/plan/chosen" in entities
    sofa_points = points[labels == sofa]
    assert any(np.linalg.norm(sofa_points - np.array(d["centroid"]), axis=1).min() < 0.5 for d in plan["detections"])


def test_replay_of_the_capture_bag_is_deterministic_keeps_a_truncated_bag_and_plays_at_rate(capture, tmp_path):
    from vista.robot.bag import BagTopics, read_bag, write_bag

    cheap = CHEAP + ["splat.streaming.iterations_per_frame=2", "semantic.enabled=false", "rerun=false"]
    bag = capture / "capture.mcap"
    a = replay_experiment.run(_compose("replay", cheap + [f"bag={bag}"]), tmp_path / "a")
    b = replay_experiment.run(_compose("replay", cheap + [f"bag={bag}"]), tmp_path / "b")
    assert a["frames"] == 6 and a["map"] == b["map"] and a["map"]["gaussians"] > 0
    assert a["semantic"] == {"enabled": False, "reason": "semantic.enabled is false"}
    # The capture's bag is one MCAP chunk at this size; rewrite it in small chunks, then cut it.
    topics = BagTopics(labels="/camera/labels/image_raw")
    frames, _ = read_bag(bag, topics)
    data = write_bag(tmp_path / "small.mcap", frames, topics, chunk_size=4096).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    truncated = replay_experiment.run(_compose("replay", cheap + [f"bag={cut}"]), tmp_path / "c")
    assert "truncated or corrupt file after" in truncated["bag_error"]
    assert 0 < truncated["frames"] < a["frames"] and truncated["map"]["gaussians"] > 0
    # At the bag's rate (x 200 here): frames arrive on the bag's clock, the trainer on its thread.
    began = time.monotonic()
    paced = replay_experiment.run(_compose("replay", cheap + [f"bag={bag}", "rate=200"]), tmp_path / "d")
    span = frames[-1].timestamp - frames[0].timestamp
    assert time.monotonic() - began >= span / 200 and paced["frames"] == 6 and paced["splat_steps"] > 0


def test_replay_is_the_online_mapper_over_the_bags_frames(capture, tmp_path):
    """The replay's map is vista.online's OnlineMapper (the episode's mapper), configured from
    configs/map and driven by hand over the bag's frames: the same Gaussians and voxel classes."""
    from omegaconf import OmegaConf

    from vista.map.voxel_map import FREE, OCCUPIED
    from vista.online import MapConfig, OnlineMapper
    from vista.robot.bag import BagTopics, read_bag
    from vista.splat.streaming import StreamingConfig

    bag = capture / "capture.mcap"
    cfg = _compose("replay", CHEAP + ["splat.streaming.iterations_per_frame=2", "semantic.enabled=false",
                                      "rerun=false", f"bag={bag}"])
    summary = replay_experiment.run(cfg, tmp_path / "replay")
    plain = OmegaConf.to_container(cfg, resolve=True)
    options = dict(plain["map"])
    assert options.pop("update_every") == 10  # 6 frames: one update, at the end
    frames, _ = read_bag(bag, to_config(BagTopics, plain["topics"]))
    mapper = OnlineMapper(to_config(MapConfig, options), to_config(StreamingConfig, plain["splat"]["streaming"]),
                          center=frames[0].c2w[:3, 3].double().numpy(), device="cpu", seed=0)
    for frame in frames:
        mapper.add_frame(frame)
        mapper.poll()
    update = mapper.update(frames[-1].c2w[:3, 3].double().numpy())
    classes = update.voxel_map.classes
    expected = {"gaussians": int(update.snapshot.means.shape[0]), "occupied_voxels": int((classes == OCCUPIED).sum()),
                "free_voxels": int((classes == FREE).sum())}
    assert summary["map"] == expected and expected["occupied_voxels"] > 20 and expected["free_voxels"] > 100
    assert summary["splat_steps"] == mapper.steps == 2 * len(frames)


def test_replay_bad_input(capture, tmp_path):
    bag = capture / "capture.mcap"
    with pytest.raises(ValueError, match="bag: expected the path"):
        replay_experiment.run(_compose("replay", ["device=cpu"]), tmp_path / "x")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        replay_experiment.run(_compose("replay", ["device=cpu", f"bag={tmp_path / 'none.mcap'}"]), tmp_path / "y")
    with pytest.raises(ValueError, match="planner.enabled: the planner needs a query"):
        replay_experiment.run(_compose("replay", ["device=cpu", f"bag={bag}", "planner.enabled=true"]), tmp_path / "z")
    with pytest.raises(ValueError, match="rate"):
        replay_experiment.run(_compose("replay", ["device=cpu", f"bag={bag}", "rate=-1"]), tmp_path / "w")
    with pytest.raises(Exception, match="/nope: topic not found"):
        replay_experiment.run(_compose("replay", ["device=cpu", f"bag={bag}", "topics.depth=/nope"]), tmp_path / "v")
