"""Semantic field, its trainer (pixel lookup, back-projection, loss, caching) and voxel relevance."""

from __future__ import annotations

import logging

import pytest
import torch
import torch.nn.functional as F

from tests.helpers import all_devices
from vista.config import to_config
from vista.data.frame import PosedFrame
from vista.semantic.encoders import LabelTextEncoder, TextEncoder
from vista.semantic.field import (
    FieldConfig,
    FieldTrainer,
    SemanticField,
    TrainerConfig,
    backproject,
    bilinear_lookup,
    make_field_trainer,
)
from vista.semantic.relevance import relevance, voxel_relevance

@pytest.fixture
def one_thread():
    # Two cores shared by many processes: torch's thread pool spins; one thread is much faster.
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


SMALL = FieldConfig(levels=6, features_per_level=2, log2_table_size=12, base_resolution=4, max_resolution=64, hidden_dim=32)


class HashedTextEncoder(TextEncoder):
    """A deterministic stand-in text model: a fixed random unit vector per distinct text."""

    name = "hashed"

    def __init__(self, dim: int = 8, device: str = "cpu"):
        self.dim, self.device, self.calls = dim, device, 0

    def _encode(self, texts):
        self.calls += 1
        rows = []
        for text in texts:
            seed = sum((k + 1) * ord(c) for k, c in enumerate(text))
            rows.append(torch.randn(self.dim, generator=torch.Generator().manual_seed(seed)))
        return torch.stack(rows).to(self.device)


class CountingEncoder(LabelTextEncoder):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.encoded = 0

    def encode(self, rgb, frame=None):
        self.encoded += 1
        return super().encode(rgb, frame)


