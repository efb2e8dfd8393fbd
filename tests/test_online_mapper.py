"""vista.online: the one online mapper and the perception ladder. The oracle rungs against the
simulator's truth (brute-force voxelisation of the captured depth and labels, the scene's
footprints), the learned splat shared by "learned" and "oracle_semantics", the episode driving
the mapper on every rung, the config and bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from tests import explore_helpers as H
from vista.config import to_config
from vista.data.frame import PosedFrame
from vista.explore import Episode, EpisodeConfig, episode_mapper
from vista.explore.truth import footprint_distance
from vista.online import CapturedSurfaces, MapConfig, OnlineMapper, label_relevance
from vista.plan.baselines import RandomPlanner
from vista.semantic.relevance import RelevanceConfig, voxel_relevance
from vista.splat.model import backproject_depth
from vista.splat.streaming import StreamingConfig
from vista.study.explore import episode_config, validate_episode

WIDTH, HEIGHT = 32, 24


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="module")
def tiny():
    return episode_config(H.tiny_config())


@pytest.fixture(scope="module")
def frames():
    """The easy scene (the ladder in view from the start) seen by a turn on the spot at the start."""
    from vista.cameras import Cameras
    from vista.geometry import intrinsics_from_fov
    from vista.sim import robot_for

    scene = H.scene()
    c2w = robot_for(scene).camera_c2w(torch.as_tensor(H.turn_states(scene, 8), dtype=torch.float32))
    K = intrinsics_from_fov(70.0, WIDTH, HEIGHT)
    views = scene.renderer("cpu").render(Cameras(K, c2w, WIDTH, HEIGHT))
    return [PosedFrame(rgb=views.rgb[b], K=K, c2w=c2w[b], depth=views.depth[b], labels=views.labels[b],
                       timestamp=0.5 * b, name=f"f{b}") for b in range(c2w.shape[0])]


def _run(config, perception: str, frames, encoders=None, steps: int = 3):
    scene = H.scene()
    mapper = episode_mapper(scene, dataclasses.replace(config, perception=perception), "find the ladder",
                            target="ladder", device="cpu", seed=0, encoders=encoders)
    for frame in frames:
        mapper.add_frame(frame)
        mapper.train(steps)
    return mapper, mapper.update(scene.start_state[:2].numpy())


@pytest.fixture(scope="module")
def runs(tiny, frames):
    from vista.semantic import encoders_from_config

    encoders = encoders_from_config({"name": "label-text", "text": "minilm"}, labels=H.scene().labels, device="cpu")
    return {name: _run(tiny, name, frames, encoders if name == "learned" else None)
            for name in ("learned", "oracle_semantics", "oracle_map")}


def _captured(frames, label=None) -> np.ndarray:
    """[M, 3] float32 world points of every valid depth pixel (of class `label` if given)."""
    points = []
    for frame in frames:
        xyz, index = backproject_depth(frame.depth, frame.K, frame.c2w)
        keep = torch.ones_like(index, dtype=torch.bool) if label is None else frame.labels.reshape(-1)[index] == label
        points.append(xyz[keep])
    return torch.cat(points).numpy().astype(np.float32)


def _voxels_of(vmap, points: np.ndarray) -> np.ndarray:
    """[M, 3] voxel index of each point in the kernels' float32 arithmetic (brute force)."""
    lower = np.asarray(vmap.lower, dtype=np.float32)
    return np.floor((points - lower) / np.float32(vmap.voxel_size)).astype(np.int64)


def _brute_target(vmap, frames, label) -> np.ndarray:
    """[N] bool: the occupied voxel holds a captured point of class `label` (every voxel against
    every such point)."""
    ijk = _voxels_of(vmap, _captured(frames, label))
    occupied = vmap.occupied_indices().cpu().numpy()
    return (occupied[:, None, :] == ijk[None, :, :]).all(-1).any(1)


def _on_the_ladder(vmap) -> np.ndarray:
    """[N] bool: the voxel's box overlaps the ladder's layout box (the scene's object record)."""
    ladder = H.scene().target_object
    centres = vmap.voxel_centers().cpu().numpy()
    s = vmap.voxel_size
    near = footprint_distance(centres[:, :2], [ladder.position[:2]], [ladder.yaw],
                              [ladder.half_extents[:2]])[:, 0] <= s * math.sqrt(0.5) + 1e-6
    top = ladder.position[2] + 2 * ladder.half_extents[2]
    return near & (centres[:, 2] - s / 2 <= top)


