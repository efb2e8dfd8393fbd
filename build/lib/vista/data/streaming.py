"""A dataset that grows while consumers read it (the online mapper's input)."""

from __future__ import annotations

import threading

import numpy as np
import torch

from vista.data.frame import PosedFrame, stack_poses


class StreamingDataset:
    """Thread-safe, append-only list of PosedFrames.

    Producers call `append`; consumers read `len`, index, `frames()` (a snapshot list) or
    `sample_poses`. `version` increases with every append so a consumer can tell new frames
    arrived without copying.
    """

    def __init__(self, frames: list[PosedFrame] | None = None):
        self._frames: list[PosedFrame] = []
        self._lock = threading.Condition()
        for frame in frames or []:
            self.append(frame)

    def append(self, frame: PosedFrame) -> None:
        if not isinstance(frame, PosedFrame):
            raise TypeError(f"frame: expected a PosedFrame, got {type(frame).__name__}")
        with self._lock:
            self._frames.append(frame)
            self._lock.notify_all()

    def __len__(self) -> int:
        with self._lock:
            return len(self._frames)

    def __getitem__(self, index: int) -> PosedFrame:
        with self._lock:
            return self._frames[index]

    @property
    def version(self) -> int:
        return len(self)

    def frames(self) -> list[PosedFrame]:
        """A copy of the current frame list."""
        with self._lock:
            return list(self._frames)

    def wait_for(self, count: int, timeout: float | None = None) -> bool:
        """Block until at least `count` frames exist; False when `timeout` seconds pass first."""
        with self._lock:
            return self._lock.wait_for(lambda: len(self._frames) >= count, timeout)

    def sample_poses(self, count: int, rng: np.random.Generator | int | None = 0) -> tuple[torch.Tensor, list[int]]:
        """The paper's pose subset: all poses when fewer than `count` frames, else `count`
        distinct frames drawn uniformly without replacement (sorted by index).

        Returns (c2w [n, 4, 4], frame indices [n]).
        """
        if count <= 0:
            raise ValueError(f"count: expected a positive number of poses, got {count}")
        frames = self.frames()
        if len(frames) <= count:
            indices = list(range(len(frames)))
        else:
            generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
            indices = sorted(int(i) for i in generator.choice(len(frames), size=count, replace=False))
        return stack_poses([frames[i] for i in indices]), indices
