"""StreamingTrainer: growth where a new frame sees unmapped space, frames appended during
training are used, field-trainer calls, snapshots, determinism."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from vista.cameras import Cameras
from vista.config import to_config
from vista.data.frame import PosedFrame
from vista.data.streaming import StreamingDataset
from vista.geometry import look_at
from vista.splat.model import SH_C0, GaussianModel, backproject_depth
from vista.splat.streaming import StreamingConfig, StreamingTrainer, online_train_config

WIDTH, HEIGHT = 32, 24
K = torch.tensor([[26.0, 0.0, 16.0], [0.0, 26.0, 12.0], [0.0, 0.0, 1.0]])


@pytest.fixture(autouse=True)
def _one_torch_thread():
    # Tiny tensors on a shared 2-core machine: torch's thread pool only adds contention.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _two_walls() -> GaussianModel:
    """Two dense, opaque textured walls: one at y = +2 (seen looking +y), one at x = +2."""
    grid = np.stack(np.meshgrid(np.linspace(-1.5, 1.5, 24), np.linspace(-1.0, 1.0, 16)), -1).reshape(-1, 2)
    wall_y = np.stack([grid[:, 0], np.full(len(grid), 2.0), grid[:, 1]], 1)
    wall_x = np.stack([np.full(len(grid), 2.0), grid[:, 0], grid[:, 1]], 1)
    points = np.concatenate([wall_y, wall_x]).astype(np.float32)
    rng = np.random.default_rng(0)
    colors = rng.uniform(0.1, 0.9, (len(points), 3)).astype(np.float32)
    return GaussianModel.from_points(points, colors, scales=np.full(len(points), 0.09), opacity=0.95, sh_degree=0, device="cpu")


WORLD = _two_walls()


def _frame(target, name: str, eye=(0.0, 0.0, 0.0)) -> PosedFrame:
    c2w = look_at(list(eye), list(target))
    with torch.no_grad():
        out = WORLD.render(Cameras(K, c2w, WIDTH, HEIGHT))
    depth = torch.where(out.alpha > 0.5, out.depth / out.alpha.clamp(min=1e-6), torch.zeros_like(out.depth))
    return PosedFrame(rgb=out.rgb.clamp(0, 1), K=K, c2w=c2w, depth=depth, name=name)


FACING_Y = _frame([0.0, 2.0, 0.0], "facing_y")
FACING_X = _frame([2.0, 0.0, 0.0], "facing_x")


def _config(**overrides) -> StreamingConfig:
    train = online_train_config()
    train.sh_degree = 0
    values = dict(iterations_per_frame=5, add_stride=2, train=train)
    values.update(overrides)
    return StreamingConfig(**values)


@all_devices
def test_first_frame_adds_one_projective_gaussian_per_strided_pixel(device):
    dataset = StreamingDataset([FACING_Y])
    trainer = StreamingTrainer(dataset, _config(iterations_per_frame=0), device=device, seed=0)
    expected_mask = torch.zeros(HEIGHT, WIDTH, dtype=torch.bool)
    expected_mask[::2, ::2] = True
    expected_mask &= FACING_Y.depth > 0
    assert torch.equal(trainer.unmapped_pixels(FACING_Y).cpu(), expected_mask)
    result = trainer.poll()
    assert result.added == [int(expected_mask.sum())] and len(trainer.model) == int(expected_mask.sum())
    points, index = backproject_depth(FACING_Y.depth, K, FACING_Y.c2w, expected_mask)
    model = trainer.model.to("cpu")
    np.testing.assert_allclose(model.means.detach().numpy(), points.numpy(), atol=1e-5)
    depth = FACING_Y.depth.reshape(-1)[index]
    sigma = 2 * depth / 26.0  # stride x depth / focal
    np.testing.assert_allclose(model.scales().detach().numpy(), sigma[:, None].repeat(1, 3).numpy(), rtol=1e-5)
    np.testing.assert_allclose(model.opacities().detach().numpy(), 0.5, rtol=1e-5)
    np.testing.assert_allclose(model.sh0[:, 0].detach().numpy() * SH_C0 + 0.5, FACING_Y.rgb.reshape(-1, 3)[index].numpy(), atol=1e-6)


@all_devices
def test_growth_for_new_region_not_for_repeated_frame(device):
    dataset = StreamingDataset()
    trainer = StreamingTrainer(dataset, _config(), device=device, seed=0)
    dataset.append(FACING_Y)
    first = trainer.poll().added[0]
    dataset.append(FACING_Y)  # the same view again: nothing unmapped
    repeated = trainer.poll().added[0]
    dataset.append(FACING_X)  # turns 90 degrees to the other wall: all unmapped
    new_region = trainer.poll().added[0]
    print(f"added: first {first}, repeated {repeated}, new region {new_region}")
    assert first > 150
    assert repeated <= 0.02 * first
    assert new_region > 0.9 * first
    assert len(trainer.model) > first + new_region - 20  # pruning may drop a few


def test_observed_depth_in_front_of_the_map_adds_gaussians():
    """An object appears in front of the mapped wall: exactly its strided pixels are added."""
    dataset = StreamingDataset([FACING_Y])
    trainer = StreamingTrainer(dataset, _config(iterations_per_frame=10), device="cpu", seed=0)
    trainer.poll()
    depth = FACING_Y.depth.clone()
    patch = torch.zeros_like(depth, dtype=torch.bool)
    patch[6:14, 10:20] = True
    depth[patch] -= 0.6  # much more than the 0.1 m margin
    changed = PosedFrame(rgb=FACING_Y.rgb, K=K, c2w=FACING_Y.c2w, depth=depth, name="object")
    flagged = trainer.unmapped_pixels(changed)
    strided = torch.zeros_like(patch)
    strided[::2, ::2] = True
    assert bool((flagged[patch & strided]).all())
    assert int((flagged & ~patch).sum()) <= 3
    before = len(trainer.model)
    dataset.append(changed)
    added = trainer.poll().added[0]
    assert added == int(flagged.sum()) and len(trainer.model) >= before + added - 5


class RecordingField:
    """A FeatureFieldTrainer that records its calls; embed is a fixed function of the points."""

    def __init__(self):
        self.calls = []

    def step(self, frames, rendered_depths):
        self.calls.append((list(frames), [d.clone() for d in rendered_depths], [d.requires_grad for d in rendered_depths]))
        return {"loss": 0.25}

    def embed(self, points):
        return torch.cat([points, points.norm(dim=1, keepdim=True)], dim=1)


def test_field_trainer_is_stepped_and_snapshot_is_complete():
    field = RecordingField()
    dataset = StreamingDataset([FACING_Y, FACING_X])
    trainer = StreamingTrainer(dataset, _config(iterations_per_frame=3), device="cpu", seed=0, field_trainer=field)
    result = trainer.poll()
    assert result.new_frames == 2 and result.steps == 6 and len(field.calls) == 6
    assert result.last["field_loss"] == 0.25
    for (frames, depths, grads), index in zip(field.calls, trainer.history):
        assert len(frames) == 1 and frames[0] is dataset[index]
        assert depths[0].shape == (HEIGHT, WIDTH) and grads == [False]
    # The depth handed over is the expected depth (accumulated / alpha) where alpha > 0.5, else 0.
    last_frames, last_depths, _ = field.calls[-1]
    with torch.no_grad():
        out = trainer.model.render(last_frames[0].camera)
    assert bool((last_depths[0][out.alpha <= 0.5] == 0).all())
    covered = out.alpha > 0.5
    assert int(covered.sum()) > 100
    # Within a few cm of the true depth where both are defined.
    both = covered & (last_frames[0].depth > 0)
    assert float((last_depths[0][both] - last_frames[0].depth[both]).abs().median()) < 0.05

    snap = trainer.snapshot(max_cameras=1, seed=3)
    assert torch.equal(snap.means, trainer.model.means.detach())
    assert torch.equal(snap.opacities, trainer.model.opacities().detach())
    assert torch.equal(snap.colors, trainer.model.colors())
    assert torch.equal(snap.features, field.embed(snap.means))
    expected_c2w, _ = dataset.sample_poses(1, 3)
    assert torch.equal(snap.cameras.c2w, expected_c2w) and snap.cameras.size == (WIDTH, HEIGHT)
    assert torch.equal(snap.cameras.K, K)
    assert trainer.snapshot(max_cameras=5).cameras.c2w.shape == (2, 4, 4)
    assert StreamingTrainer(dataset, _config(), device="cpu").poll().new_frames == 2
    no_field = StreamingTrainer(StreamingDataset([FACING_Y]), _config(), device="cpu")
    no_field.poll()
    assert no_field.snapshot().features is None


def test_frames_appended_between_polls_are_trained_on():
    dataset = StreamingDataset([FACING_Y])
    trainer = StreamingTrainer(dataset, _config(iterations_per_frame=4, recent_window=1, recent_fraction=1.0), device="cpu", seed=0)
    trainer.poll()
    assert trainer.history == [0, 0, 0, 0]
    dataset.append(FACING_X)
    trainer.poll()
    # The newest frame is trained first, then (recent_window 1) only the newest.
    assert trainer.history[4:] == [1, 1, 1, 1]
    trainer.train(3)
    assert trainer.history[8:] == [1, 1, 1]


def test_background_thread_consumes_frames_appended_while_training():
    dataset = StreamingDataset()
    trainer = StreamingTrainer(dataset, _config(iterations_per_frame=2), device="cpu", seed=0)
    trainer.start()
    try:
        dataset.append(FACING_Y)
        deadline = time.time() + 30
        while trainer.step_count < 6 and time.time() < deadline:  # idle training on frame 0
            time.sleep(0.01)
        dataset.append(FACING_X)
        while (trainer.consumed < 2 or 1 not in trainer.history) and time.time() < deadline:
            time.sleep(0.01)
    finally:
        trainer.stop(timeout=30)
    assert trainer.consumed == 2
    assert trainer.step_count >= 6 and 1 in trainer.history
    first_new = trainer.history.index(1)
    assert first_new >= 6  # frame 1 arrived while the thread was already training on frame 0
    snap = trainer.snapshot(max_cameras=2)
    assert snap.cameras.c2w.shape == (2, 4, 4) and snap.means.shape[0] == len(trainer.model)


def test_streaming_is_deterministic_per_seed():
    def run(seed: int):
        dataset = StreamingDataset()
        trainer = StreamingTrainer(dataset, _config(iterations_per_frame=6), device="cpu", seed=seed)
        for frame in (FACING_Y, FACING_X, FACING_Y):
            dataset.append(frame)
            trainer.poll()
        return trainer

    a, b, c = run(0), run(0), run(5)
    assert a.history == b.history and a.history != c.history
    for name, param in a.model.params().items():
        assert torch.equal(param, b.model.params()[name]), name


def test_bad_streams_are_named():
    with pytest.raises(ValueError, match="dataset"):
        StreamingTrainer([FACING_Y], _config(), device="cpu")
    no_depth = PosedFrame(rgb=FACING_Y.rgb, K=K, c2w=FACING_Y.c2w, name="rgb_only")
    trainer = StreamingTrainer(StreamingDataset([no_depth]), _config(), device="cpu")
    with pytest.raises(ValueError, match="no depth"):
        trainer.poll()
    with pytest.raises(ValueError, match="snapshot"):
        trainer.snapshot()
    dataset = StreamingDataset([FACING_Y])
    trainer = StreamingTrainer(dataset, _config(iterations_per_frame=1), device="cpu")
    trainer.poll()
    small = PosedFrame(rgb=torch.zeros(12, 16, 3), K=K, c2w=FACING_Y.c2w, depth=torch.ones(12, 16))
    dataset.append(small)
    with pytest.raises(ValueError, match="24x32"):
        trainer.poll()
    with pytest.raises(ValueError, match="recent_fraction"):
        StreamingConfig(recent_fraction=1.5)
    with pytest.raises(ValueError, match="unknown keys"):
        to_config(StreamingConfig, {"iterations": 3})
    assert math.isfinite(trainer.trainer.extent)


def test_max_gaussians_caps_frame_growth():
    dataset = StreamingDataset([FACING_Y])
    trainer = StreamingTrainer(dataset, _config(iterations_per_frame=0, max_gaussians=50), device="cpu")
    assert trainer.poll().added == [50] and len(trainer.model) == 50
    rows = (trainer.model.means.detach() @ FACING_Y.w2c[:3, :3].T + FACING_Y.w2c[:3, 3])[:, 1]
    assert float(rows.min()) < -0.5 and float(rows.max()) > 0.5  # spread over the image, not the top rows
    dataset.append(FACING_X)
    assert trainer.poll().added == [0]


def test_streams_a_simulated_rgbd_capture():
    """Online mapping of the simulator's tour: every frame is integrated, the map grows as the
    robot sees new space, and the frames seen so far are reproduced (measured on CPU: about
    21-23 dB after 6 frames x 10 iterations; an empty map renders them at about 8-10 dB)."""
    from vista.metrics.image import psnr
    from vista.sim import capture_frames, make_scene

    frames = capture_frames(make_scene("easy", seed=0), num_frames=24, width=64, height=48, seed=0, device="cpu")[:6]
    train = online_train_config()
    train.sh_degree = 1
    dataset = StreamingDataset()
    trainer = StreamingTrainer(dataset, StreamingConfig(iterations_per_frame=10, train=train), device="cpu", seed=0)
    sizes = []
    for frame in frames:
        dataset.append(frame)
        result = trainer.poll()
        assert result.new_frames == 1 and result.steps == 10
        sizes.append(len(trainer.model))
    assert sizes[0] == int((frames[0].depth[::2, ::2] > 0).sum())
    assert all(b > a for a, b in zip(sizes, sizes[1:]))  # each tour frame sees some new space
    empty = [float(psnr(torch.zeros_like(f.rgb), f.rgb)) for f in frames]
    with torch.no_grad():
        mapped = [float(psnr(trainer.trainer.render_frame(f).rgb.clamp(0, 1), f.rgb)) for f in frames]
    print(f"seen-frame PSNR {np.mean(empty):.2f} (empty map) -> {np.mean(mapped):.2f} dB")
    assert np.mean(mapped) > np.mean(empty) + 8.0 and min(mapped) > 18.0
    assert set(trainer.history) == set(range(6))
    snap = trainer.snapshot(max_cameras=4, seed=0)
    assert snap.means.shape[0] == sizes[-1] and snap.cameras.c2w.shape == (4, 4, 4)
