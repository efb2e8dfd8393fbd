"""StreamingDataset: concurrent appends and the paper's pose subset."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import torch

from vista.data import PosedFrame, StreamingDataset


def _frame(index: int) -> PosedFrame:
    c2w = torch.eye(4)
    c2w[:3, 3] = torch.tensor([float(index), 0.5 * index, -1.0])
    return PosedFrame(rgb=torch.zeros(2, 3, 3), K=torch.eye(3), c2w=c2w, timestamp=float(index), name=str(index))


def test_appends_from_another_thread_are_seen_in_order():
    dataset = StreamingDataset()
    total = 40
    started = threading.Event()

    def produce():
        started.set()
        for index in range(total):
            dataset.append(_frame(index))

    seen_lengths = []
    producer = threading.Thread(target=produce)
    producer.start()
    assert started.wait(5.0)
    for target in (1, total // 2, total):
        assert dataset.wait_for(target, timeout=10.0)
        seen_lengths.append(len(dataset))
        snapshot = dataset.frames()
        # Every frame present so far is complete and in append order.
        assert [f.name for f in snapshot] == [str(i) for i in range(len(snapshot))]
    producer.join(5.0)
    assert seen_lengths == sorted(seen_lengths) and seen_lengths[-1] == total
    assert dataset.version == total and dataset[total - 1].name == str(total - 1)
    assert not dataset.wait_for(total + 1, timeout=0.05)


def test_sample_poses_all_when_fewer_else_distinct_and_deterministic():
    dataset = StreamingDataset([_frame(i) for i in range(5)])
    poses, indices = dataset.sample_poses(8)
    assert indices == [0, 1, 2, 3, 4]
    torch.testing.assert_close(poses, torch.stack([_frame(i).c2w for i in range(5)]))
    for index in range(5, 30):
        dataset.append(_frame(index))
    poses, indices = dataset.sample_poses(10, rng=3)
    assert len(indices) == len(set(indices)) == 10 and indices == sorted(indices)
    assert all(0 <= i < 30 for i in indices)
    # Poses belong to the returned indices (translation x encodes the index).
    assert [int(p[0, 3]) for p in poses] == indices
    again, same = dataset.sample_poses(10, rng=np.random.default_rng(3))
    assert same == indices and torch.equal(again, poses)
    others = {tuple(dataset.sample_poses(10, rng=seed)[1]) for seed in range(6)}
    assert len(others) > 1  # the seed matters
    with pytest.raises(ValueError, match="count"):
        dataset.sample_poses(0)
    with pytest.raises(TypeError, match="PosedFrame"):
        dataset.append("not a frame")
