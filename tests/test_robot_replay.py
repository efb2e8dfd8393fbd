"""experiments.replay on a bag that experiments.capture wrote (tiny sizes): the online map
(splat, semantic field, VoxelMap) from the bag, the query's relevance, the Rerun recording."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from experiments import replay as replay_experiment

TINY = [
    "device=cpu", "map.extent=[9.6,6.4,3.2]", "map.voxel_size=0.2", "map.update_every=3", "map.train_pixel_stride=2",
    "splat.streaming.iterations_per_frame=15", "semantic.field.levels=6", "semantic.field.log2_table_size=12",
    "semantic.field.max_resolution=128", "semantic.trainer.rays_per_frame=512", "semantic.trainer.grid_lr=3e-2",
    "semantic.trainer.mlp_lr=1e-2", "encoder.patch_size=4",
]


def _compose(name: str, overrides: list[str]):
    with initialize_config_dir(config_dir=str(replay_experiment.config_dir()), version_base=None):
        return compose(config_name=name, overrides=overrides)


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    from experiments.capture import run

    out = tmp_path_factory.mktemp("capture")
    cfg = _compose("capture", ["capture.num_frames=8", "capture.width=48", "capture.height=36", "device=cpu",
                               "rerun=false", "scene.layout.target=sofa"])
    summary = run(cfg, out)
    return out, summary


@pytest.fixture(scope="module")
def replayed(capture, tmp_path_factory):
    out, _ = capture
    result_dir = tmp_path_factory.mktemp("replay")
    cfg = _compose("replay", TINY + [f"bag={out / 'capture.mcap'}", "query=a couch"])
    return result_dir, replay_experiment.run(cfg, result_dir), out


def test_capture_writes_a_bag_that_replays_into_the_map(replayed):
    from vista.data import load_dataset
    from vista.viz import read_recording

    out, summary, capture_dir = replayed
    for name in ("config.yaml", "results.json", "results.md", "run.rrd"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert json.loads((out / "results.json").read_text()) == json.loads(json.dumps(summary))
    assert summary["frames"] == 8 and summary["report"]["dropped"] == {} and summary["bag_error"] is None
    assert summary["semantic"]["enabled"] and summary["map"]["gaussians"] > 0 and summary["splat_steps"] == 8 * 15
    # The occupied voxels lie on the surfaces the capture saw: independent reference = the
    # capture's own depth (nerfstudio folder) back-projected.
    frames = load_dataset(capture_dir, split="all")
    points = []
    for frame in frames:
        v, u = torch.nonzero(frame.depth > 0, as_tuple=True)
        z = frame.depth[v, u]
        x = (u + 0.5 - frame.K[0, 2]) / frame.K[0, 0] * z
        y = (v + 0.5 - frame.K[1, 2]) / frame.K[1, 1] * z
        points.append((torch.stack([x, y, z], 1) @ frame.c2w[:3, :3].T + frame.c2w[:3, 3]))
    from scipy.spatial import cKDTree

    tree = cKDTree(torch.cat(points).numpy())
    assert summary["map"]["occupied_voxels"] > 50
    entities = read_recording(out / "run.rrd")
    assert {"world/camera", "world/points", "world/voxels", "world/trajectory"} <= set(entities)
    voxels = np.array(entities["world/voxels"]["Points3D:positions"][-1])
    assert len(voxels) == summary["map"]["occupied_voxels"]
    distance, _ = tree.query(voxels)
    assert np.mean(distance < 0.2 * np.sqrt(3)) > 0.8  # within a voxel diagonal of an observed point
    # The query "a couch": the most relevant voxel is on an observed surface next to the sofa.
    from vista.sim import make_scene

    scene = make_scene("default", seed=0, target="sofa")
    best = np.array(summary["query"]["best_voxel"])
    assert tree.query(best)[0] < 0.35
    target = np.asarray(scene.target.position, dtype=np.float64)
    assert np.linalg.norm(best[:2] - target[:2]) < 1.2, (best, target)


def test_replay_is_deterministic_and_keeps_a_truncated_bag(capture, tmp_path):
    from vista.robot.bag import BagTopics, read_bag, write_bag

    out, _ = capture
    # The capture's bag is one MCAP chunk at this size; rewrite it in small chunks, then cut it.
    topics = BagTopics(labels="/camera/labels/image_raw")
    frames, _ = read_bag(out / "capture.mcap", topics)
    small = write_bag(tmp_path / "small.mcap", frames, topics, chunk_size=8192)
    data = small.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    overrides = ["device=cpu", "map.extent=[9.6,6.4,3.2]", "map.voxel_size=0.2", "splat.streaming.iterations_per_frame=3",
                 "semantic.enabled=false", "rerun=false"]
    a = replay_experiment.run(_compose("replay", overrides + [f"bag={out / 'capture.mcap'}"]), tmp_path / "a")
    b = replay_experiment.run(_compose("replay", overrides + [f"bag={out / 'capture.mcap'}"]), tmp_path / "b")
    assert a["map"] == b["map"] and a["semantic"] == {"enabled": False, "reason": "semantic.enabled is false"}
    truncated = replay_experiment.run(_compose("replay", overrides + [f"bag={cut}"]), tmp_path / "c")
    assert "truncated or corrupt file after" in truncated["bag_error"]
    assert 0 < truncated["frames"] < a["frames"] and truncated["map"]["gaussians"] > 0


def test_replay_bad_input(capture, tmp_path):
    out, _ = capture
    with pytest.raises(ValueError, match="bag: expected the path"):
        replay_experiment.run(_compose("replay", ["device=cpu"]), tmp_path / "x")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        replay_experiment.run(_compose("replay", ["device=cpu", f"bag={tmp_path / 'none.mcap'}"]), tmp_path / "y")
    with pytest.raises(ValueError, match="plan.enabled"):
        replay_experiment.run(_compose("replay", ["device=cpu", f"bag={out / 'capture.mcap'}", "plan.enabled=true"]), tmp_path / "z")
    with pytest.raises(ValueError, match="rate"):
        replay_experiment.run(_compose("replay", ["device=cpu", f"bag={out / 'capture.mcap'}", "rate=-1"]), tmp_path / "w")
