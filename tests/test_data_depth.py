"""Depth of folder datasets: an RGB-D folder written by experiments.capture trains with its depth
(initialisation, depth loss, growth) under data.use_depth; an RGB-only folder stays RGB-only."""

from __future__ import annotations

import dataclasses
import json
import logging

import numpy as np
import pytest
import torch

from experiments import capture
from vista.data import load_dataset, save_nerfstudio, with_depth
from vista.sim import capture_frames, make_scene
from vista.splat.trainer import Trainer
from vista.study.configs import compose as compose_config
from vista.study.nbv import run

FRAMES, WIDTH, HEIGHT = 24, 32, 24


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """(RGB-D capture folder, the same frames written without depth)."""
    root = tmp_path_factory.mktemp("depth")
    cfg = compose_config("capture", [f"capture.num_frames={FRAMES}", f"capture.width={WIDTH}", f"capture.height={HEIGHT}",
                                     "rerun=false", "device=cpu"], hydra_config=False)
    capture.run(cfg, root / "rgbd")
    frames = load_dataset(root / "rgbd", split="all")
    save_nerfstudio([dataclasses.replace(f, depth=None) for f in frames], root / "rgb")
    return root / "rgbd", root / "rgb"


def test_capture_depth_is_kept_only_when_asked(folders):
    rgbd, rgb = folders
    frames = load_dataset(rgbd, split="train")
    rendered = capture_frames(make_scene("default", seed=0), num_frames=FRAMES, width=WIDTH, height=HEIGHT,
                              fov_deg=70.0, seed=0, device="cpu")
    by_name = {f.name: f for f in rendered}
    kept = with_depth(frames, True)
    assert len(kept) == len(frames) == FRAMES - FRAMES // 8
    for frame in kept:
        # 16-bit millimetres on disk: within half a millimetre of the simulator's depth.
        np.testing.assert_allclose(frame.depth.numpy(), by_name[frame.name].depth.numpy(), atol=5e-4 + 1e-6)
        assert (frame.depth > 0).all()
    assert all(f.depth is None for f in with_depth(frames, False))
    assert all(f.depth is not None for f in frames)  # the loaded frames themselves are not changed
    assert all(f.depth is None for f in with_depth(load_dataset(rgb, split="train"), True))


def test_with_depth_rejects_bad_depth_and_reports_partial_depth(folders, caplog):
    frames = load_dataset(folders[0], split="train")[:4]
    bad = dataclasses.replace(frames[0], depth=frames[0].depth - 10.0)
    with pytest.raises(ValueError, match="depth: expected values >= 0"):
        with_depth([bad] + frames[1:], True, name="pool")
    with pytest.raises(ValueError, match="use_depth"):
        with_depth(frames, "yes")
    mixed = [frames[0], dataclasses.replace(frames[1], depth=None), dataclasses.replace(frames[2], depth=torch.zeros_like(frames[2].depth))]
    with caplog.at_level(logging.WARNING, logger="vista.data.datasets"):
        out = with_depth(mixed, True, name="pool")
    assert "pool: 2 of 3 frames carry depth (1 of them without a valid pixel)" in caplog.text
    assert [f.depth is not None for f in out] == [True, False, True]


def test_rgbd_folder_trains_with_depth_initialisation_and_depth_loss(folders):
    rgbd, rgb = folders
    config = {"sh_degree": 0, "init_stride": 8, "init_max_points": 500, "init_random_count": 300}
    depth_frames = with_depth(load_dataset(rgbd, split="train")[:3], True)
    trainer = Trainer(None, depth_frames, config, device="cpu", seed=0)
    # Depth initialisation: one Gaussian per valid depth pixel of the stride grid.
    assert len(trainer.model) == sum(int((f.depth[::8, ::8] > 0).sum()) for f in depth_frames) == 3 * 4 * 3
    assert "depth_l1" in trainer.step()  # the depth term is in the loss
    plain = Trainer(None, with_depth(load_dataset(rgb, split="train")[:3], True), config, device="cpu", seed=0)
    assert len(plain.model) == 300 and "depth_l1" not in plain.step()


def _run_nbv(folder, out, use_depth: bool) -> dict:
    cfg = compose_config("nbv", ["+preset=tiny", "device=cpu", "dataset=nerfstudio", f"dataset.path={folder}",
                                 "data.downscale=1", "method=[vista]", f"data.use_depth={str(use_depth).lower()}",
                                 "log.rerun=false", "log.splat=false", "splat.train.init_max_points=500"])
    return run(cfg, out)


def test_nbv_on_an_rgbd_folder_uses_its_depth(folders, tmp_path):
    rgbd, _ = folders
    data = _run_nbv(rgbd, tmp_path / "rgbd", True)
    trial = data["trials"][0]
    pool = {f.name: f for f in load_dataset(rgbd, split="train")}
    initial = [pool[name] for name in trial["initial_names"]]
    counts = [ev["num_gaussians"] for ev in trial["evaluations"]]
    assert counts[0] == sum(int((f.depth[::8, ::8] > 0).sum()) for f in initial)  # depth initialisation
    assert counts[-1] > counts[0]  # the selected RGB-D views grew the splat (no densification here)
    plain = _run_nbv(rgbd, tmp_path / "rgb", False)["trials"][0]
    assert plain["initial_names"] == trial["initial_names"]
    assert {ev["num_gaussians"] for ev in plain["evaluations"]} == {300}  # random initialisation, no growth
    saved = json.loads((tmp_path / "rgbd" / "results.json").read_text())
    assert saved["protocol"]["data"]["use_depth"] is True
