"""Posed-frame datasets: nerfstudio / instant-ngp, Blender NeRF, the simulator's captures."""

from vista.data.frame import PosedFrame, check_same_size, stack_poses
from vista.data.streaming import StreamingDataset

__all__ = ["PosedFrame", "StreamingDataset", "check_same_size", "stack_poses"]
