"""configs/dataset/*.yaml compose with Hydra and drive load_dataset (the NBV study picks the split)."""

from __future__ import annotations

import inspect

import pytest
import torch
from hydra import compose, initialize_config_dir

from tests.helpers import REPO, shared_data
from vista.data import PosedFrame, load_dataset, save_nerfstudio


def _dataset(name: str, *overrides: str):
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        return compose(overrides=[f"+dataset={name}", *overrides]).dataset


@pytest.mark.parametrize("name", ["blender", "nerfstudio"])
def test_folder_dataset_configs_bind_to_load_dataset(name):
    cfg = _dataset(name)
    assert cfg.kind == name and len(cfg.background) == 3
    inspect.signature(load_dataset).bind(cfg.path, split="train", downscale=2, background=tuple(cfg.background))


def test_a_capture_loads_through_the_nerfstudio_config(tmp_path):
    frame = PosedFrame(rgb=torch.rand(4, 6, 3), K=torch.eye(3), c2w=torch.eye(4), depth=torch.ones(4, 6),
                       labels=torch.ones(4, 6, dtype=torch.int32))
    save_nerfstudio([frame], tmp_path)
    cfg = _dataset("nerfstudio", f"dataset.path={tmp_path}")
    frames = load_dataset(cfg.path, split="all", background=tuple(cfg.background))
    assert len(frames) == 1 and torch.equal(frames[0].labels, frame.labels)


def test_nerfstudio_config_loads_fox():
    root = shared_data("fox")
    cfg = _dataset("nerfstudio", f"dataset.path={root}")
    frames = load_dataset(cfg.path, split="test", downscale=8, background=tuple(cfg.background))
    assert len(frames) == 7 and (frames[0].height, frames[0].width) == (240, 135)