def test_the_replay_and_episode_read_the_one_map_config():
    from omegaconf import OmegaConf

    from vista.study.configs import compose
    from vista.study.explore import compose as compose_explore

    assert episode_config(compose_explore()).semantic.relevance == RelevanceConfig()
    assert episode_config(compose_explore()).map == MapConfig()
    assert episode_config(compose_explore(["+preset=paper"])).map == MapConfig(extent=(12.8, 12.8, 2.4),
                                                                               max_cameras=100)
    assert episode_config(H.tiny_config()).map == MapConfig(voxel_size=0.2, extent=(8.0, 8.0, 2.4), max_cameras=16)
    replay = OmegaConf.to_container(compose("replay", hydra_config=False)["map"], resolve=True)
    assert replay.pop("update_every") == 10 and to_config(MapConfig, replay) == MapConfig(max_cameras=20)
    assert EpisodeConfig().perception == "learned" and compose_explore().perception == "learned"
    # The rungs never share a run directory (nor its results.json); "learned" keeps the old layout.
    dirs = {p: str(compose_explore([f"perception={p}"], hydra_config=True).hydra.run.dir)
            for p in ("learned", "oracle_map")}
    assert dirs["learned"].endswith("/seed0") and dirs["oracle_map"] == dirs["learned"] + "_oracle_map"


def test_learned_relevance_is_voxel_relevance_and_oracle_semantics_keeps_the_splat(runs, frames):
    mapper, update = runs["learned"]
    assert isinstance(mapper, OnlineMapper) and mapper.steps == 3 * len(frames) and mapper.ready
    vmap = update.voxel_map
    before = vmap.relevance.clone()
    torch.testing.assert_close(voxel_relevance(vmap, mapper.query, mode="lerf", temperature=10.0), before, rtol=0,
                               atol=0)
    assert 0.0 < float(before.min()) and float(before.max()) < 1.0  # LERF relevance in (0, 1) on every voxel
    # The same splat without the semantic field: same Gaussians, same occupancy.
    oracle, oracle_update = runs["oracle_semantics"]
    assert oracle.field_trainer is None and oracle_update.snapshot.features is None
    assert torch.equal(oracle_update.snapshot.means, update.snapshot.means)
    assert torch.equal(oracle_update.voxel_map.classes, vmap.classes)


def test_observed_relevance_is_every_pixels_relevance_pooled_per_voxel(runs, frames):
    """MapUpdate.observed against brute force: every pixel of every frame lifted with its sensor
    depth (the torch twin of the targets kernel), scored by the query on the encoder's own features,
    averaged over the pixel's surface within one patch (the all-pairs reference of
    tests/test_online_observations.py) and summed into the voxel holding it."""
    from tests.test_online_observations import surface_reference
    from vista.semantic.field import distillation_targets_torch

    mapper, update = runs["learned"]
    vmap = update.voxel_map
    field = mapper.field_trainer.field
    tolerance = mapper.config.observed_depth_tolerance
    patch = mapper.image_encoder.patch_size
    assert tolerance is not None and patch > 1  # the surface mean is on: the reference below checks it
    points, values = [], []
    for frame in frames:
        features = mapper.image_encoder.encode(frame.rgb[None], frame=frame)[0]
        pixels = torch.arange(frame.height * frame.width)
        xyz, targets, weights = distillation_targets_torch(frame.depth, pixels, features, frame.K, frame.c2w,
                                                           field.lower, field.upper)
        keep = (weights > 0).numpy()
        relevance = mapper.query.relevance(targets, mode="lerf", temperature=10.0).numpy()
        relevance = surface_reference(relevance.reshape(frame.height, frame.width), frame.depth.numpy(), patch - 1,
                                      tolerance).reshape(-1)
        points.append(xyz.numpy()[keep])
        values.append(relevance[keep])
    points, values = np.concatenate(points).astype(np.float64), np.concatenate(values).astype(np.float64)
    ijk = np.floor((points - np.asarray(vmap.lower, dtype=np.float64)) / vmap.voxel_size).astype(np.int64)
    occupied = vmap.occupied_indices().cpu().numpy()
    match = (occupied[:, None, :] == ijk[None, :, :]).all(-1)  # [N, M] every voxel against every pixel
    sums, counts = (t.numpy() for t in update.observed)
    np.testing.assert_allclose(counts, match.sum(1))
    np.testing.assert_allclose(sums, match.astype(np.float64) @ values, rtol=1e-5, atol=1e-9)
    assert counts.sum() > 0.5 * len(occupied)  # most voxels were seen by the camera
    # The camera saw the ladder on the ladder: its voxels score above the rest of the room.
    seen = counts > 0
    ladder = seen & _on_the_ladder(vmap)
    observed = sums[seen] / counts[seen]
    assert ladder.sum() >= 4 and np.median(sums[ladder] / counts[ladder]) > np.percentile(observed, 90)
    assert mapper.observations.outside == 0  # the field's box holds the room
    # The oracle rungs observe the truth: the label relevance itself.
    for rung in ("oracle_semantics", "oracle_map"):
        oracle_update = runs[rung][1]
        relevance = oracle_update.voxel_map.relevance.double()
        torch.testing.assert_close(oracle_update.observed[0], relevance)
        torch.testing.assert_close(oracle_update.observed[1], torch.ones_like(relevance))


