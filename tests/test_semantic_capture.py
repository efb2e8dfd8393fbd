"""End to end on a simulated capture: label-text features distilled into the field, then queried.

Points: the capture's depth back-projected at a regular subset of pixels, with their ground-truth
labels (not the splat's means: this test isolates the semantic stage). The field is trained with
the sensor depth standing in for the splat's rendered depth.
"""

from __future__ import annotations

import pytest
import torch
from sklearn.metrics import roc_auc_score

from vista.semantic.encoders import image_encoder, text_encoder
from vista.semantic.field import FieldConfig, TrainerConfig, backproject, make_field_trainer
from vista.semantic.relevance import encode_query

sim_scene = pytest.importorskip("vista.sim.scene")
sim_capture = pytest.importorskip("vista.sim.capture")

STRUCTURAL = {"nothing", "wall", "floor", "ceiling", "door frame"}
SYNONYMS = {"sofa": "couch"}  # the scene's target, queried by a word not in its label


@pytest.fixture
def one_thread():
    # Two cores shared by many processes: torch's thread pool spins; one thread is much faster.
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


def _eval_points(frames, stride: int = 2):
    points, labels = [], []
    for frame in frames:
        rows, cols = torch.meshgrid(torch.arange(0, frame.height, stride), torch.arange(0, frame.width, stride), indexing="ij")
        rows, cols = rows.reshape(-1), cols.reshape(-1)
        depth = frame.depth[rows, cols]
        hit = depth > 0
        points.append(backproject(depth[hit], rows[hit], cols[hit], frame.K, frame.c2w))
        labels.append(frame.labels[rows, cols][hit])
    return torch.cat(points), torch.cat(labels)


def test_relevance_separates_queried_objects_after_training(one_thread):
    scene = sim_scene.make_scene("default", seed=0, target="sofa")
    frames = sim_capture.capture_frames(scene, num_frames=24, width=80, height=60, seed=0, device="cpu")
    text = text_encoder("minilm", device="cpu")
    encoder = image_encoder("label-text", labels=scene.labels, text_encoder=text, patch_size=2, noise=0.02, seed=0, device="cpu")
    lower, upper = scene.bounds
    trainer = make_field_trainer(
        lower - 0.1, upper + 0.1, encoder,
        FieldConfig(levels=8, features_per_level=2, log2_table_size=14, base_resolution=8, max_resolution=256, hidden_dim=64),
        TrainerConfig(rays_per_frame=256, grid_lr=3e-2, mlp_lr=1e-2),
        device="cpu", seed=0,
    )
    # 300 steps: at 150 the chair / sofa pairwise AUROC still spread 0.76-0.92 over seeds (float
    # rounding of the targets alone moved seed 0 across the bar); at 300, 0.89-0.95.
    for step in range(300):
        start = (step * 6) % len(frames)
        stats = trainer.step(frames[start : start + 6], None)
    assert stats["semantic_cosine"] > 0.85

    points, labels = _eval_points(frames[1::3])
    features = trainer.embed(points)
    present = {scene.labels[int(i)].name: int(n) for i, n in zip(*torch.unique(labels, return_counts=True))}
    objects = sorted((name for name in present if name not in STRUCTURAL), key=lambda name: -present[name])
    assert "sofa" in objects, present
    targets = ["sofa"] + [name for name in objects if name != "sofa"][:3]
    assert len(targets) >= 3, present
    scores = {}
    for name in targets:
        query = encode_query(text, SYNONYMS.get(name, name))
        is_target = (labels == scene.labels.by_name(name).id).numpy()
        scores[name] = roc_auc_score(is_target, query.relevance(features).numpy())
    assert all(score >= 0.9 for score in scores.values()), scores
    # Changing the query needs no retraining, and each query tells its object from the others'
    # (pairwise AUROC over the points of two target classes only; the bar is lower than against
    # the rest because related classes such as chair / sofa are close in the text space itself).
    relevances = {name: encode_query(text, SYNONYMS.get(name, name)).relevance(features).numpy() for name in targets}
    for name in targets:
        for other in targets:
            if other == name:
                continue
            ids = (scene.labels.by_name(name).id, scene.labels.by_name(other).id)
            pair = ((labels == ids[0]) | (labels == ids[1])).numpy()
            pairwise = roc_auc_score((labels == ids[0]).numpy()[pair], relevances[name][pair])
            assert pairwise >= 0.8, (name, other, pairwise)


def test_joint_training_with_the_streaming_splat(one_thread):
    """The field as the StreamingTrainer's FeatureFieldTrainer: trained on the splat's rendered
    depth, published at the Gaussian means; the means nearest the sofa's surface rank highest
    for "couch" (labels of the means: the label of the nearest ground-truth depth point)."""
    streaming = pytest.importorskip("vista.splat.streaming")
    from scipy.spatial import cKDTree

    from vista.data.streaming import StreamingDataset

    scene = sim_scene.make_scene("default", seed=0, target="sofa")
    sofa = scene.labels.by_name("sofa").id
    frames = sim_capture.capture_frames(scene, num_frames=24, width=64, height=48, seed=0, device="cpu")
    # The six views that see most of the sofa, in capture order: a short run that covers it.
    chosen = sorted(sorted(range(len(frames)), key=lambda i: -int((frames[i].labels == sofa).sum()))[:6])
    frames = [frames[i] for i in chosen]
    text = text_encoder("minilm", device="cpu")
    encoder = image_encoder("label-text", labels=scene.labels, text_encoder=text, patch_size=4, device="cpu")
    lower, upper = scene.bounds
    trainer = make_field_trainer(
        lower - 0.5, upper + 0.5, encoder,
        FieldConfig(levels=8, log2_table_size=14, base_resolution=8, max_resolution=256),
        TrainerConfig(rays_per_frame=1024, grid_lr=3e-2, mlp_lr=1e-2), device="cpu", seed=0,
    )
    splat = streaming.StreamingTrainer(StreamingDataset(frames), {"iterations_per_frame": 20}, device="cpu", seed=0, field_trainer=trainer)
    result = splat.poll()
    assert result.last["field_semantic_points"] > 0 and result.last["field_semantic_cosine"] > 0.8
    snapshot = splat.snapshot()
    assert snapshot.features.shape == (snapshot.means.shape[0], 384)
    torch.testing.assert_close(snapshot.features.norm(dim=1), torch.ones(snapshot.means.shape[0]))
    points, labels = _eval_points(frames, stride=1)
    distance, nearest = cKDTree(points.numpy()).query(snapshot.means.numpy())
    near = distance < 0.1  # means on (or close to) the observed surfaces
    is_sofa = (labels[nearest] == sofa).numpy()[near]
    assert is_sofa.sum() > 100 and near.mean() > 0.7
    score = encode_query(text, "couch").relevance(snapshot.features).numpy()[near]
    assert roc_auc_score(is_sofa, score) >= 0.9
