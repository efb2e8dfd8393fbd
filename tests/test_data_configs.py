"""configs/dataset/*.yaml compose with Hydra and drive load_dataset."""

from __future__ import annotations

import inspect

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from tests.helpers import REPO, shared_data
from vista.data import PosedFrame, load_dataset, save_nerfstudio


def _dataset(name: str, *overrides: str):
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        return compose(overrides=[f"+dataset={name}", *overrides]).dataset


@pytest.mark.parametrize("name", ["sim", "blender", "nerfstudio"])
def test_dataset_configs_bind_to_load_dataset(name):
    cfg = _dataset(name)
    assert cfg._target_ == "vista.data.load_dataset"
    arguments = {key: value for key, value in cfg.items() if not key.startswith("_")}
    assert set(arguments) == {"path", "split", "downscale", "background"}
    inspect.signature(load_dataset).bind(**arguments)  # raises TypeError on a mismatch
    assert isinstance(cfg.downscale, int) and cfg.downscale >= 1 and len(cfg.background) == 3


def test_sim_config_instantiates_a_capture(tmp_path):
    frame = PosedFrame(rgb=torch.rand(4, 6, 3), K=torch.eye(3), c2w=torch.eye(4), depth=torch.ones(4, 6),
                       labels=torch.ones(4, 6, dtype=torch.int32))
    save_nerfstudio([frame], tmp_path)
    frames = instantiate(_dataset("sim", f"dataset.path={tmp_path}"))
    assert len(frames) == 1 and torch.equal(frames[0].labels, frame.labels)


def test_nerfstudio_config_loads_fox():
    root = shared_data("fox")
    frames = instantiate(_dataset("nerfstudio", f"dataset.path={root}", "dataset.split=test", "dataset.downscale=8"))
    assert len(frames) == 7 and (frames[0].height, frames[0].width) == (240, 135)
