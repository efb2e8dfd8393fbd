"""Posed-frame datasets: nerfstudio / instant-ngp, Blender NeRF, the simulator's captures.

- `load_dataset(path, split, downscale, *, background)` -> list[PosedFrame] (format detected;
  lens distortion undistorted; see vista.data.datasets for every decision); `with_depth(frames,
  use_depth)` keeps or drops the frames' depth for training.
- `save_nerfstudio(frames, out_dir, *, label_table)` writes a folder nerfstudio and
  `load_dataset` read back; `load_label_table(folder)` reads its labels.json.
- `StreamingDataset`: the growing frame list the online mapper trains from.
"""

from vista.data.datasets import load_dataset, with_depth
from vista.data.frame import PosedFrame, check_same_size, stack_poses
from vista.data.nerfstudio import load_label_table, normalize_label_table, save_nerfstudio
from vista.data.streaming import StreamingDataset
from vista.data.undistort import Distortion

__all__ = [
    "Distortion",
    "PosedFrame",
    "StreamingDataset",
    "check_same_size",
    "load_dataset",
    "load_label_table",
    "normalize_label_table",
    "save_nerfstudio",
    "stack_poses",
    "with_depth",
]