def test_oracle_semantics_relevance_is_one_exactly_on_the_targets_voxels(runs, frames):
    scene = H.scene()
    ladder = scene.labels.by_name("ladder").id
    mapper, update = runs["oracle_semantics"]
    vmap = update.voxel_map
    relevance = vmap.relevance.cpu().numpy()
    expected = _brute_target(vmap, frames, ladder)
    assert set(np.unique(relevance)) <= {0.0, 1.0}
    np.testing.assert_array_equal(relevance == 1.0, expected)
    assert expected.sum() >= 4  # the ladder is in view from the start of the easy scene
    assert _on_the_ladder(vmap)[expected].all()  # ... and they are the ladder's voxels
    # The splat's occupied voxels that hold no captured point score 0.
    holds = (vmap.occupied_indices().cpu().numpy()[:, None, :] == _voxels_of(vmap, _captured(frames))[None]).all(-1)
    assert (relevance[~holds.any(1)] == 0).all()
    # Logged point relevance: the voxel's.
    points = mapper.point_relevance(update.snapshot).cpu().numpy()
    slots = vmap.locate(update.snapshot.means).cpu().numpy()
    np.testing.assert_array_equal(points, np.where(slots >= 0, relevance[np.maximum(slots, 0)], 0.0))


def test_oracle_map_is_the_captured_depth_on_the_scenes_occupancy(runs, frames):
    scene = H.scene()
    mapper, update = runs["oracle_map"]
    vmap = update.voxel_map
    assert mapper.trainer is None and mapper.steps == 0 and mapper.gaussians == 0 and mapper.ready
    points = _captured(frames)
    assert update.snapshot.means.shape[0] == points.shape[0] and len(update.snapshot.cameras) == len(frames)
    # Occupied = the voxels holding a captured point (brute force over every pixel of every frame).
    ijk = _voxels_of(vmap, points)
    inside = ((ijk >= 0) & (ijk < np.array(vmap.dims))).all(1)
    assert {tuple(v) for v in vmap.occupied_indices().cpu().numpy()} == {tuple(v) for v in ijk[inside]}
    # ... and they lie on the scene's occupancy: above the floor's layer and below the lintels, every
    # occupied voxel is within half a voxel diagonal of a layout footprint (walls, objects' boxes)
    # overlapping its height.
    centres, s = vmap.voxel_centers().cpu().numpy(), vmap.voxel_size
    band = (centres[:, 2] - s / 2 > 0.0) & (centres[:, 2] + s / 2 <= scene.layout.door_height - 0.06)
    assert band.sum() > 50
    clearance = np.full(len(centres), np.nan)
    for z in np.unique(centres[band, 2]):  # one footprint query per layer of voxels
        layer = band & (centres[:, 2] == z)
        clearance[layer] = scene.footprints.clearance(centres[layer, :2], (z - s / 2, z + s / 2))
    assert (clearance[band] <= s * math.sqrt(0.5) + 1e-4).all()
    # Free space from every frame's rays: the floor plan's free cells around the start are free voxels.
    free = (vmap.classes.cpu().numpy() == 1).any(2)
    start = scene.start_state[:2].numpy()
    i, j = np.floor((start - vmap.lower[:2]) / s).astype(int)
    assert free[i, j]
    # Relevance: the same rule as oracle_semantics, on the oracle's own occupancy.
    expected = _brute_target(vmap, frames, scene.labels.by_name("ladder").id)
    np.testing.assert_array_equal(vmap.relevance.cpu().numpy() == 1.0, expected)
    assert expected.sum() >= 4 and _on_the_ladder(vmap)[expected].all()


@pytest.mark.parametrize("perception", ["oracle_map", "oracle_semantics"])
def test_episode_runs_every_rung_and_its_detections_are_the_target(tiny, perception):
    """An episode on an oracle rung: the episode's mapper is vista.online's, every detection lies
    on the ladder (relevance is 1 only there) and nothing away from it is relevant."""

    config = dataclasses.replace(tiny, perception=perception, sim=dataclasses.replace(tiny.sim, budget=4.0))
    episode = Episode(H.scene(), "find the ladder", RandomPlanner(), config, seed=0, device="cpu")
    result = episode.run()
    keep = episode.state
    record = result.to_dict()
    validate_episode(record)
    assert isinstance(keep.mapper, OnlineMapper) and keep.mapper.perception == perception
    assert record["config"]["perception"] == perception
    assert (record["train_steps"] == 0) is (perception == "oracle_map")
    assert record["detections"] and all(d["correct"] for d in record["detections"])
    assert all(r["other_relevance_p99"] in (0.0, None) for r in record["replans"])