def _plane_frames(height: float = 2.0, size: int = 32, count: int = 4):
    """Cameras looking straight down at the floor z = 0; label 1 where x < 0, 2 where x >= 0,
    3 where additionally y > 0.6 (a strip), exact per pixel centre."""
    focal = size * 0.8
    K = torch.tensor([[focal, 0.0, size / 2], [0.0, focal, size / 2], [0.0, 0.0, 1.0]])
    frames = []
    for index in range(count):
        cx, cy = 0.6 * (index % 2) - 0.3, 0.6 * (index // 2) - 0.3
        c2w = torch.eye(4)
        c2w[:3, :3] = torch.tensor([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
        c2w[:3, 3] = torch.tensor([cx, cy, height])
        rows, cols = torch.meshgrid(torch.arange(size), torch.arange(size), indexing="ij")
        x = cx + (cols + 0.5 - K[0, 2]) / focal * height
        y = cy - (rows + 0.5 - K[1, 2]) / focal * height
        labels = torch.where(x < 0, 1, 2)
        labels = torch.where((x >= 0) & (y > 0.6), 3, labels).to(torch.int32)
        frames.append(PosedFrame(rgb=torch.zeros(size, size, 3), K=K, c2w=c2w, depth=torch.full((size, size), height), labels=labels, name=f"f{index}"))
    return frames


def test_bilinear_lookup_matches_cell_centre_interpolation():
    generator = torch.Generator().manual_seed(0)
    grid = torch.randn(3, 4, 5, generator=generator)  # h=3, w=4 cells over a 12 x 16 image
    rows = torch.tensor([0, 5, 11, 6, 2])
    cols = torch.tensor([0, 7, 15, 2, 9])
    got = bilinear_lookup(grid, rows, cols, 12, 16)
    for k in range(5):  # brute force: cell (a, b) centred at ((b + 0.5) * 4, (a + 0.5) * 4) pixels
        u = ((cols[k] + 0.5) / 4 - 0.5).clamp(0, 3).item()
        v = ((rows[k] + 0.5) / 4 - 0.5).clamp(0, 2).item()
        b0, a0 = min(int(u), 2), min(int(v), 1)
        fu, fv = u - b0, v - a0
        expected = (
            (1 - fu) * (1 - fv) * grid[a0, b0] + fu * (1 - fv) * grid[a0, b0 + 1]
            + (1 - fu) * fv * grid[a0 + 1, b0] + fu * fv * grid[a0 + 1, b0 + 1]
        )
        torch.testing.assert_close(got[k], expected, atol=1e-5, rtol=1e-5)


def test_backproject_inverts_projection():
    from vista.geometry import invert_rigid, look_at, project_points

    K = torch.tensor([[50.0, 0.0, 31.0], [0.0, 55.0, 25.0], [0.0, 0.0, 1.0]])
    c2w = look_at(torch.tensor([1.0, -2.0, 1.5]), torch.tensor([0.0, 0.0, 0.5]))
    rows, cols = torch.tensor([0, 10, 40, 49]), torch.tensor([0, 30, 12, 63])
    depth = torch.tensor([1.0, 2.5, 0.7, 4.0])
    points = backproject(depth, rows, cols, K, c2w)
    pixels, z = project_points(K, invert_rigid(c2w), points)
    torch.testing.assert_close(z, depth, atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(pixels, torch.stack([cols + 0.5, rows + 0.5], dim=1).float(), atol=1e-3, rtol=1e-4)


@all_devices
def test_field_backends_agree_and_embed_is_normalised(device, caplog):
    fields = [
        SemanticField([-1, -1, 0], [1, 2, 1], 8, FieldConfig(**{**SMALL.__dict__, "backend": backend}), device=device, seed=3)
        for backend in ("warp", "torch")
    ]
    points = (torch.rand(200, 3, generator=torch.Generator().manual_seed(1)) * torch.tensor([2.0, 3.0, 1.0]) + torch.tensor([-1.0, -1.0, 0.0])).to(device)
    outputs = [field(points) for field in fields]
    assert outputs[0].shape == (200, 8) and outputs[0].device.type == torch.device(device).type
    torch.testing.assert_close(outputs[0], outputs[1], atol=1e-5, rtol=1e-4)
    grads = [torch.autograd.grad(out.square().sum(), field.encoding.table)[0] for out, field in zip(outputs, fields)]
    torch.testing.assert_close(grads[0], grads[1], atol=1e-5, rtol=1e-4)
    embedded = fields[0].embed(points.cpu().numpy(), chunk=64)
    torch.testing.assert_close(embedded, F.normalize(outputs[0].detach(), dim=1), atol=1e-5, rtol=1e-4)
    with caplog.at_level(logging.WARNING):
        fields[0].embed(torch.tensor([[5.0, 0.0, 0.5], [0.0, 0.0, 0.5]]))
    assert fields[0].outside_count == 1 and "outside" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        fields[0].embed(torch.tensor([[5.0, 0.0, 0.5], [0.0, 9.0, 0.5], [0.0, 0.0, 0.5]]))
    assert fields[0].outside_count == 3 and "outside" not in caplog.text


def test_field_bad_input():
    with pytest.raises(ValueError, match="upper"):
        SemanticField([0, 0, 0], [1, 0, 1], 8, SMALL, device="cpu")
    with pytest.raises(ValueError, match="out_dim"):
        SemanticField([0, 0, 0], [1, 1, 1], 0, SMALL, device="cpu")
    with pytest.raises(ValueError, match="unknown keys"):
        SemanticField([0, 0, 0], [1, 1, 1], 8, {"levels": 4, "tablesize": 3}, device="cpu")
    with pytest.raises(ValueError, match="points"):
        SemanticField([0, 0, 0], [1, 1, 1], 8, SMALL, device="cpu").embed(torch.zeros(3, 2))


def test_feature_dimension_mismatch_is_a_clear_error():
    encoder = LabelTextEncoder(labels={1: "left", 2: "right"}, text_encoder=HashedTextEncoder(dim=8), device="cpu")
    field = SemanticField([-1, -1, -1], [1, 1, 1], 16, SMALL, device="cpu")
    with pytest.raises(ValueError, match=r"dimension mismatch.*8-d.*16-d"):
        FieldTrainer(field, encoder, device="cpu")


@all_devices
def test_trainer_distils_label_features_onto_the_floor(device, one_thread):
    text = HashedTextEncoder(dim=8, device=device)
    encoder = CountingEncoder(labels={1: "left", 2: "right", 3: "strip"}, text_encoder=text, patch_size=2, device=device)
    trainer = make_field_trainer(
        [-2, -2, -0.5], [2, 2, 0.5], encoder, SMALL,
        TrainerConfig(rays_per_frame=512, grid_lr=3e-2, mlp_lr=1e-2), device=device, seed=0,
    )
    frames = _plane_frames()
    first = trainer.step(frames, [frame.depth for frame in frames])
    for _ in range(80):
        stats = trainer.step(frames, None)  # sensor depth fallback
    assert set(stats) == {"semantic_loss", "semantic_mse", "semantic_cosine", "semantic_points", "semantic_dropped"}
    assert stats["semantic_points"] == 4 * 512 and stats["semantic_dropped"] == 0
    assert stats["semantic_loss"] < 0.05 * first["semantic_loss"] and stats["semantic_cosine"] > 0.98
    assert encoder.encoded == 4  # one encoder pass per frame, then the cache
    labels = encoder.label_embeddings()
    probes = torch.tensor([[-0.7, 0.0, 0.0], [-0.5, -0.6, 0.0], [0.6, 0.0, 0.0], [0.5, -0.6, 0.0], [0.5, 0.9, 0.0]], device=device)
    expected = torch.tensor([0, 0, 1, 1, 2], device=device)
    similarity = trainer.embed(probes) @ labels.T  # [5, 3]
    assert similarity.argmax(dim=1).tolist() == expected.tolist()
    assert float(similarity.gather(1, expected[:, None]).min()) > 0.95


def test_trainer_drops_invalid_depth_and_checks_arguments():
    encoder = LabelTextEncoder(labels={1: "left", 2: "right", 3: "strip"}, text_encoder=HashedTextEncoder(dim=8), device="cpu")
    trainer = make_field_trainer([-2, -2, -0.5], [2, 2, 0.5], encoder, SMALL, {"rays_per_frame": 256}, device="cpu")
    frames = _plane_frames(count=2)
    holes = frames[0].depth.clone()
    holes[:, :16] = 0.0
    holes[:4] = float("nan")
    far = torch.full_like(holes, 9.0)  # lifted below the field's box: out of bounds
    stats = trainer.step(frames, [holes, far])
    assert 0 < stats["semantic_points"] < 256 and stats["semantic_dropped"] == 512 - stats["semantic_points"]
    assert all(torch.isfinite(torch.tensor(v)) for v in stats.values())
    assert all(bool(torch.isfinite(p).all()) for p in trainer.field.parameters())
    with pytest.raises(ValueError, match="rendered_depths"):
        trainer.step(frames, [holes])
    with pytest.raises(ValueError, match="frames"):
        trainer.step([], [])
    with pytest.raises(ValueError, match=r"rendered_depths\[0\]"):
        trainer.step(frames[:1], [torch.ones(3, 3)])
    with pytest.raises(ValueError, match="rays_per_frame"):
        make_field_trainer([-2, -2, -0.5], [2, 2, 0.5], encoder, SMALL, {"rays_per_frame": 0}, device="cpu")


@all_devices
def test_trainer_samples_the_same_targets_with_kernel_and_torch_twin(device):
    """FieldTrainer.sample through the Warp targets kernel (backend "warp") equals the torch twin
    (backend "torch") for one seed, invalid and out-of-box samples included."""
    frames = _plane_frames(count=3)
    holes = frames[0].depth.clone()
    holes[:, :10] = 0.0
    holes[:3] = float("nan")
    depths = [holes, torch.full_like(holes, 2.3), frames[2].depth]  # 2.3 m: below the box
    samples = []
    for backend in ("warp", "torch"):
        text = HashedTextEncoder(dim=8, device=device)
        encoder = LabelTextEncoder(labels={1: "left", 2: "right", 3: "strip"}, text_encoder=text, patch_size=4, device=device)
        config = FieldConfig(**{**SMALL.__dict__, "backend": backend})
        trainer = make_field_trainer(
            [-2, -2, -0.2], [2, 2, 0.5], encoder, config, {"rays_per_frame": 300}, device=device, seed=2
        )
        samples.append(trainer.sample(frames, [depth.to(device) for depth in depths]))
    (points, targets, weights), (twin_points, twin_targets, twin_weights) = samples
    torch.testing.assert_close(points, twin_points, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(targets, twin_targets, atol=1e-5, rtol=1e-5)
    assert torch.equal(weights, twin_weights)
    per_frame = weights.view(3, 300).sum(dim=1).tolist()
    assert 0 < per_frame[0] < 300 and per_frame[1] == 0 and per_frame[2] == 300


def test_trainer_is_deterministic_for_a_seed():
    results = []
    for _ in range(2):
        encoder = LabelTextEncoder(labels={1: "left", 2: "right", 3: "strip"}, text_encoder=HashedTextEncoder(dim=8), device="cpu")
        trainer = make_field_trainer([-2, -2, -0.5], [2, 2, 0.5], encoder, SMALL, {"rays_per_frame": 128}, device="cpu", seed=5)
        frames = _plane_frames(count=2)
        for _ in range(3):
            trainer.step(frames, None)
        results.append(trainer.embed(torch.tensor([[0.1, 0.2, 0.0]])))
    torch.testing.assert_close(results[0], results[1])


def test_voxel_relevance_goes_to_the_voxel_map():
    voxel_map_module = pytest.importorskip("vista.map.voxel_map")
    voxel_map = voxel_map_module.VoxelMap([0, 0, 0], [1, 1, 1], 0.25, device="cpu")
    generator = torch.Generator().manual_seed(0)
    points = torch.rand(300, 3, generator=generator) * 0.99
    features = F.normalize(torch.randn(300, 6, generator=generator), dim=1)
    voxel_map.integrate_points(points, features=features)
    query, negatives = torch.randn(6, generator=generator), torch.randn(4, 6, generator=generator)
    values = voxel_relevance(voxel_map, query, negatives)
    means = voxel_map.features
    torch.testing.assert_close(values, relevance(means, query, negatives))
    torch.testing.assert_close(voxel_map.relevance, values)
    cosine = voxel_relevance(voxel_map, query, mode="cosine")
    torch.testing.assert_close(voxel_map.relevance, relevance(means, query, mode="cosine").clamp(min=0))
    assert float(cosine.min()) >= 0.0


def test_yaml_config_is_the_dataclass_defaults_and_builds_a_trainer():
    from omegaconf import OmegaConf

    from vista.semantic.config import field_trainer_from_config
    from vista.study.configs import compose

    config = OmegaConf.create(OmegaConf.to_container(compose("replay", hydra_config=False).semantic))
    del config["enabled"]  # replay's own key
    assert to_config(FieldConfig, config.field) == FieldConfig()
    assert to_config(TrainerConfig, config.trainer) == TrainerConfig()
    assert config.bounds_margin == 0.5
    assert list(config.relevance.negatives) == ["object", "things", "stuff", "texture"]
    assert config.relevance.temperature == 10.0
    small = OmegaConf.merge(config, {"field": {"levels": 4, "log2_table_size": 10, "max_resolution": 32}})
    encoder = LabelTextEncoder(labels={1: "left", 2: "right"}, text_encoder=HashedTextEncoder(dim=8), device="cpu")
    trainer = field_trainer_from_config(small, [0, 0, 0], [2, 2, 1], encoder, device="cpu")
    torch.testing.assert_close(trainer.field.lower, torch.full((3,), -config.bounds_margin))
    torch.testing.assert_close(trainer.field.upper, torch.tensor([2.0, 2.0, 1.0]) + config.bounds_margin)
    assert trainer.field.encoding.layout.levels == 4 and trainer.config.rays_per_frame == 4096


def test_voxel_relevance_from_point_relevance():
    voxel_map_module = pytest.importorskip("vista.map.voxel_map")
    from vista.semantic.relevance import voxel_relevance_from_points

    voxel_map = voxel_map_module.VoxelMap([0, 0, 0], [1, 1, 0.5], 0.25, device="cpu")
    generator = torch.Generator().manual_seed(1)
    points = torch.rand(200, 3, generator=generator) * torch.tensor([0.99, 0.99, 0.49])
    voxel_map.integrate_points(points)
    values = torch.rand(200, generator=generator)
    extra = torch.tensor([[2.0, 0.5, 0.2]])  # outside the grid: ignored
    got = voxel_relevance_from_points(voxel_map, torch.cat([points, extra]), torch.cat([values, torch.ones(1)]))
    voxel_of = torch.floor(points / 0.25).long()
    for slot, index in enumerate(voxel_map.occupied_indices().tolist()):  # brute force per voxel
        members = (voxel_of == torch.tensor(index)).all(dim=1)
        torch.testing.assert_close(got[slot], values[members].mean())
    torch.testing.assert_close(voxel_map.relevance, got)
