"""GaussianModel: constructors, activations, state, growth / pruning with Adam moments."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from vista.cameras import Cameras
from vista.data.frame import PosedFrame
from vista.geometry import look_at, project_points
from vista.splat.model import SH_C0, GaussianModel, backproject_depth, knn_rms_distance, make_optimizer
from vista.splat.reference import rasterize_reference


@pytest.fixture(autouse=True)
def _one_torch_thread():
    # Tiny tensors on a shared 2-core machine: torch's thread pool only adds contention.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _brute_knn(points: np.ndarray, k: int) -> np.ndarray:
    d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    d[np.arange(len(points)), np.arange(len(points))] = np.inf
    return np.sqrt((np.sort(d, axis=1)[:, :k] ** 2).mean(axis=1))


def test_knn_rms_distance_matches_brute_force_across_chunks():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(257, 3)).astype(np.float32)
    # A tiny chunk bound forces many chunks (257 * 8 distances at a time).
    expected = _brute_knn(points.astype(np.float64), 3)
    got = knn_rms_distance(torch.as_tensor(points), k=3, chunk_elements=257 * 8, method="cdist").numpy()
    np.testing.assert_allclose(got, expected, rtol=1e-4)
    tree = knn_rms_distance(torch.as_tensor(points), k=3, method="kdtree").numpy()
    np.testing.assert_allclose(tree, expected, rtol=1e-5)
    # Far from the origin with millimetre spacing: still exact (no matmul cancellation).
    offset = torch.as_tensor(points * 1e-3 + 1000.0, dtype=torch.float32)
    far = knn_rms_distance(offset, k=3, method="cdist").numpy()
    np.testing.assert_allclose(far, _brute_knn(offset.double().numpy(), 3), rtol=2e-2)
    assert knn_rms_distance(torch.zeros(1, 3)).tolist() == [0.0]
    two = knn_rms_distance(torch.tensor([[0.0, 0.0, 0.0], [0.0, 3.0, 4.0]]))
    np.testing.assert_allclose(two.numpy(), [5.0, 5.0])


def test_from_points_parameters_and_activations():
    rng = np.random.default_rng(1)
    points = rng.uniform(-1, 1, (50, 3)).astype(np.float32)
    colors = rng.uniform(0, 1, (50, 3)).astype(np.float32)
    model = GaussianModel.from_points(points, colors, sh_degree=2, opacity=0.3, feature_dim=5, device="cpu")
    assert len(model) == 50 and model.sh_degree == 2
    assert model.shN.shape == (50, 8, 3) and model.sh.shape == (50, 9, 3)
    assert model.features.shape == (50, 5) and model.feature_dim == 5
    np.testing.assert_allclose(model.colors().numpy(), colors, atol=1e-6)
    np.testing.assert_allclose(model.sh0[:, 0].detach().numpy(), (colors - 0.5) / SH_C0, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(model.opacities().detach().numpy(), 0.3, rtol=1e-6)
    expected_scale = _brute_knn(points.astype(np.float64), 3)
    np.testing.assert_allclose(model.scales().detach().numpy(), np.repeat(expected_scale[:, None], 3, 1), rtol=1e-4)
    np.testing.assert_allclose(model.normalized_quats().detach().numpy(), np.tile([1.0, 0, 0, 0], (50, 1)))


def test_backproject_depth_reprojects_to_pixel_centres():
    height, width = 6, 8
    K = torch.tensor([[7.0, 0.0, 4.1], [0.0, 6.0, 2.9], [0.0, 0.0, 1.0]])
    c2w = look_at([1.0, -2.0, 0.5], [0.0, 0.0, 0.3])
    rng = np.random.default_rng(2)
    depth = torch.as_tensor(rng.uniform(1.0, 3.0, (height, width)), dtype=torch.float32)
    depth[1, 2] = 0.0
    points, index = backproject_depth(depth, K, c2w)
    assert points.shape == (height * width - 1, 3)
    pixels, z = project_points(K, torch.linalg.inv(c2w), points)
    rows, cols = index // width, index % width
    np.testing.assert_allclose(pixels[:, 0].numpy(), cols.numpy() + 0.5, atol=1e-4)
    np.testing.assert_allclose(pixels[:, 1].numpy(), rows.numpy() + 0.5, atol=1e-4)
    np.testing.assert_allclose(z.numpy(), depth.reshape(-1)[index].numpy(), rtol=1e-5)


def test_from_depth_subsamples_and_colours():
    height, width = 8, 10
    K = torch.tensor([[9.0, 0.0, 5.0], [0.0, 9.0, 4.0], [0.0, 0.0, 1.0]])
    rgb = torch.rand(height, width, 3, generator=torch.Generator().manual_seed(0))
    depth = torch.full((height, width), 2.0)
    depth[0, 0] = 0.0  # invalid: skipped
    frame = PosedFrame(rgb=rgb, K=K, c2w=torch.eye(4), depth=depth)
    model = GaussianModel.from_depth([frame], stride=2, sh_degree=0, device="cpu")
    # Pixels on the stride grid: 4 x 5 = 20, minus the one without depth.
    assert len(model) == 19
    expected = rgb[::2, ::2].reshape(-1, 3)[1:]
    np.testing.assert_allclose(model.colors().numpy(), expected.numpy(), atol=1e-6)
    assert torch.allclose(model.means[:, 2], torch.full((19,), 2.0))
    capped = GaussianModel.from_depth([frame, frame], stride=2, max_points=7, seed=3, sh_degree=0, device="cpu")
    assert len(capped) == 7
    with pytest.raises(ValueError, match="depth"):
        GaussianModel.from_depth([PosedFrame(rgb=rgb, K=K, c2w=torch.eye(4))], device="cpu")


def test_random_in_box_is_seeded_and_inside():
    a = GaussianModel.random_in_box([-1, 0, 2], [1, 0.5, 3], 300, seed=4, sh_degree=1, device="cpu")
    b = GaussianModel.random_in_box([-1, 0, 2], [1, 0.5, 3], 300, seed=4, sh_degree=1, device="cpu")
    c = GaussianModel.random_in_box([-1, 0, 2], [1, 0.5, 3], 300, seed=5, sh_degree=1, device="cpu")
    means = a.means.detach()
    assert bool((means >= torch.tensor([-1, 0, 2])).all()) and bool((means <= torch.tensor([1, 0.5, 3])).all())
    assert torch.equal(a.means, b.means) and not torch.equal(a.means, c.means)
    with pytest.raises(ValueError, match="upper"):
        GaussianModel.random_in_box([0, 0, 0], [1, 0, 1], 10, device="cpu")


@all_devices
def test_render_passes_activated_parameters(device):
    rng = np.random.default_rng(6)
    count = 40
    model = GaussianModel(
        rng.uniform(-0.5, 0.5, (count, 3)),
        rng.normal(size=(count, 4)),
        np.log(rng.uniform(0.05, 0.2, (count, 3))),
        rng.normal(size=count),
        rng.normal(size=(count, 1, 3)),
        0.3 * rng.normal(size=(count, 3, 3)),
        rng.normal(size=(count, 5)),
        device=device,
    )
    K = torch.tensor([[30.0, 0.0, 16.0], [0.0, 30.0, 12.0], [0.0, 0.0, 1.0]])
    camera = Cameras(K, look_at([0.0, -3.0, 0.4], [0.0, 0.0, 0.0]), 32, 24)
    out = model.render(camera, background=[0.1, 0.2, 0.3], with_features=True)
    quats = model.quats.detach().cpu().double().numpy()
    ref = rasterize_reference(
        torch.as_tensor(model.means.detach().cpu()),
        torch.as_tensor(quats / np.linalg.norm(quats, axis=1, keepdims=True), dtype=torch.float32),
        torch.exp(model.log_scales.detach().cpu()),
        1.0 / (1.0 + torch.exp(-model.opacity_logits.detach().cpu())),
        torch.cat([model.sh0, model.shN], 1).detach().cpu(),
        camera, sh_degree=1, background=torch.tensor([0.1, 0.2, 0.3]),
        features=model.features.detach().cpu(),
    )
    assert float(ref.alpha.max()) > 0.5  # the scene is in view
    np.testing.assert_allclose(out.features.detach().cpu().numpy(), ref.features.numpy(), atol=1e-4)
    assert model.render(camera).features is None
    np.testing.assert_allclose(out.rgb.detach().cpu().numpy(), ref.rgb.numpy(), atol=1e-4)
    np.testing.assert_allclose(out.depth.detach().cpu().numpy(), ref.depth.numpy(), atol=1e-4)
    # Lower SH degree: the higher bands are ignored.
    low = model.render(camera, sh_degree=0)
    ref0 = rasterize_reference(
        model.means.detach().cpu(), model.normalized_quats().detach().cpu(), model.scales().detach().cpu(),
        model.opacities().detach().cpu(), model.sh0.detach().cpu(), camera, sh_degree=0,
    )
    np.testing.assert_allclose(low.rgb.detach().cpu().numpy(), ref0.rgb.numpy(), atol=1e-4)


def test_state_dict_round_trip_and_copy():
    model = GaussianModel.random_in_box([0, 0, 0], [1, 1, 1], 20, seed=0, sh_degree=1, feature_dim=3, device="cpu")
    state = model.state_dict()
    other = GaussianModel.empty(sh_degree=0, device="cpu")
    other.load_state_dict(state)
    assert len(other) == 20 and other.sh_degree == 1 and other.feature_dim == 3
    for name, param in model.params().items():
        assert torch.equal(param.detach(), other.params()[name].detach())
    copy = model.to("cpu")
    with torch.no_grad():
        copy.means.add_(1.0)
    assert not torch.equal(copy.means, model.means)
    with pytest.raises(ValueError, match="missing"):
        other.load_state_dict({"means": state["means"]})


def _model_with_adam(count: int = 6):
    model = GaussianModel.random_in_box([0, 0, 0], [1, 1, 1], count, seed=1, sh_degree=1, device="cpu")
    optimizer = make_optimizer(model, {"means": 0.1, "quats": 0.1, "log_scales": 0.1, "opacity_logits": 0.1, "sh0": 0.1, "shN": 0.1})
    loss = sum((p * p).sum() * (i + 1) for i, p in enumerate(model.params().values()))
    loss.backward()
    optimizer.step()
    optimizer.zero_grad(set_to_none=True)
    return model, optimizer


def test_append_grows_adam_moments_with_zero_rows():
    model, optimizer = _model_with_adam(6)
    old = {name: {k: v.clone() for k, v in optimizer.state[p].items()} for name, p in model.params().items()}
    rows = {name: torch.ones((2,) + tuple(p.shape[1:])) for name, p in model.params().items()}
    model.append(rows, optimizer)
    assert len(model) == 8
    for group in optimizer.param_groups:
        param = group["params"][0]
        assert param is model.params()[group["name"]]
        state = optimizer.state[param]
        for key in ("exp_avg", "exp_avg_sq"):
            assert state[key].shape == param.shape
            assert torch.equal(state[key][:6], old[group["name"]][key])
            assert not bool(state[key][6:].any())
        assert torch.equal(state["step"], old[group["name"]]["step"])
    # The optimizer still steps with the grown tensors.
    sum(p.sum() for p in model.params().values()).backward()
    optimizer.step()
    with pytest.raises(ValueError, match="rows"):
        model.append({name: torch.ones((2,) + tuple(p.shape[1:])) for name, p in model.params().items() if name != "quats"})


def test_remove_and_keep_index_adam_moments():
    model, optimizer = _model_with_adam(6)
    means_before = model.means.detach().clone()
    moment_before = optimizer.state[model.means]["exp_avg_sq"].clone()
    mask = torch.tensor([False, True, False, True, True, False])
    model.remove(mask, optimizer)
    assert len(model) == 3
    assert torch.equal(model.means.detach(), means_before[~mask])
    assert torch.equal(optimizer.state[model.means]["exp_avg_sq"], moment_before[~mask])
    model.keep(torch.tensor([2, 0]), optimizer)
    assert torch.equal(model.means.detach(), means_before[~mask][[2, 0]])
    with pytest.raises(ValueError, match="mask"):
        model.remove(torch.tensor([True]), optimizer)


def test_set_opacities_resets_moments():
    model, optimizer = _model_with_adam(4)
    model.set_opacities(torch.tensor([0.2, 0.5, 0.01, 0.9]), optimizer)
    np.testing.assert_allclose(model.opacities().detach().numpy(), [0.2, 0.5, 0.01, 0.9], rtol=1e-5)
    assert not bool(optimizer.state[model.opacity_logits]["exp_avg"].any())


def test_bad_parameters_name_the_argument():
    with pytest.raises(ValueError, match="quats"):
        GaussianModel(np.zeros((3, 3)), np.zeros((2, 4)), np.zeros((3, 3)), np.zeros(3), np.zeros((3, 1, 3)), device="cpu")
    with pytest.raises(ValueError, match="means"):
        GaussianModel(np.full((1, 3), math.nan), np.ones((1, 4)), np.zeros((1, 3)), np.zeros(1), np.zeros((1, 1, 3)), device="cpu")
    with pytest.raises(ValueError, match="shN"):
        GaussianModel(np.zeros((1, 3)), np.ones((1, 4)), np.zeros((1, 3)), np.zeros(1), np.zeros((1, 1, 3)), np.zeros((1, 5, 3)), device="cpu")
    with pytest.raises(ValueError, match="sh_degree"):
        GaussianModel.empty(sh_degree=4, device="cpu")
    model = GaussianModel.random_in_box([0, 0, 0], [1, 1, 1], 5, sh_degree=1, device="cpu")
    with pytest.raises(ValueError, match="sh_degree"):
        model.render(Cameras(torch.eye(3), torch.eye(4), 8, 8), sh_degree=2)
    with pytest.raises(ValueError, match="cameras: expected a vista.cameras.Cameras"):
        model.render(torch.eye(4))


def _random_model(count: int, sh_degree: int) -> GaussianModel:
    rng = np.random.default_rng(9)
    bands = (sh_degree + 1) ** 2 - 1
    return GaussianModel(
        rng.normal(size=(count, 3)), rng.normal(size=(count, 4)), rng.normal(size=(count, 3)), rng.normal(size=count),
        rng.normal(size=(count, 1, 3)), rng.normal(size=(count, bands, 3)), device="cpu",
    )


def test_save_and_load_round_trip(tmp_path):
    model = _random_model(9, 2)
    model.save(tmp_path / "model.pt")
    loaded = GaussianModel.load(tmp_path / "model.pt", device="cpu")
    assert loaded.sh_degree == 2 and "count=9" in repr(loaded)
    for name, param in model.params().items():
        assert torch.equal(param.detach(), loaded.params()[name].detach())
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        GaussianModel.load(tmp_path / "missing.pt")


@pytest.mark.parametrize("sh_degree", [0, 3])
def test_ply_matches_the_inria_layout(tmp_path, sh_degree):
    model = _random_model(7, sh_degree)
    path = tmp_path / "splat.ply"
    model.save_ply(path)
    raw = path.read_bytes()
    head, body = raw.split(b"end_header\n", 1)
    names = [line.split()[-1].decode() for line in head.splitlines() if line.startswith(b"property")]
    rest = 3 * ((sh_degree + 1) ** 2 - 1)
    assert names[:9] == ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
    assert names[9 + rest :] == ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]
    assert b"element vertex 7" in head and b"binary_little_endian" in head
    table = np.frombuffer(body, dtype="<f4").reshape(7, len(names))
    np.testing.assert_array_equal(table[:, :3], model.means.detach().numpy())
    np.testing.assert_array_equal(table[:, names.index("opacity")], model.opacity_logits.detach().numpy())
    if sh_degree:
        # Inria stores the higher bands channel-major: f_rest_1 is band 2 of the red channel.
        np.testing.assert_array_equal(table[:, names.index("f_rest_1")], model.shN.detach().numpy()[:, 1, 0])
        np.testing.assert_array_equal(table[:, names.index("f_rest_15")], model.shN.detach().numpy()[:, 0, 1])
    loaded = GaussianModel.load_ply(path, device="cpu")
    assert loaded.sh_degree == sh_degree
    for name, param in model.params().items():
        assert torch.equal(param.detach(), loaded.params()[name].detach()), name
    path.write_bytes(raw.replace(b"binary_little_endian", b"ascii"))
    with pytest.raises(ValueError, match="binary_little_endian"):
        GaussianModel.load_ply(path)
    with pytest.raises(FileNotFoundError):
        GaussianModel.load_ply(tmp_path / "none.ply")