def test_bad_input_raises_clear_errors(tiny, frames):
    stream = to_config(StreamingConfig, tiny.streaming)
    with pytest.raises(ValueError, match="config: expected a vista.online MapConfig"):
        OnlineMapper({"voxel_size": 0.1}, stream, center=(0, 0), device="cpu", seed=0)
    with pytest.raises(ValueError, match="streaming: expected"):
        OnlineMapper(MapConfig(), {}, center=(0, 0), device="cpu", seed=0)
    with pytest.raises(ValueError, match="perception: expected one of"):
        OnlineMapper(MapConfig(), stream, center=(0, 0), device="cpu", seed=0, perception="oracle")
    with pytest.raises(ValueError, match="target_label: perception 'oracle_map' needs"):
        OnlineMapper(MapConfig(), stream, center=(0, 0), device="cpu", seed=0, perception="oracle_map")
    with pytest.raises(ValueError, match="query: the learned map scores a query with the semantic field"):
        OnlineMapper(MapConfig(), stream, center=(0, 0), device="cpu", seed=0, query="find the ladder")
    with pytest.raises(ValueError, match="encoders: the semantic field needs"):
        OnlineMapper(MapConfig(), stream, center=(0, 0), device="cpu", seed=0, semantic=tiny.semantic)
    with pytest.raises(ValueError, match="center: expected"):
        OnlineMapper(MapConfig(), stream, center=(0, 0, 0, 0), device="cpu", seed=0)
    with pytest.raises(ValueError, match="center: map.z_low is null"):
        OnlineMapper(MapConfig(z_low=None), stream, center=(0, 0), device="cpu", seed=0)
    with pytest.raises(ValueError, match="center: contains NaN"):
        OnlineMapper(MapConfig(), stream, center=(0, float("nan")), device="cpu", seed=0)
    oracle = OnlineMapper(MapConfig(), stream, center=(0, 0), device="cpu", seed=0, perception="oracle_map",
                          target_label=5)
    with pytest.raises(ValueError, match="surfaces: no frame captured yet"):
        oracle.update((0.0, 0.0))
    with pytest.raises(ValueError, match="frame 'f0': the simulator's truth needs rendered depth and labels"):
        oracle.add_frame(dataclasses.replace(frames[0], labels=None))
    with pytest.raises(ValueError, match="depth is None"):
        oracle.add_frame(dataclasses.replace(frames[0], depth=None))
    oracle.add_frame(frames[0])
    with pytest.raises(ValueError, match="expected the first frame's camera"):
        oracle.add_frame(dataclasses.replace(frames[1], K=frames[1].K * 1.1))
    with pytest.raises(ValueError, match="frame: expected a vista.data PosedFrame"):
        CapturedSurfaces().add("frame")
    with pytest.raises(ValueError, match="target_label: expected a label id"):
        label_relevance(oracle.voxel_map, np.zeros((1, 3)), np.zeros(1), -1)
    with pytest.raises(ValueError, match="labels: expected shape"):
        label_relevance(oracle.voxel_map, np.zeros((2, 3)), np.zeros(3), 5)
    for bad, match in (({"voxel_size": 0.0}, "voxel_size"), ({"extent": [1.0, 2.0]}, "extent"),
                       ({"z_low": "floor"}, "z_low"), ({"min_opacity": 1.0}, "min_opacity"),
                       ({"pixel_stride": 0}, "pixel_stride"), ({"far": -1.0}, "far"),
                       ({"train_pixel_stride": 2}, "map: unknown key")):
        with pytest.raises(ValueError, match=match):
            to_config(MapConfig, bad, "map")
    with pytest.raises(ValueError, match="perception: expected one of"):
        episode_config({"perception": "oracle"})
    with pytest.raises(ValueError, match="relevance.mode"):
        to_config(RelevanceConfig, {"mode": "softmax"}, "relevance")
    with pytest.raises(ValueError, match="relevance.temperature: expected a number"):
        to_config(RelevanceConfig, {"temperature": "hot"}, "relevance")
    with pytest.raises(ValueError, match="relevance.negatives"):
        to_config(RelevanceConfig, {"negatives": "object"}, "relevance")
    with pytest.raises(ValueError, match="relevance: unknown key"):
        to_config(RelevanceConfig, {"negative": ["object"]}, "relevance")
