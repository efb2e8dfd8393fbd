"""Warp rasterizer (vista.splat.renderer) against its dense torch twin (vista.splat.reference)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.helpers import all_devices
from tests.splat_helpers import OUTPUTS, assert_outputs_close, random_scene, relative_error, render_both
from vista.cameras import Cameras
from vista.splat.inputs import prepare_inputs
from vista.splat.reference import project_reference, rasterize_reference
from vista.splat.renderer import RasterSettings, _camera, rasterize
from vista.splat.tiles import bin_tiles


@all_devices
@pytest.mark.parametrize("sh_degree", [None, 0, 1, 2, 3])
def test_forward_matches_reference(device, sh_degree):
    scene = random_scene(sh_degree=sh_degree, device=device)
    _, ours, ref = render_both(*scene)
    assert float(ref.alpha.max()) > 0.9  # the scene covers the image: the test sees real overlap
    assert ours.rgb.device.type == torch.device(device).type
    assert_outputs_close(ours, ref)


@all_devices
@pytest.mark.parametrize("sh_degree", [None, 3])
def test_gradients_match_reference(device, sh_degree):
    scene = random_scene(sh_degree=sh_degree, device=device)
    tensors, ours, ref = render_both(*scene, grad=True)
    gen = torch.Generator().manual_seed(7)
    cots = [torch.randn(getattr(ref, k).shape, generator=gen).to(device) for k in OUTPUTS]
    names = list(tensors)
    params = [tensors[k] for k in names]
    ours.means2d.retain_grad()
    ref.means2d.retain_grad()
    loss_a = sum((getattr(ours, k) * c).sum() for k, c in zip(OUTPUTS, cots))
    loss_b = sum((getattr(ref, k) * c).sum() for k, c in zip(OUTPUTS, cots))
    grads_a = torch.autograd.grad(loss_a, params + [ours.means2d])
    grads_b = torch.autograd.grad(loss_b, params + [ref.means2d])
    for name, a, b in zip(names + ["means2d"], grads_a, grads_b):
        assert float(b.abs().max()) > 0, name
        assert relative_error(a, b) < 1e-3, f"{name}: relative error {relative_error(a, b)}"


@all_devices
def test_image_size_not_multiple_of_tile(device):
    scene = random_scene(n=120, width=37, height=29, sh_degree=1, seed=3, device=device)
    tensors, ours, ref = render_both(*scene, grad=True)
    assert_outputs_close(ours, ref)
    loss_a = (ours.rgb * ref.rgb.detach()).sum() + ours.depth.sum()
    loss_b = (ref.rgb * ref.rgb.detach()).sum() + ref.depth.sum()
    ga = torch.autograd.grad(loss_a, [tensors["means"], tensors["scales"]])
    gb = torch.autograd.grad(loss_b, [tensors["means"], tensors["scales"]])
    for a, b in zip(ga, gb):
        assert relative_error(a, b) < 1e-3


@all_devices
def test_culled_gaussians_behind_and_outside(device):
    tensors, cams = random_scene(n=60, seed=4, device=device)
    extra = 6
    means = tensors["means"].clone()
    # two behind the camera, one between camera and near plane, three far outside the image
    means[:extra] = torch.tensor(
        [[0.0, 0.0, -2.0], [0.5, 0.1, -0.4], [0.0, 0.0, -0.295], [40.0, 0.0, 4.0], [0.0, -30.0, 3.0],
         [-25.0, 25.0, 2.0]], device=device)
    tensors["means"] = means
    tensors["scales"] = tensors["scales"].clone()
    tensors["scales"][:extra] = 0.3
    full, ours, ref = render_both(tensors, cams, grad=True)
    assert_outputs_close(ours, ref)
    assert torch.all(ours.radii[:extra] == 0)
    kept = {k: (v[extra:] if v is not None and v.ndim and v.shape[0] == 60 else v) for k, v in tensors.items()}
    _, without, _ = render_both(kept, cams)
    for name in OUTPUTS:
        assert float((getattr(ours, name) - getattr(without, name)).detach().abs().max()) < 1e-6
    grads = torch.autograd.grad(ours.rgb.sum(), [full["means"], full["opacities"]])
    assert float(grads[0][:extra].abs().max()) == 0.0 and float(grads[1][:extra].abs().max()) == 0.0
    assert float(grads[1][extra:].abs().max()) > 0.0


@all_devices
def test_huge_and_tiny_scales(device):
    tensors, cams = random_scene(n=80, seed=5, device=device)
    w = cams.width
    scales = tensors["scales"].clone()
    scales[:5] = 3.0  # covers the whole image, and beyond the frustum margin
    scales[5:15] = 1e-4  # sub-pixel: the 0.3 blur dominates
    tensors["scales"] = scales
    tensors["opacities"] = tensors["opacities"].clone()
    tensors["opacities"][:5] = 0.3
    _, ours, ref = render_both(tensors, cams)
    assert_outputs_close(ours, ref)
    assert int(ours.radii[:5].min()) > w and int(ours.radii[5:15].max()) <= 2


@all_devices
def test_empty_model_returns_background(device):
    tensors, cams = random_scene(n=0, n_features=4, device=device)
    w, h = cams.size
    background = torch.tensor([0.2, 0.5, 0.7], device=device, requires_grad=True)
    out = rasterize(tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"],
                    tensors["colors"], cams, features=tensors["features"], background=background)
    assert torch.allclose(out.rgb, background.detach().expand(h, w, 3))
    assert float(out.alpha.abs().max()) == 0 and float(out.depth.abs().max()) == 0
    assert out.features.shape == (h, w, 4)
    (grad,) = torch.autograd.grad(out.rgb.sum(), [background])
    assert torch.allclose(grad, torch.full((3,), float(h * w), device=device))


@all_devices
@pytest.mark.parametrize("n_features", [0, 384])
def test_feature_widths(device, n_features):
    scene = random_scene(n=60, width=24, height=20, n_features=n_features, seed=6, device=device)
    tensors, ours, ref = render_both(*scene, grad=True)
    assert_outputs_close(ours, ref)
    assert ours.features.shape == (20, 24, n_features)
    if n_features:
        cot = torch.randn(ours.features.shape, generator=torch.Generator().manual_seed(1)).to(device)
        wrt = [tensors["features"], tensors["opacities"], tensors["means"]]
        ga = torch.autograd.grad((ours.features * cot).sum(), wrt)
        gb = torch.autograd.grad((ref.features * cot).sum(), wrt)
        for a, b in zip(ga, gb):
            assert relative_error(a, b) < 1e-3


@all_devices
def test_depth_order_uses_full_float_depth(device):
    """Two Gaussians 0.4 mm apart in depth: an integer-truncated key would tie them."""
    means = torch.tensor([[0.0, 0.0, 2.0004], [0.0, 0.0, 2.0]], device=device)
    quats = torch.tensor([[1.0, 0.0, 0.0, 0.0]] * 2, device=device)
    scales = torch.full((2, 3), 0.3, device=device)
    opacities = torch.tensor([0.99, 0.99], device=device)
    colors = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], device=device)
    K = torch.tensor([[20.0, 0, 8], [0, 20.0, 8], [0, 0, 1]], device=device)
    out = rasterize(means, quats, scales, opacities, colors, Cameras(K, torch.eye(4, device=device), 16, 16))
    centre = out.rgb[8, 8]
    assert float(centre[1]) > 0.95 and float(centre[0]) < 0.05  # the nearer (green) one wins


@all_devices
def test_tile_binning_matches_brute_force(device):
    tensors, cams = random_scene(n=150, width=40, height=36, seed=8, device=device)
    inp = prepare_inputs(tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"],
                         tensors["colors"], cams)
    means2d, _, depths, radii, _ = project_reference(inp)
    cam = _camera(inp)
    r = radii.float()
    counts = torch.zeros_like(radii)
    x0 = torch.clamp(torch.floor((means2d[:, 0] - r) / 16), 0, cam.tiles_x)
    x1 = torch.clamp(torch.ceil((means2d[:, 0] + r) / 16), 0, cam.tiles_x)
    y0 = torch.clamp(torch.floor((means2d[:, 1] - r) / 16), 0, cam.tiles_y)
    y1 = torch.clamp(torch.ceil((means2d[:, 1] + r) / 16), 0, cam.tiles_y)
    counts = torch.where(radii > 0, (x1 - x0) * (y1 - y0), torch.zeros_like(x0)).to(torch.int32)
    bins = bin_tiles(means2d.detach().contiguous(), radii, depths.detach().contiguous(), counts, cam, device)
    ranges = bins.ranges.cpu()
    ids = bins.gaussian_ids.cpu()
    assert bins.count == int(counts.sum())
    for tile in range(cam.tiles_x * cam.tiles_y):
        tx, ty = tile % cam.tiles_x, tile // cam.tiles_x
        hit = ((radii > 0) & (x0 <= tx) & (tx < x1) & (y0 <= ty) & (ty < y1)).nonzero().flatten().cpu()
        expected = hit[torch.argsort(depths.detach().cpu()[hit], stable=True)]
        got = ids[ranges[tile, 0]:ranges[tile, 1]]
        assert torch.equal(got, expected), f"tile {tile}"


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("means", "nan", "means"),
        ("quats", torch.ones(10, 3), "quats"),
        ("scales", -torch.ones(10, 3), "scales"),
        ("opacities", torch.full((10,), 2.0), "opacities"),
        ("colors", torch.ones(10, 5), "colors"),
        ("colors", torch.ones(10, 5, 3), "colors"),
        ("features", torch.ones(9, 4), "features"),
        ("background", torch.ones(4), "background"),
        ("cameras", torch.eye(4), "cameras: expected a vista.cameras.Cameras"),
        ("cameras", "two", r"cameras: expected one camera \(index the batch"),
        ("cameras", "scaled", "cameras: c2w: rotation parts must be orthonormal"),
    ],
)
@pytest.mark.parametrize("fn", [rasterize, rasterize_reference])
def test_bad_input_names_the_argument(fn, field, value, message):
    tensors, cams = random_scene(n=10, n_features=4)
    args = dict(tensors, cameras=cams)
    if isinstance(value, str) and value == "nan":
        value = args[field].clone()
        value[3, 1] = float("nan")
    elif isinstance(value, str) and value == "two":
        value = cams.with_poses(cams.c2w.expand(2, 4, 4))
    elif isinstance(value, str):  # "scaled"
        value = cams.with_poses(cams.c2w * torch.tensor([1.0, 1.0, 1.1, 1.0]))  # a scaled z axis
    args[field] = value
    with pytest.raises(ValueError, match=message):
        fn(args["means"], args["quats"], args["scales"], args["opacities"], args["colors"], args["cameras"],
           features=args["features"], background=args["background"])


def test_sh_degree_inconsistent_with_coefficients():
    tensors, cams = random_scene(n=10, sh_degree=1)
    with pytest.raises(ValueError, match="colors"):
        rasterize(tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"], tensors["colors"],
                  cams, sh_degree=2)


@all_devices
@pytest.mark.parametrize("variant", ["atomic", "reduced-32-lanes"])
def test_backward_variants_match_reference(device, variant, monkeypatch):
    """Both backward kernels: one atomic per pixel, and the 32-lane block sum before atomics.

    On CPU, Warp runs tile kernels with one lane per block unless wp.config.enable_cpu_blocks
    is set; setting it runs the 32-lane reduction with cooperative fibers, as on the GPU.
    """
    import warp as wp

    if variant != "atomic":
        monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    scene = random_scene(n=120, width=40, height=30, sh_degree=2, n_features=20, seed=9, device=device)
    settings = RasterSettings(reduced_backward=variant != "atomic")
    tensors, ours, ref = render_both(*scene, grad=True, settings=settings)
    gen = torch.Generator().manual_seed(3)
    cots = [torch.randn(getattr(ref, k).shape, generator=gen).to(device) for k in OUTPUTS]
    params = list(tensors.values())
    grads_a = torch.autograd.grad(sum((getattr(ours, k) * c).sum() for k, c in zip(OUTPUTS, cots)), params)
    grads_b = torch.autograd.grad(sum((getattr(ref, k) * c).sum() for k, c in zip(OUTPUTS, cots)), params)
    for name, a, b in zip(tensors, grads_a, grads_b):
        assert relative_error(a, b) < 1e-3, f"{name}: relative error {relative_error(a, b)}"


def rotated_camera(device, seed=11):
    """A world-to-camera transform [4, 4] with a generic rotation, looking at the origin from ~4 m."""
    gen = torch.Generator().manual_seed(seed)
    q, _ = torch.linalg.qr(torch.randn(3, 3, generator=gen))
    rot = q * torch.sign(torch.det(q))  # proper rotation
    viewmat = torch.eye(4)
    viewmat[:3, :3] = rot
    viewmat[:3, 3] = torch.tensor([0.05, -0.1, 4.0])
    return viewmat.to(device)


@all_devices
def test_rotated_camera_and_frustum_clamp(device):
    """Generic camera rotation (exercises W in the EWA chain rule) and Gaussians beyond the
    1.3 tan(fov / 2) margin whose footprint still reaches the image (clamped Jacobian)."""
    tensors, cams = random_scene(n=150, sh_degree=2, seed=12, device=device)
    viewmat = rotated_camera(device)
    gen = torch.Generator().manual_seed(13)
    means = (torch.randn(150, 3, generator=gen) * 0.9).to(device)
    inv = torch.linalg.inv(viewmat)
    # three large Gaussians at x/z = 1.0 and y/z = -0.9, beyond the margin (0.72 and 0.72 here)
    cam_points = torch.tensor([[4.0, 0.0, 4.0], [0.0, -3.6, 4.0], [3.0, 2.7, 3.0]], device=device)
    means[:3] = cam_points @ inv[:3, :3].T + inv[:3, 3]
    tensors["means"] = means
    tensors["scales"] = tensors["scales"].clone()
    tensors["scales"][:3] = torch.tensor([1.5, 0.8, 0.4], device=device)  # anisotropic: rotation matters
    tensors["opacities"] = tensors["opacities"].clone()
    tensors["opacities"][:3] = 0.6
    tensors, ours, ref = render_both(tensors, cams.with_poses(inv), grad=True)
    assert_outputs_close(ours, ref)
    assert torch.all(ours.radii[:3] > 0)
    gen = torch.Generator().manual_seed(14)
    cots = [torch.randn(getattr(ref, k).shape, generator=gen).to(device) for k in OUTPUTS]
    params = list(tensors.values())
    grads_a = torch.autograd.grad(sum((getattr(ours, k) * c).sum() for k, c in zip(OUTPUTS, cots)), params)
    grads_b = torch.autograd.grad(sum((getattr(ref, k) * c).sum() for k, c in zip(OUTPUTS, cots)), params)
    for name, a, b in zip(tensors, grads_a, grads_b):
        assert relative_error(a, b) < 1e-3, f"{name}: relative error {relative_error(a, b)}"
    # the clamped Gaussians' own gradients match too (not hidden by the others' magnitude)
    for idx in (0, 1, 2):
        for name in ("means", "quats", "scales"):
            a, b = grads_a[list(tensors).index(name)][idx], grads_b[list(tensors).index(name)][idx]
            assert relative_error(a, b) < 1e-3, f"{name}[{idx}]"


@all_devices
def test_all_culled_and_numpy_inputs(device):
    tensors, cams = random_scene(n=30, seed=15, device=device)
    w, h = cams.size
    behind = tensors["means"].clone()
    behind[:, 2] = -behind[:, 2]  # every Gaussian behind the camera
    background = tensors["background"].clone().requires_grad_(True)
    opacities = tensors["opacities"].clone().requires_grad_(True)
    out = rasterize(behind, tensors["quats"], tensors["scales"], opacities, tensors["colors"], cams,
                    background=background)
    assert torch.allclose(out.rgb, background.detach().expand(h, w, 3)) and int(out.radii.max()) == 0
    g_op, g_bg = torch.autograd.grad(out.rgb.sum(), [opacities, background])
    assert float(g_op.abs().max()) == 0 and torch.allclose(g_bg, torch.full_like(g_bg, h * w))
    # numpy inputs (and a camera built from numpy) give the same images as tensors (device from the keyword)
    as_numpy = {k: v.cpu().numpy() for k, v in tensors.items() if v is not None}
    host_cams = Cameras(cams.K.cpu().numpy(), cams.c2w.cpu().numpy(), w, h)
    out_np = rasterize(as_numpy["means"], as_numpy["quats"], as_numpy["scales"], as_numpy["opacities"],
                       as_numpy["colors"], host_cams, features=as_numpy["features"], background=as_numpy["background"],
                       device=device)
    out_t = rasterize(tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"], tensors["colors"],
                      cams, features=tensors["features"], background=tensors["background"])
    assert out_np.rgb.device == out_t.rgb.device
    for name in OUTPUTS:
        assert torch.equal(getattr(out_np, name), getattr(out_t, name))


@all_devices
def test_sh_degree_below_stored_coefficients_and_far_plane(device):
    """Progressive SH training stores 16 coefficients and renders with a lower degree: the
    unused ones get zero gradient. Gaussians beyond `far` are culled like those before `near`."""
    tensors, cams = random_scene(n=100, sh_degree=3, seed=16, device=device)
    tensors, ours, ref = render_both(tensors, cams, grad=True, sh_degree=1, far=4.5)
    assert_outputs_close(ours, ref)
    depth_cam = tensors["means"].detach()[:, 2] + cams.w2c[0, 2, 3]
    assert torch.all(ours.radii[depth_cam > 4.5] == 0) and bool((ours.radii[depth_cam < 4.0] > 0).any())
    cot = torch.randn(ref.rgb.shape, generator=torch.Generator().manual_seed(2)).to(device)
    (ga,) = torch.autograd.grad((ours.rgb * cot).sum(), [tensors["colors"]])
    (gb,) = torch.autograd.grad((ref.rgb * cot).sum(), [tensors["colors"]])
    assert relative_error(ga, gb) < 1e-3
    assert float(ga[:, 4:].abs().max()) == 0.0 and float(ga[:, :4].abs().max()) > 0.0


def test_validation_accepts_large_finite_values():
    """The NaN check sums each tensor; a sum that overflows must not be reported as NaN."""
    tensors, cams = random_scene(n=10, n_features=3)
    features = torch.full((10, 3), 3e38)
    out = rasterize(tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"], tensors["colors"],
                    cams, features=features)
    assert out.features.shape == (cams.height, cams.width, 3)
    features[2, 1] = float("inf")
    with pytest.raises(ValueError, match="features"):
        rasterize(tensors["means"], tensors["quats"], tensors["scales"], tensors["opacities"], tensors["colors"],
                  cams, features=features)


@all_devices
@pytest.mark.parametrize("sh_degree, n_features", [(None, None), (2, 7), (None, 16)])
def test_value_report_kernel_matches_torch(device, sh_degree, n_features):
    """The one-launch validation kernel (used on CUDA) flags exactly what the torch report flags."""
    from vista.splat.value_checks import NUM_FLAGS, value_report_torch
    from vista.splat.value_checks import value_report_warp

    tensors, cams = random_scene(n=23, sh_degree=sh_degree, n_features=n_features, device=device)
    viewmat, K = cams.w2c[0], cams.K
    order = ("means", "quats", "scales", "opacities", "colors", "features", "background")
    clean = [tensors[name] for name in order] + [viewmat, K]

    def reports(inputs):
        ours, ref = value_report_warp(*inputs), value_report_torch(*inputs)
        assert np.array_equal(ours, ref, equal_nan=True), (ours[:NUM_FLAGS], ref[:NUM_FLAGS])
        return ours

    base = reports(clean)
    assert not base[:NUM_FLAGS].any()
    assert (base[NUM_FLAGS:NUM_FLAGS + 16] == viewmat.cpu().double().flatten().numpy()).all()
    assert (base[NUM_FLAGS + 16:] == K.cpu().double().flatten().numpy()).all()
    gen = torch.Generator().manual_seed(1)
    for slot, tensor in enumerate(clean):
        if tensor is None:
            continue
        for bad, where in ((float("nan"), "last"), (float("inf"), "random"), (-float("inf"), "first")):
            broken = tensor.clone().view(-1)
            index = {"first": 0, "last": broken.numel() - 1}.get(where)
            broken[int(torch.randint(broken.numel(), (1,), generator=gen)) if index is None else index] = bad
            inputs = list(clean)
            inputs[slot] = broken.view(tensor.shape)
            report = reports(inputs)
            assert report[slot] == 1.0 and report[:NUM_FLAGS].sum() == 1.0, (slot, bad)
    # Range rules on the last row, so the end of each segment of the flat layout is covered too.
    # 1e-30 squares to zero in float32: such a quaternion cannot be normalised either.
    for slot, flag, value in ((2, NUM_FLAGS - 3, 0.0), (3, NUM_FLAGS - 2, 1.5), (1, NUM_FLAGS - 1, 0.0),
                              (1, NUM_FLAGS - 1, 1e-30)):
        inputs = list(clean)
        inputs[slot] = clean[slot].clone()
        inputs[slot][-1] = value  # quats: the whole last quaternion zero
        report = reports(inputs)
        assert report[flag] == 1.0 and report[:NUM_FLAGS].sum() == 1.0, (slot, value)
    empty = [torch.zeros(0, *t.shape[1:], device=device) if t is not None and i < 6 else t for i, t in enumerate(clean)]
    assert not reports(empty)[:NUM_FLAGS].any()


@all_devices
@pytest.mark.parametrize("camera_on", ["host", "device"])
@pytest.mark.parametrize("call", ["rasterize", "fisher"])
def test_deferred_value_checks_raise_the_same_errors(device, camera_on, call):
    """A camera given on the host defers the value checks to the intersection count's read-back
    (one sync on a GPU); the errors are those of the immediate checks, from both entry points."""
    from vista.splat.renderer import fisher_diagonal

    tensors, cams = random_scene(n=12, n_features=None, device=device)
    if camera_on == "host":
        cams = cams.to("cpu")
    fn = rasterize if call == "rasterize" else fisher_diagonal

    def render(**changes):
        args = dict(tensors, **changes)
        return fn(args["means"], args["quats"], args["scales"], args["opacities"], args["colors"], cams,
                  background=args["background"])

    render()  # clean inputs pass
    for field, message in (("means", "means: contains NaN"), ("opacities", "opacities: expected values in"),
                           ("scales", "scales: expected positive"), ("background", "background: contains NaN")):
        bad = tensors[field].clone()
        bad.view(-1)[-1] = {"opacities": 1.5, "scales": -1.0}.get(field, float("nan"))
        with pytest.raises(ValueError, match=message):
            render(**{field: bad})
    empty = {k: v[:0] for k, v in tensors.items() if k in ("means", "quats", "scales", "opacities", "colors")}
    render(**empty)
    with pytest.raises(ValueError, match="background"):
        render(**empty, background=torch.full((3,), float("nan"), device=device))


@all_devices
def test_value_report_kernel_without_camera_matches_torch_flags(device):
    """The deferred report (camera checked on the host) flags what the torch report flags."""
    from vista.splat.value_checks import NUM_FLAGS, value_report_torch
    from vista.splat.value_checks import launch_value_checks

    tensors, cams = random_scene(n=9, n_features=3, device=device)
    viewmat, K = cams.w2c[0], cams.K
    order = ("means", "quats", "scales", "opacities", "colors", "features", "background")
    for slot in range(len(order)):
        inputs = [tensors[name].clone() for name in order]
        inputs[slot].view(-1)[min(slot, inputs[slot].numel() - 1)] = float("nan")
        ours = launch_value_checks(*inputs, None, None).cpu().double().numpy()
        ref = value_report_torch(*inputs, viewmat, K)
        assert np.array_equal(ours[:NUM_FLAGS], ref[:NUM_FLAGS]) and ours[slot] == 1.0
        assert not ours[NUM_FLAGS:].any()  # camera slots untouched
